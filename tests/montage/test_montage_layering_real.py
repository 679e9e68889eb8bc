"""Real data: an UpperBody wave (Bandai dataset-2-actions) layered over a Bandai walk."""

from __future__ import annotations

import numpy as np
import pytest

from engine.montage.model import MontageSpec, SlotSpec
from engine.montage.player import MontageLayer
from engine.montage.source import ClipPoseSource, sample_clip
from engine.motion.contacts import foot_contacts
from engine.motion.kinematics import forward_kinematics

WAVE = "bandai-namco-nc/dataset-2-actions/dataset-2_wave-right-hand_normal_001.bvh"
WALK = "bandai-namco-nc/dataset-2/dataset-2_walk_normal_001.bvh"


def foot_skate(positions, contacts, fps):
    """Mean horizontal speed (m/s) of the feet over frames in contact."""
    speed = np.linalg.norm(np.diff(positions[..., [0, 2]], axis=0), axis=-1) * fps
    mask = contacts[1:] & contacts[:-1]
    return float(speed[mask].mean())


@pytest.mark.slow
def test_upper_body_wave_over_walk(mocap_dir):
    from engine.motion.bvh import load_bvh
    from engine.motion.roles import bone_roles

    path = mocap_dir / WAVE
    if not path.is_file():
        pytest.skip(f"{path} not present")
    wave = load_bvh(path)
    walk = load_bvh(mocap_dir / WALK)
    sk = walk.skeleton
    assert wave.skeleton.same_hierarchy(sk) is None
    roles = bone_roles(sk)
    slots = {"FullBody": SlotSpec(group="Full"), "UpperBody": SlotSpec(group="Upper", root=roles["spine"])}
    spec = MontageSpec(segments=[{"clip": "wave"}], slot="UpperBody", blend_in={"time": 0.3},
                       blend_out={"time": 0.3}, notifies=[{"name": "hello", "time": 2.0}])
    layer = MontageLayer({"wave": spec}, ClipPoseSource({"wave": wave}), sk, slots)
    assert layer.root_joint == sk.index(roles["hips"])

    fps = walk.fps
    dt = 1.0 / fps
    n = walk.num_frames - 1
    start_frame = 30
    out_r, out_p, base_r, base_p, events = [], [], [], [], []
    for f in range(n):
        if f == start_frame:
            layer.play("wave")
        events.extend((f, e) for e in layer.advance(dt))
        r, p = sample_clip(walk, (f + 1) * dt)
        o = layer.evaluate(r, p)
        out_r.append(o.local_rotations)
        out_p.append(o.local_positions)
        base_r.append(r)
        base_p.append(p)
    out_r, out_p, base_r, base_p = map(np.stack, (out_r, out_p, base_r, base_p))

    # Lower body (and hips, the root) bit-identical to the walk on every frame.
    upper = sk.descendants(sk.index(roles["spine"]))
    lower = [j for j in range(sk.num_joints) if j not in upper]
    assert {roles["hips"], roles["left_foot"], roles["right_foot"]} <= {sk.names[j] for j in lower}
    assert np.array_equal(out_r[:, lower], base_r[:, lower])
    assert np.array_equal(out_p[:, lower], base_p[:, lower])

    _, g_out = forward_kinematics(sk.parents, out_r, out_p)
    _, g_base = forward_kinematics(sk.parents, base_r, base_p)
    feet = [sk.index(roles["left_foot"]), sk.index(roles["right_foot"])]
    contacts = foot_contacts(g_base[:, feet], fps)
    assert contacts.any()
    skate_walk = foot_skate(g_base[:, feet], contacts, fps)
    skate_layered = foot_skate(g_out[:, feet], contacts, fps)
    assert abs(skate_layered - skate_walk) <= 0.05 * skate_walk

    # Events: the wave's notify, blend-out before its end, end; in frame order.
    kinds = [e["type"] for _, e in events]
    assert kinds == ["notify", "montage_blending_out", "montage_ended"]
    blend_out_frame = next(f for f, e in events if e["type"] == "montage_blending_out")
    end_frame = next(f for f, e in events if e["type"] == "montage_ended")
    assert end_frame - blend_out_frame in (8, 9, 10)  # 0.3 s at 30 fps

    # After the blend-in the upper body is the wave's (local rotations of the wave at its time).
    hand = sk.index(roles["right_hand"])
    for f in range(start_frame + 12, blend_out_frame):
        t = (f - start_frame + 1) * dt
        w_rot, _ = sample_clip(wave, t)
        assert np.allclose(out_r[f, upper], w_rot[upper], atol=1e-9)
    # ... so the waving hand moves differently from the walk's hand.
    assert np.max(np.linalg.norm(g_out[:, hand] - g_base[:, hand], axis=-1)) > 0.2

    # The blend-out returns continuously: no per-frame jump of the upper body (relative to the hips)
    # larger than the normal per-frame motion of the walk or the wave.
    hips = sk.index(roles["hips"])

    def rel_steps(g):
        rel = g[:, upper] - g[:, hips : hips + 1]
        return np.linalg.norm(np.diff(rel, axis=0), axis=-1).max(axis=1)

    _, g_wave = wave.global_transforms()
    normal = max(rel_steps(g_base).max(), rel_steps(g_wave).max())
    steps = rel_steps(g_out)
    assert steps[blend_out_frame - 1 : end_frame + 2].max() <= normal
    # And the pose is the walk again once the montage has ended.
    assert np.array_equal(out_r[end_frame + 1 :], base_r[end_frame + 1 :])
