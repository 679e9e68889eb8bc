"""Layered pose blending: masks, blend curves, continuity, root handling and root motion."""

from __future__ import annotations

import numpy as np
import pytest

from engine.core import quat
from engine.core.errors import MontageError
from engine.montage.blend import curve_value, twist_angle
from engine.montage.model import SlotSpec
from engine.montage.player import MontageLayer
from engine.montage.slots import resolve_mask
from engine.montage.source import sample_clip
from montage_helpers import make_layer

UPPER = {"segments": [{"clip": "act"}], "slot": "UpperBody", "blend_in": {"time": 0.2}, "blend_out": {"time": 0.3}}
FULL = {"segments": [{"clip": "walk"}], "slot": "FullBody", "blend_in": {"time": 0.0}, "root_motion": "apply"}
UPPER_BONES = ["Spine", "Chest", "Head", "ArmL", "HandL", "ArmR", "HandR"]


def run_frames(layer, base_clip, frames, dt=1 / 30, start=0.0, on_frame=None):
    poses = []
    for f in range(frames):
        if on_frame:
            on_frame(f, layer)
        layer.advance(dt)
        rot, pos = sample_clip(base_clip, start + (f + 1) * dt)
        poses.append((rot, pos, layer.evaluate(rot, pos)))
    return poses


@pytest.mark.parametrize("curve", ["linear", "cubic", "hermite", "sine"])
def test_curves_are_monotone_from_0_to_1(curve):
    u = np.linspace(0, 1, 101)
    v = np.array([curve_value(curve, x) for x in u])
    assert v[0] == 0.0 and v[-1] == pytest.approx(1.0)
    assert np.all(np.diff(v) >= -1e-15)
    assert curve_value(curve, 0.5) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        curve_value("bouncy", 0.5)


def test_mask_resolution(skeleton):
    names = skeleton.names
    m = resolve_mask(SlotSpec(root="Spine"), skeleton)
    assert [names[j] for j in np.flatnonzero(m)] == UPPER_BONES
    m = resolve_mask(SlotSpec(root="Spine", depth=1), skeleton)
    assert [names[j] for j in np.flatnonzero(m)] == ["Spine", "Chest"]
    m = resolve_mask(SlotSpec(root="Spine", weights={"Spine": 0.25, "Hips": 0.5}), skeleton)
    assert m[names.index("Spine")] == 0.25 and m[names.index("Hips")] == 0.5 and m[names.index("Head")] == 1.0
    m = resolve_mask(SlotSpec(weights={"ArmL": 0.5}), skeleton)
    assert np.count_nonzero(m) == 1
    assert np.all(resolve_mask(SlotSpec(), skeleton) == 1.0)
    with pytest.raises(MontageError, match="did you mean 'Chest'"):
        resolve_mask(SlotSpec(bones=["Chets"]), skeleton)
    with pytest.raises(MontageError, match="not in the skeleton"):
        MontageLayer({}, None, skeleton, {"Bad": SlotSpec(root="Nope")})


def test_upper_body_slot_leaves_other_bones_bit_identical(source, skeleton):
    layer = make_layer(source, skeleton, wave=UPPER)
    base = source.clip("base")
    layer.play("wave")
    lower = [j for j, n in enumerate(skeleton.names) if n not in UPPER_BONES]
    upper = [skeleton.names.index(n) for n in UPPER_BONES]
    for rot, pos, out in run_frames(layer, base, 60):
        assert np.array_equal(out.local_rotations[lower], rot[lower])
        assert np.array_equal(out.local_positions[lower], pos[lower])
    assert not np.allclose(out.local_rotations[upper], rot[upper])


def test_upper_body_follows_the_montage_after_blend_in(source, skeleton):
    layer = make_layer(source, skeleton, wave=UPPER)
    base = source.clip("base")
    layer.play("wave")
    upper = [skeleton.names.index(n) for n in UPPER_BONES]
    dt = 1 / 30
    poses = run_frames(layer, base, 30, dt)
    for f, (rot, pos, out) in enumerate(poses):
        t = (f + 1) * dt
        m_rot, m_pos = sample_clip(source.clip("act"), t)
        if t >= 0.2 + 1e-9:
            assert out.slot_weights["UpperBody"] == 1.0
            assert np.allclose(out.local_rotations[upper], m_rot[upper], atol=1e-12, rtol=0)
        else:
            w = t / 0.2
            assert out.slot_weights["UpperBody"] == pytest.approx(w)
            expected = quat.slerp(rot[upper], m_rot[upper], w)
            assert np.allclose(quat.abs(out.local_rotations[upper]), quat.abs(expected), atol=1e-12)


def _max_step(poses, bones):
    steps = []
    for (_, _, a), (_, _, b) in zip(poses, poses[1:]):
        steps.append(np.max(quat.angle_between(a.local_rotations[bones], b.local_rotations[bones])))
    return np.array(steps)


@pytest.mark.parametrize("curve", ["linear", "hermite", "inertialize"])
def test_blend_in_and_out_are_continuous(source, skeleton, curve):
    spec = dict(UPPER, blend_in={"time": 0.3, "curve": curve}, blend_out={"time": 0.3, "curve": curve})
    layer = make_layer(source, skeleton, wave=spec)
    base = source.clip("base")
    upper = [skeleton.names.index(n) for n in UPPER_BONES]

    def script(f, layer):
        if f == 10:
            layer.play("wave")
        if f == 40:
            layer.stop()

    poses = run_frames(layer, base, 80, on_frame=script)
    steps = _max_step(poses, upper)
    # A continuous blend changes the pose per frame by at most the normal motion (the larger of the
    # base's and the montage's own per-frame rotation) plus the pose difference times the curve's
    # steepest slope times dt; a snap would jump by the whole difference at once.
    dt = 1 / 30
    normal, diff = 0.0, 0.0
    act = source.clip("act")
    r_base = np.stack([sample_clip(base, k * dt)[0][upper] for k in range(81)])
    r_act = np.stack([sample_clip(act, k * dt)[0][upper] for k in range(81)])
    for r in (r_base, r_act):
        normal = max(normal, float(np.max(quat.angle_between(r[1:], r[:-1]))))
    diff = float(np.max(quat.angle_between(r_base[:, None], r_act[None, :])))
    slope = {"linear": 1 / 0.3, "hermite": 1.5 / 0.3, "inertialize": (2 * np.log(2) / 0.075) / np.e}[curve]
    bound = normal + diff * slope * dt
    assert steps.max() <= 1.1 * bound, (curve, steps.max(), bound)
    assert bound < 0.5 * diff  # the bound is far below a snap
    assert not layer.instances  # blended out and removed
    # After the blend-out the pose is the base again (inertialization decays to nothing).
    rot, pos, out = poses[-1]
    assert np.allclose(out.local_rotations, rot, atol=1e-4)


def test_inertialized_blend_in_starts_at_the_pose_below(source, skeleton):
    spec = dict(UPPER, blend_in={"time": 0.3, "curve": "inertialize", "halflife": 0.05})
    layer = make_layer(source, skeleton, wave=spec)
    base = source.clip("base")
    layer.play("wave")
    layer.advance(0.0)
    rot, pos = sample_clip(base, 0.0)
    out = layer.evaluate(rot, pos)
    assert np.allclose(quat.abs(out.local_rotations), quat.abs(rot), atol=1e-9)
    poses = run_frames(layer, base, 30)
    m_rot, _ = sample_clip(source.clip("act"), 1.0)
    upper = [skeleton.names.index(n) for n in UPPER_BONES]
    assert np.max(quat.angle_between(poses[-1][2].local_rotations[upper], m_rot[upper])) < 1e-3


def test_later_slots_layer_over_earlier_ones(source, skeleton):
    full = dict(FULL, root_motion="ignore", segments=[{"clip": "act2"}])
    layer = make_layer(source, skeleton, full=full, wave=dict(UPPER, blend_in={"time": 0.0}))
    layer.play("full")
    layer.play("wave")
    layer.advance(0.5)
    rot, pos = sample_clip(source.clip("base"), 0.5)
    out = layer.evaluate(rot, pos)
    head = skeleton.names.index("Head")
    leg = skeleton.names.index("LegL")
    assert np.array_equal(out.local_rotations[head], sample_clip(source.clip("act"), 0.5)[0][head])
    assert np.array_equal(out.local_rotations[leg], sample_clip(source.clip("act2"), 0.5)[0][leg])


def test_full_body_root_stays_on_the_base_and_root_motion_is_returned(source, skeleton):
    layer = make_layer(source, skeleton, walk=FULL)
    hips = skeleton.names.index("Hips")
    layer.play("walk")
    base_rot, base_pos = sample_clip(source.clip("base"), 0.0)
    base_pos = base_pos.copy()
    base_pos[hips] = [3.0, 0.95, -2.0]
    base_pos[0] = [0.5, 0.0, 0.25]  # the joint above the hips carries placement: never the montage's
    base_rot = base_rot.copy()
    base_rot[0] = quat.from_yaw(0.3)
    total = np.zeros(3)
    yaw = 0.0
    for _ in range(30):
        layer.advance(1 / 30)
        out = layer.evaluate(base_rot, base_pos)
        total += quat.rotate(quat.from_yaw(yaw), out.root_motion.translation)
        yaw += out.root_motion.yaw
        assert out.local_positions[hips, 0] == 3.0 and out.local_positions[hips, 2] == -2.0
        assert np.array_equal(out.local_positions[0], base_pos[0]) and np.array_equal(out.local_rotations[0], base_rot[0])
        assert out.root_motion.weight == 1.0
        # The heading (twist about Y) is the base's; the rest of the rotation is the montage's.
        assert twist_angle(out.local_rotations[hips]) == pytest.approx(twist_angle(base_rot[hips]), abs=1e-9)
    walk = source.clip("walk")
    expected = sample_clip(walk, 1.0)[1][hips] - sample_clip(walk, 0.0)[1][hips]
    expected = quat.inv_rotate(quat.normalize(np.array([1.0, 0, 0, 0])), expected)
    heading0 = sample_clip(walk, 0.0)[0][hips]
    t0 = quat.normalize(np.array([heading0[0], 0.0, heading0[2], 0.0]))
    expected = quat.inv_rotate(t0, expected)
    expected[1] = 0.0
    assert np.allclose(total, expected, atol=0.02)
    assert np.linalg.norm(total) > 1.0  # ~1.2 m of travel in 1 s
    # With root_motion: ignore there is no displacement.
    layer2 = make_layer(source, skeleton, walk=dict(FULL, root_motion="ignore"))
    layer2.play("walk")
    layer2.advance(0.5)
    assert np.all(layer2.evaluate(base_rot, base_pos).root_motion.translation == 0.0)


def test_upper_body_montage_gives_no_root_motion(source, skeleton):
    layer = make_layer(source, skeleton, wave=dict(UPPER, segments=[{"clip": "walk"}], root_motion="apply"))
    layer.play("wave")
    layer.advance(0.5)
    assert np.all(layer.root_motion.translation == 0.0)


def test_bad_base_pose_shape_raises(source, skeleton):
    layer = make_layer(source, skeleton, wave=UPPER)
    with pytest.raises(MontageError, match="do not match"):
        layer.evaluate(np.zeros((3, 4)), np.zeros((3, 3)))


def test_default_slots_follow_the_skeleton_roles(source):
    from engine.montage.slots import default_slots
    from engine.motion.roles import bone_roles
    from engine.motion.synth import humanoid_skeleton

    sk = humanoid_skeleton()
    slots = default_slots(sk)
    assert list(slots) == ["FullBody", "UpperBody"]
    assert slots["UpperBody"].group != slots["FullBody"].group
    upper = resolve_mask(slots["UpperBody"], sk)
    hips = sk.names.index(bone_roles(sk)["hips"])
    assert upper[hips] == 0.0 and upper.sum() > 3


def test_update_is_advance_then_evaluate(source, skeleton):
    a = make_layer(source, skeleton, wave=UPPER)
    b = make_layer(source, skeleton, wave=UPPER)
    a.play("wave")
    b.play("wave")
    rot, pos = sample_clip(source.clip("base"), 0.5)
    pose, events = a.update(0.1, rot, pos)
    assert events == b.advance(0.1)
    assert np.array_equal(pose.local_rotations, b.evaluate(rot, pos).local_rotations)


def test_inertialized_stop_with_zero_time_is_still_continuous(source, skeleton):
    from engine.montage.model import BlendSpec

    layer = make_layer(source, skeleton, wave=dict(UPPER, blend_in={"time": 0.0}))
    base = source.clip("base")
    layer.play("wave")
    rot, pos = sample_clip(base, 0.5)
    layer.advance(0.5)
    before = layer.evaluate(rot, pos).local_rotations
    layer.stop(blend_out=BlendSpec(time=0.0, curve="inertialize", halflife=0.1))
    events = layer.advance(0.0)
    assert [e["type"] for e in events] == ["montage_blending_out", "montage_ended"]
    after = layer.evaluate(rot, pos).local_rotations
    assert np.allclose(quat.abs(after), quat.abs(before), atol=1e-9)  # no snap back to the base
    assert not layer.instances
    for _ in range(60):
        layer.advance(1 / 30)
        out = layer.evaluate(rot, pos)
    assert np.allclose(quat.abs(out.local_rotations), quat.abs(rot), atol=1e-4)


def _numpy_blend(rot, pos, bones, target_rot, target_pos, weights):
    """`blend_bones`' numpy form (what it did before the compiled `blend_rows`)."""
    from engine.montage.slerp import slerp_rows

    full = weights >= 1.0
    part = (weights > 0.0) & ~full
    rot[bones[full]] = target_rot[bones[full]]
    pos[bones[full]] = target_pos[bones[full]]
    if part.any():
        b, t = bones[part], weights[part]
        rot[b] = slerp_rows(rot[b], target_rot[b], t)
        pos[b] = pos[b] + (target_pos[b] - pos[b]) * t[:, None]


def test_compiled_blend_rows_equal_the_numpy_blend_bit_for_bit():
    from engine.montage.blend import blend_bones
    from engine.montage.slerp import COMPILED, blend_rows

    rng = np.random.default_rng(3)
    for trial in range(100):
        joints = 12
        rot, pos = quat.normalize(rng.normal(size=(joints, 4))), rng.normal(size=(joints, 3))
        target_rot, target_pos = quat.normalize(rng.normal(size=(joints, 4))), rng.normal(size=(joints, 3))
        bones = np.sort(rng.choice(joints, size=int(rng.integers(1, joints)), replace=False)).astype(np.int64)
        weights = (rng.choice([0.0, 1.0, 1.5, -0.2, 0.3, 1e-9, np.nan], size=len(bones)) if trial % 2
                   else rng.uniform(0.0, 1.0, len(bones)))
        mine, ref = (rot.copy(), pos.copy()), (rot.copy(), pos.copy())
        blend_bones(*mine, bones, target_rot, target_pos, weights)
        _numpy_blend(*ref, bones, target_rot, target_pos, weights)
        assert np.array_equal(mine[0], ref[0]) and np.array_equal(mine[1], ref[1]), trial
    # A bone outside the skeleton is left to numpy's rules (here an IndexError), nothing changed first.
    rot = np.zeros((3, 4))
    assert not blend_rows(rot, np.zeros((3, 3)), np.array([0, 5]), rot.copy(), np.ones((3, 3)), np.ones(2))
    assert not rot.any()
    with pytest.raises(IndexError):
        blend_bones(rot, np.zeros((3, 3)), np.array([0, 5]), rot.copy(), np.ones((3, 3)), np.ones(2))
    assert COMPILED or not blend_rows(rot, np.zeros((3, 3)), np.array([0]), rot.copy(), np.ones((3, 3)), np.ones(1))
