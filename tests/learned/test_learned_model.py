"""The model file and numpy inference: round trip, agreement with torch, no torch at runtime."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from engine.learned import ModelError, load_model
from engine.learned.inference import columns_from_rotations, decompress, rotations_from_columns
from engine.learned.model import JUMP_LANDINGS, NETWORKS


def test_round_trip_keeps_every_array_and_the_header(random_model, random_path):
    model = random_model
    loaded = load_model(random_path)
    for name in NETWORKS:
        a, b = getattr(model, name), getattr(loaded, name)
        assert a.shapes == b.shapes
        for (wa, ba), (wb, bb) in zip(a.layers, b.layers):
            assert np.array_equal(wa, wb) and np.array_equal(ba, bb)
    assert set(loaded.arrays) == set(model.arrays)
    assert loaded.header["latent_size"] == 4 and loaded.header["subsets"] == ["", "walk", "run"]
    assert loaded.header["layers"]["decompressor"] == model.decompressor.shapes
    assert loaded.header["format"] == "statematch-learned-model"


def test_a_damaged_or_foreign_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ModelError, match="not a readable"):
        load_model(bad)
    other = tmp_path / "other.npz"
    np.savez(other, header=np.frombuffer(json.dumps({"format": "x"}).encode(), dtype=np.uint8))
    with pytest.raises(ModelError, match="not a statematch learned model"):
        load_model(other)
    with pytest.raises(ModelError, match="no learned model"):
        load_model(tmp_path / "missing.npz")


def test_a_model_with_half_its_membership_set_is_a_clear_error(tiny_path, tmp_path):
    with np.load(tiny_path) as data:
        arrays = {k: data[k] for k in data.files if k != "membership_centroids"}
    assert "membership_features" in arrays  # the tiny model has tag subsets, so a set
    cut = tmp_path / "cut.npz"
    np.savez(cut, **arrays)
    with pytest.raises(ModelError, match="lacks membership_centroids"):
        load_model(cut)


def test_a_membership_set_without_its_code_scale_is_a_clear_error(tiny_path, tmp_path):
    """The int8 codes mean nothing without their per-column scale: never read them as features."""
    with np.load(tiny_path) as data:
        arrays = {k: data[k] for k in data.files if k != "membership_scale"}
    cut = tmp_path / "cut.npz"
    np.savez(cut, **arrays)
    with pytest.raises(ModelError, match="lacks membership_scale"):
        load_model(cut)


def _with_header(tiny_path, tmp_path, change):
    """A copy of the tiny model whose header is `change(header)`."""
    with np.load(tiny_path) as data:
        arrays = {k: data[k] for k in data.files}
    header = change(json.loads(arrays["header"].tobytes().decode("utf-8")))
    arrays["header"] = np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8)
    out = tmp_path / "changed.npz"
    np.savez(out, **arrays)
    return out


def test_a_header_with_an_unknown_jump_landing_is_refused(tiny_path, tmp_path):
    """Any value but codebook or projector is an error naming the file, the value and the fix, not a codebook."""
    bad = _with_header(tiny_path, tmp_path, lambda h: {**h, "jump_landing": "Projector"})
    with pytest.raises(ModelError) as caught:
        load_model(bad)
    text = str(caught.value)
    assert str(bad) in text and "'Projector'" in text and "allowed: codebook, projector" in text
    assert "--jump-landing codebook|projector" in text and "landing_on_projector()" in text


def test_a_header_without_jump_landing_still_reads_as_the_codebook(tiny_path, tmp_path):
    old = _with_header(tiny_path, tmp_path, lambda h: {k: v for k, v in h.items() if k != "jump_landing"})
    assert "jump_landing" not in load_model(old).header
    for landing in JUMP_LANDINGS:
        loaded = load_model(_with_header(tiny_path, tmp_path, lambda h: {**h, "jump_landing": landing}))
        assert loaded.header["jump_landing"] == landing


def test_a_network_refuses_rows_of_the_wrong_width_at_any_batch_size(tiny_path):
    net = load_model(tiny_path).projector
    width = net.layers[0][0].shape[0]
    for rows in (1, 2, 50):  # the compiled few-row kernel and numpy's BLAS alike
        assert net(np.zeros((rows, width))).shape[0] == rows
        for wrong in (width - 1, width + 1):
            with pytest.raises(ValueError, match=f"rows of {width} inputs"):
                net(np.zeros((rows, wrong)))


def test_numpy_inference_equals_the_torch_forward_pass(torch):
    from engine.learned.train import _mlp, to_numpy_mlp

    torch.manual_seed(3)
    net = _mlp(torch, [35, 64, 64, 29])
    x = torch.randn(50, 35)
    with torch.no_grad():
        want = net(x).numpy()
    got = to_numpy_mlp(net)(x.numpy())
    assert np.abs(got - want).max() <= 1e-5


def test_trained_decompressor_matches_torch_on_real_inputs(torch, tiny, demo_db):
    from engine.learned.train import _mlp

    model = tiny[0]
    sizes = [model.decompressor.layers[0][0].shape[0]] + [w.shape[1] for w, _ in model.decompressor.layers]
    net = _mlp(torch, sizes)
    linears = [m for m in net if m.__class__.__name__ == "Linear"]
    with torch.no_grad():
        for m, (w, b) in zip(linears, model.decompressor.layers):
            m.weight.copy_(torch.from_numpy(w.T.copy()))
            m.bias.copy_(torch.from_numpy(b))
        inputs = np.concatenate([demo_db.features[:40], tiny[2][:40]], axis=1)
        want = net(torch.from_numpy(inputs)).numpy()
    assert np.abs(model.decompressor(inputs) - want).max() <= 1e-5


def test_rotation_columns_round_trip():
    from engine.core import quat

    rng = np.random.default_rng(0)
    q = quat.normalize(rng.standard_normal((100, 4)))
    back = rotations_from_columns(columns_from_rotations(q))
    assert np.allclose(np.abs((back * q).sum(-1)), 1.0, atol=1e-9)


def test_decompressed_poses_are_unit_quaternions_and_finite(random_model, demo_db):
    poses = decompress(random_model, demo_db.features[:10], np.zeros((10, 4), np.float32))
    assert poses.rotations.shape == (10, demo_db.skeleton.num_joints, 4)
    assert np.allclose(np.linalg.norm(poses.rotations, axis=-1), 1.0)
    assert np.isfinite(poses.positions).all() and poses.contacts.dtype == bool


def test_runtime_inference_imports_no_torch(random_path):
    code = (
        "import sys\n"
        "from engine.learned import load_model\n"
        "from engine.runtime.character import Character\n"
        f"m = load_model({str(random_path)!r})\n"
        "c = Character(m, learned=m)\n"
        "for k in range(120): out = c.update(1 / 60, {'stick': (0.0, 1.0)})\n"
        "print('torch' in sys.modules, bool(__import__('numpy').isfinite(out.global_positions).all()))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "True"]


def test_the_compiled_kernels_follow_the_numpy_functions():
    from engine.core import quat
    from engine.learned.inference import rotations_from_columns
    from engine.learned.kernels import columns_to_quaternions, rotation_rates
    from engine.runtime.player import range_rates

    rng = np.random.default_rng(5)
    six = rng.normal(0, 1, (500, 6))
    np.testing.assert_allclose(columns_to_quaternions(six), rotations_from_columns(six), atol=1e-12)
    rot = quat.normalize(rng.normal(0, 1, (40, 3, 4)))
    rot[5:20] = quat.normalize(rot[5] + 0.05 * rng.normal(0, 1, (15, 3, 4)))  # small steps too
    ranges = np.array([[0, 12], [12, 13], [13, 40]], dtype=np.int64)
    np.testing.assert_allclose(rotation_rates(rot, ranges, 30.0), range_rates(rot, ranges, 30.0, True), atol=1e-9)


def test_the_compiled_root_path_follows_the_numpy_integration():
    from engine.core import quat
    from engine.learned.kernels import root_path_and_rates
    from engine.runtime.player import range_rates

    rng = np.random.default_rng(6)
    n, fps = 30, 30.0
    vel, yaw_rate, pos = rng.normal(0, 1, (n, 2)), rng.normal(0, 2, n), rng.normal(0, 1, (n, 4, 3))
    ranges = np.array([[0, 11], [11, 12], [12, 30]], dtype=np.int64)
    root_pos, root_yaw, root_rot, rates = root_path_and_rates(vel, yaw_rate, pos, ranges, fps)
    for a, b in ranges:  # each range from the origin: yaw and x/z summed frame by frame
        yaw = np.concatenate([[0.0], np.cumsum(yaw_rate[a:b - 1] / fps)])
        c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
        np.testing.assert_allclose(root_yaw[a:b], yaw, atol=1e-12)
        np.testing.assert_allclose(root_pos[a + 1:b, 0], np.cumsum((vel[a:b - 1, 0] * c + vel[a:b - 1, 1] * s) / fps))
        np.testing.assert_allclose(root_pos[a + 1:b, 2], np.cumsum((-vel[a:b - 1, 0] * s + vel[a:b - 1, 1] * c) / fps))
        assert not root_pos[a].any() and not root_pos[:, 1].any()
    np.testing.assert_allclose(root_rot, quat.from_yaw(root_yaw), atol=1e-6)
    np.testing.assert_allclose(rates, range_rates(pos, ranges, fps, False), atol=1e-12)


def test_the_compiled_forward_pass_and_rollout_equal_numpy():
    from engine.learned.inference import rollout
    from engine.learned.kernels import mlp_rows
    from engine.learned.model import LearnedModel, Mlp

    rng = np.random.default_rng(5)
    sizes = (12, 40, 40, 12)
    net = Mlp(tuple((rng.normal(0, 0.4, (a, b)).astype(np.float32), rng.normal(0, 0.1, b).astype(np.float32))
                    for a, b in zip(sizes[:-1], sizes[1:])))

    def blas(h):
        for i, (w, b) in enumerate(net.layers):
            h = h @ w + b
            h = np.maximum(h, 0.0) if i < len(net.layers) - 1 else h
        return h

    x = rng.standard_normal((9, 12)).astype(np.float32)
    flat, meta = net.packed
    np.testing.assert_allclose(mlp_rows(x, flat, meta, np.empty((9, 12), np.float32)), blas(x), atol=1e-5)
    np.testing.assert_allclose(net(x[0]), blas(x[0]), atol=1e-5)  # one row: the compiled path
    np.testing.assert_allclose(net(x), blas(x), atol=1e-5)  # nine rows: numpy's BLAS
    arrays = {"x_scale": np.full(8, 2.0, np.float32), "z_mean": np.full(4, 0.5, np.float32),
              "z_scale": np.full(4, 3.0, np.float32), "state_lo": np.full(12, -1.5, np.float32),
              "state_hi": np.full(12, 1.5, np.float32)}
    model = LearnedModel({"num_features": 8}, net, net, net, arrays)
    xs, zs = rollout(model, x[0, :8] * 2.0, x[0, 8:] * 3.0 + 0.5, 6)
    s = x[0].copy()
    for k in range(1, 6):  # the stepper's rule, by hand: s += net(s), kept within the bounds
        s = np.clip(s + blas(s), -1.5, 1.5)
        np.testing.assert_allclose(xs[k], s[:8] * 2.0, atol=1e-4)
        np.testing.assert_allclose(zs[k], s[8:] * 3.0 + 0.5, atol=1e-4)


def test_a_rows_pose_is_the_same_bits_whichever_rows_are_decoded_with_it(random_model, demo_db):
    """`decode_each` (the buffer's decoder: every row at once, `kernels.mlp_rows_together`) gives each row
    the bits `mlp_rows` gives it alone, so a buffer decoded a few states at a time equals one decoded at once;
    and a rollout resumed from one of its normalised states (`resume`) goes on as the rollout would have."""
    from engine.learned.inference import decode_each, resume, rollout
    from engine.learned.kernels import mlp_rows, mlp_rows_together

    model = random_model
    rng = np.random.default_rng(3)
    x = np.asarray(demo_db.features[100:114], dtype=np.float32)
    z = rng.normal(0, 1, (14, model.latent_size)).astype(np.float32)
    whole = decode_each(model, x, z)
    for a, b in ((0, 1), (1, 5), (5, 12), (12, 14)):
        assert np.array_equal(decode_each(model, x[a:b], z[a:b]), whole[a:b])
    flat, meta = model.decompressor.packed
    rows = np.concatenate([x, z], axis=1)
    alone = np.concatenate([mlp_rows(rows[i:i + 1], flat, meta, np.empty((1, int(meta[-1, 2])), np.float32))
                            for i in range(14)])
    assert np.array_equal(mlp_rows_together(rows, flat, meta, np.empty_like(alone)), alone)
    xs, zs, states = rollout(model, x[0], z[0], 10, states=True)
    rx, rz, rs = resume(model, states[4], 6)
    assert np.array_equal(rs, states[4:]) and np.array_equal(rx[1:], xs[5:]) and np.array_equal(rz[1:], zs[5:])
    assert not np.array_equal(xs[1], xs[0])  # (the stepper moved)


def test_integer_arrays_keep_their_dtype_through_the_file(tiny, tiny_path):
    model, loaded = tiny[0], load_model(tiny_path)
    assert loaded.arrays["membership_features"].dtype == np.int8  # the membership set's codes
    assert loaded.arrays["membership_labels"].dtype == np.int32
    assert loaded.arrays["codebook_members"].dtype == np.uint8
    for name, value in model.arrays.items():
        assert np.array_equal(loaded.arrays[name], value), name


def test_the_buffers_arrays_in_one_call_equal_the_functions_one_by_one(random_model, demo_db):
    """`kernels.buffer_arrays` (the learned buffer's playback arrays in one compiled call) gives, bit for
    bit, what `poses_from_rows`, `root_path_and_rates`, `rotation_rates` and the float32 conversions give."""
    from engine.learned.inference import decode_rows, poses_from_rows
    from engine.learned.kernels import buffer_arrays, root_path_and_rates, rotation_rates

    model = random_model
    frames = np.arange(40, 70)
    y = decode_rows(model, demo_db.features[frames], np.random.default_rng(2).normal(0, 1, (30, model.latent_size)))
    ranges = np.array([[0, 2], [2, 3], [3, 30]], dtype=np.int64)
    rot, pos, rates, vel, root_pos, root_yaw, root_rot, contacts = buffer_arrays(
        y, demo_db.skeleton.num_joints, ranges, 30.0)
    poses = poses_from_rows(model, y)
    want_pos, want_yaw, want_rot, want_vel = root_path_and_rates(poses.root_velocity, poses.yaw_rate,
                                                                 poses.positions, ranges, 30.0)
    for got, want in ((rot, poses.rotations.astype(np.float32)), (pos, poses.positions.astype(np.float32)),
                      (rates, rotation_rates(poses.rotations, ranges, 30.0).astype(np.float32)),
                      (vel, want_vel.astype(np.float32)), (root_pos, want_pos), (root_yaw, want_yaw),
                      (root_rot, want_rot), (contacts, poses.contacts)):
        assert got.dtype == want.dtype and got.shape == want.shape and np.array_equal(got, want)
    assert contacts.any() or not poses.contacts.any()
