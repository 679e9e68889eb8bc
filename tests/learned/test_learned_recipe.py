"""The training recipe's pieces: planted-foot pairs and their decompressor term, the stepper's window
curriculum, per-stage iteration caps on the command line."""

from __future__ import annotations

import numpy as np
import pytest

from engine.cli.main import main


def test_planted_pairs_mark_pairs_whose_leg_is_down_at_both_frames():
    from engine.learned.targets import planted_pairs

    contacts = np.array([[1, 0], [1, 1], [0, 1], [1, 1]], dtype=bool)
    out = planted_pairs(contacts, [0, 0, 1])  # left foot, left toe, right foot
    assert out.dtype == np.float32 and out.shape == (4, 3)
    assert out[:, 0].tolist() == [1, 0, 0, 0] and out[:, 1].tolist() == [1, 0, 0, 0]
    assert out[:, 2].tolist() == [0, 1, 1, 0]  # the last frame has no next frame
    assert not planted_pairs(contacts[:, :1], [0, 1]).any()  # one contact column: no sides to tell apart


def test_foot_sides_follow_foot_joints(demo_db):
    from engine.learned.targets import foot_joints, foot_sides

    feet, sides = foot_joints(demo_db.skeleton), foot_sides(demo_db.skeleton)
    assert len(feet) == len(sides) and set(sides) == {0, 1}
    names = [demo_db.skeleton.names[k].lower() for k in feet]
    assert all(("l" in n) if s == 0 else ("r" in n) for n, s in zip(names, sides))


def test_the_planted_foot_term_is_deterministic_and_changes_the_decompressor(torch, demo_db, tiny, tiny_settings):
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def decompressor(weight: float):
        model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(planted_foot_weight=weight,
                                  codebook_size=0), stages=("decompressor",), init=tiny[0], log=lambda s: None)
        return model.decompressor.layers[0][0]

    first = decompressor(4.0)
    assert np.array_equal(first, decompressor(4.0))
    assert not np.allclose(first, decompressor(0.0))


def test_the_window_curriculum_grows_from_first_to_last():
    from engine.learned.train import curriculum_window

    assert [curriculum_window(8, 40, p) for p in (0.0, 0.5, 1.0, 2.0)] == [8, 24, 40, 40]
    assert curriculum_window(20, 20, 0.3) == 20


def test_the_stepper_curriculum_is_deterministic_and_differs(torch, demo_db, tiny, tiny_settings):
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def stepper(first: int):
        model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(stepper_window_from=first,
                                  codebook_size=0), stages=("stepper",), init=tiny[0],
                                  log=lambda s: None)
        return model.stepper.layers[0][0]

    grown = stepper(3)  # 3 frames growing to the tiny settings' 8
    assert np.array_equal(grown, stepper(3))
    assert not np.allclose(grown, stepper(0))


def test_parse_iterations_sets_every_stage_or_one():
    from engine.cli.cmd_learn import DEFAULT_ITERATIONS, parse_iterations

    assert parse_iterations(None) == DEFAULT_ITERATIONS
    assert parse_iterations(["7"]) == {"decompressor": 7, "stepper": 7, "projector": 7}
    assert parse_iterations(["5", "stepper=9"]) == {"decompressor": 5, "stepper": 9, "projector": 5}


@pytest.mark.parametrize("value, message", [
    ("stepr=5", "unknown stage 'stepr'"), ("stepper=x", "expected N or STAGE=N"), ("0", "expected a whole number >= 1"),
])
def test_learn_refuses_bad_iterations_with_one_line(torch, tmp_path, capsys, value, message):
    rc = main(["learn", "engine/data/demo/manifest.yaml", "-o", str(tmp_path / "m.npz"), "--iterations", value])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.npz"))


def test_learn_refuses_a_curriculum_longer_than_the_window(torch, tmp_path, capsys):
    rc = main(["learn", "engine/data/demo/manifest.yaml", "-o", str(tmp_path / "m.npz"), "--stepper-window", "10",
               "--stepper-window-from", "12", "--iterations", "1"])
    err = capsys.readouterr().err
    assert rc == 1 and "--stepper-window-from" in err and len(err.strip().splitlines()) == 1


def test_python_settings_and_the_command_line_share_one_recipe():
    from engine.cli.cmd_learn import parse_iterations
    from engine.cli.main import build_parser
    from engine.learned.train import STAGES, LearnSettings

    plain = LearnSettings()
    assert plain.iterations == {"decompressor": 3000, "stepper": 4000, "projector": 1500}
    assert parse_iterations(None) == plain.iterations
    args = build_parser().parse_args(["learn", "db.npz", "-o", "m.npz"])
    assert {s: args.budget_s for s in STAGES} == plain.budget_s
    fields = {"latent": "latent_size", "width": "compressor_width", "projector_layers": "projector_layers",
              "codebook": "codebook_size", "membership_error": "membership_error",
              "world_velocity_weight": "world_velocity_weight", "planted_foot_weight": "planted_foot_weight",
              "membership_probes": "membership_probes", "stepper_pose_weight": "stepper_pose_weight",
              "stepper_window": "stepper_window", "stepper_window_from": "stepper_window_from", "seed": "seed",
              "stepper_skate_weight": "stepper_skate_weight", "stepper_noise": "stepper_noise",
              "stepper_clip": "stepper_clip", "stepper_free_frames": "stepper_free_frames",
              "threads": "threads"}
    for option, field in fields.items():
        assert getattr(args, option) == getattr(plain, field), option
    assert plain.decompressor_width == plain.stepper_width == plain.projector_width == args.width  # --width: all


def test_iterations_repeat_one_value_each_and_leave_the_database_positional():
    from engine.cli.main import build_parser

    args = build_parser().parse_args(["learn", "--iterations", "5", "db.npz", "-o", "m.npz",
                                      "--iterations", "stepper=9"])
    assert args.database == "db.npz" and args.iterations == ["5", "stepper=9"]


@pytest.mark.parametrize("argv, message", [
    (["--planted-foot-weight", "inf"], "--planted-foot-weight: expected a finite number >= 0, got inf"),
    (["--world-velocity-weight", "inf"], "--world-velocity-weight: expected a finite number >= 0"),
    (["--stepper-pose-weight", "nan"], "--stepper-pose-weight: expected a finite number >= 0, got nan"),
    (["--planted-foot-weight", "-1"], "--planted-foot-weight: expected a finite number >= 0, got -1"),
    (["--stepper-skate-weight", "-2"], "--stepper-skate-weight: expected a finite number >= 0"),
    (["--stepper-noise", "inf"], "--stepper-noise: expected a finite number >= 0"),
    (["--stepper-clip", "nan"], "--stepper-clip: expected a finite number >= 0"),
    (["--stepper-free-frames", "-1"], "--stepper-free-frames: expected a whole number >= 0, got -1"),
    (["--stepper-window", "1", "--stepper-window-from", "2"], "--stepper-window: expected a whole number >= 2"),
    (["--latent", "0"], "--latent: expected a whole number >= 1"),
    (["--width", "0"], "--width: expected a whole number >= 1"),
    (["--projector-width", "0"], "--projector-width: expected a whole number >= 1, got 0"),
    (["--membership-probes", "-3"], "--membership-probes: expected a whole number >= 0"),
    (["--seed", "-1"], "--seed: expected a whole number >= 0"),
    (["--threads", "0"], "--threads: expected a whole number >= 1"),
    (["--stepper-window-from", "40"], "--stepper-window-from: expected 0 or a whole number from 2 to --stepper-window (20)"),
])
def test_learn_refuses_bad_weights_and_windows_with_one_line(torch, tmp_path, capsys, argv, message):
    rc = main(["learn", "engine/data/demo/manifest.yaml", "-o", str(tmp_path / "m.npz"), "--iterations", "1", *argv])
    err = capsys.readouterr().err
    assert rc == 1 and message in err and "(the default)" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.npz"))


def test_the_decompressor_skate_term_is_deterministic_and_changes_the_decompressor(torch, demo_db, tiny, tiny_settings):
    from engine.learned.train import train_model
    from engine.runtime.player import playback_data

    def decompressor(weight: float):
        model, _, _ = train_model(demo_db, playback_data(demo_db), tiny_settings(decompressor_skate_weight=weight,
                                  codebook_size=0), stages=("decompressor",), init=tiny[0], log=lambda s: None)
        return model.decompressor.layers[0][0]

    first = decompressor(2.0)
    assert np.all(np.isfinite(first)) and np.array_equal(first, decompressor(2.0))
    assert not np.allclose(first, decompressor(0.0))
