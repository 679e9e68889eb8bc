"""Assemble a procedural clip: root path -> foot plans -> pelvis -> leg IK -> spine, head and arms."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import StatematchError
from engine.motion.clip import Clip
from engine.motion.synth.feet import foot_motion
from engine.motion.synth.gait import GRAVITY, RootPath, root_path, smoothstep
from engine.motion.synth.ik import two_bone_ik
from engine.motion.synth.skeleton import SHIN_LENGTH, THIGH_LENGTH, humanoid_skeleton
from engine.motion.synth.specs import CLIP_NAMES, CLIP_SPECS, ClipSpec

Array = npt.NDArray[np.float64]

LEG_REACH = 0.99
"""Share of the full leg length the IK may use; the hips are lowered rather than lock the knees."""
HEIGHT_SMOOTHING = 0.06
"""Window (s) over which the hips height is smoothed below the legs' reach limit."""

_X, _Y, _Z = np.eye(3)


def _rx(a: Array) -> Array:
    return quat.from_axis_angle(_X, a)


def _ry(a: Array) -> Array:
    return quat.from_axis_angle(_Y, a)


def _rz(a: Array) -> Array:
    return quat.from_axis_angle(_Z, a)


def generate_clip(name: str, fps: float = 60.0) -> Clip:
    """The procedural clip `name` (one of CLIP_NAMES) sampled at `fps`; deterministic.

    The root starts at the origin facing +Z. Raises StatematchError for an unknown name or a bad fps.
    """
    if name not in CLIP_SPECS:
        import difflib

        close = difflib.get_close_matches(name, CLIP_NAMES, n=1)
        raise StatematchError(
            f"no procedural clip named {name!r}",
            hint=f"did you mean {close[0]!r}?" if close else f"choose one of {', '.join(CLIP_NAMES)}",
        )
    if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise StatematchError(f"procedural clip fps must be a positive number, got {fps!r}")
    spec = CLIP_SPECS[name]
    num_frames = int(round(spec.duration * fps)) + 1
    path = root_path(spec, float(fps), num_frames)
    rotations, positions = _pose(spec, path, np.arange(num_frames) / float(fps))
    return Clip(humanoid_skeleton(), float(fps), rotations, positions, name=name)


def _smooth_below(x: Array, radius: int) -> Array:
    """A smooth curve that never exceeds x (F,): a sliding minimum, then a Gaussian of the same radius.

    Each blurred value averages minima over windows that all contain its own frame, so it stays <= x.
    """
    if radius < 1:
        return x.copy()
    padded = np.pad(x, radius, mode="edge")
    eroded = np.lib.stride_tricks.sliding_window_view(padded, 2 * radius + 1).min(axis=1)
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / (radius / 3.0)) ** 2)
    return np.convolve(np.pad(eroded, radius, mode="edge"), k / k.sum(), mode="valid")


def _pose(spec: ClipSpec, path: RootPath, t: Array) -> tuple[Array, Array]:
    skel = humanoid_skeleton()
    j = {n: i for i, n in enumerate(skel.names)}
    frames = t.size
    p = {k: path.at(t, v) for k, v in path.params.items()}
    yaw = path.at(t, path.yaw)
    root = path.at(t, path.positions)
    phase = path.at(t, path.phase)
    s = path.at(t, path.s)
    speed = path.at(t, path.speed)
    yaw_rate = path.at(t, path.yaw_rate)
    standing = 1.0 - smoothstep(speed / 0.3)
    yaw_q = quat.from_yaw(yaw)

    left = foot_motion(path, t, +1.0, 0.0)
    right = foot_motion(path, t, -1.0, 0.5)
    # Fore-aft separation of the feet in the root frame (left ahead > 0) drives pelvis twist and arm swing.
    sep = np.clip(quat.inv_rotate(yaw_q, left.ankle - right.ankle)[:, 2], -1.0, 1.0)

    # Pelvis: sway over the stance foot, bob twice a stride, twist with the legs, lean into turns.
    stance_mid = 0.5 * p["duty"]
    idle_sway = 0.012 * np.sin(2 * np.pi * t / 4.5) * standing
    sway = p["sway"] * s * np.cos(2 * np.pi * (phase - stance_mid)) + idle_sway
    bob = p["bob"] * np.minimum(s * 3.0, 1.0) * np.cos(4 * np.pi * (phase - stance_mid))
    forward = np.cos(spec.travel)
    lean = p["lean"] * np.clip(speed, 0.0, 1.0) * forward + (p["lean"] if spec.gait == "crouch" else 0.0) * (1 - s)
    turn_lean = -np.arctan(speed * yaw_rate / GRAVITY)
    twist = -p["twist"] * sep
    pelvis_q = quat.mul(yaw_q, quat.mul(_ry(twist), quat.mul(_rx(0.35 * lean), _rz(0.5 * turn_lean))))
    pelvis = root + quat.rotate(yaw_q, np.stack([sway, np.zeros(frames), np.zeros(frames)], -1))

    # Hips height: nominal with bob, lowered wherever a foot target would be out of the legs' reach.
    reach = LEG_REACH * (THIGH_LENGTH + SHIN_LENGTH)
    limit = np.full(frames, np.inf)
    for name, foot in (("LeftUpLeg", left), ("RightUpLeg", right)):
        hip0 = pelvis + quat.rotate(pelvis_q, skel.offsets[j[name]])
        d = foot.ankle - hip0
        horizontal2 = d[:, 0] ** 2 + d[:, 2] ** 2
        limit = np.minimum(limit, d[:, 1] + np.sqrt(np.maximum(reach**2 - horizontal2, 0.0)))
    nominal = p["height"] + bob - 0.02 * standing * (spec.gait != "crouch")
    fps = (len(t) - 1) / max(t[-1], 1e-9)
    height = np.minimum(_smooth_below(np.minimum(nominal, limit), int(round(HEIGHT_SMOOTHING * fps))), limit)
    pelvis[:, 1] = height

    rotations = quat.identity((frames, skel.num_joints))
    positions = np.broadcast_to(skel.offsets, (frames, skel.num_joints, 3)).copy()
    rotations[:, j["Hips"]] = pelvis_q
    positions[:, j["Hips"]] = pelvis

    # Legs: two-bone IK to the ankle targets, knees toward the pelvis' and the foot's forward.
    pelvis_fwd = quat.rotate(pelvis_q, _Z)
    for prefix, side, foot in (("Left", 1.0, left), ("Right", -1.0, right)):
        up, low, ft, toe = (j[prefix + n] for n in ("UpLeg", "Leg", "Foot", "Toe"))
        hip = pelvis + quat.rotate(pelvis_q, skel.offsets[up])
        pole = pelvis_fwd + 0.6 * quat.rotate(foot.rotation, _Z) + 0.15 * side * quat.rotate(pelvis_q, _X)
        thigh_q, shin_q = two_bone_ik(hip, foot.ankle, pole, THIGH_LENGTH, SHIN_LENGTH)
        rotations[:, up] = quat.inv_mul(pelvis_q, thigh_q)
        rotations[:, low] = quat.inv_mul(thigh_q, shin_q)
        rotations[:, ft] = quat.inv_mul(shin_q, foot.rotation)
        rotations[:, toe] = foot.toe

    # Spine counter-rotates the pelvis so the shoulders turn against the hips; it carries the lean.
    breath = 0.02 * np.sin(2 * np.pi * t / 3.7) * standing
    spine_q = quat.mul(_ry(-0.6 * twist), quat.mul(_rx(0.65 * lean / 3 + breath), _rz(0.3 * turn_lean)))
    for name in ("Spine", "Spine1", "Spine2"):
        rotations[:, j[name]] = spine_q
    look = np.clip(0.25 * yaw_rate, -0.4, 0.4) + 0.08 * np.sin(2 * np.pi * t / 5.3) * standing
    upright = -0.45 * lean - 0.4 * breath
    rotations[:, j["Neck"]] = quat.mul(_ry(0.4 * look + 0.4 * twist), _rx(upright))
    rotations[:, j["Head"]] = quat.mul(_ry(0.6 * look + 0.4 * twist), quat.mul(_rx(upright), _rz(-0.6 * turn_lean)))

    # Arms swing against the legs; the elbow bends a little more as an arm swings forward.
    swing = p["arm_swing"] * sep
    for prefix, sign, arm_swing in (("Left", 1.0, -swing), ("Right", -1.0, swing)):
        rotations[:, j[prefix + "Arm"]] = quat.mul(_rx(-arm_swing), _rz(-sign * p["arm_down"]))
        elbow = p["elbow"] + 0.5 * np.maximum(arm_swing, 0.0)
        rotations[:, j[prefix + "ForeArm"]] = _ry(-sign * elbow)
        rotations[:, j[prefix + "Hand"]] = _rz(-sign * 0.1)
    if spec.wave:
        _wave(rotations, j, t, spec.duration)
    return rotations, positions


def _wave(rotations: Array, j: dict[str, int], t: Array, duration: float) -> None:
    """Raise the right hand, wave it, lower it (blended over the gait's arm pose)."""
    envelope = smoothstep(t / 0.6) * (1.0 - smoothstep((t - (duration - 0.8)) / 0.6))
    beat = np.sin(2 * np.pi * 1.6 * np.maximum(t - 0.5, 0.0))
    upper = quat.mul(_ry(np.full_like(t, 0.5)), _rz(np.full_like(t, 0.3)))
    fore = _rz(-(np.pi / 2 + 0.1) + 0.4 * beat)
    hand = _rz(0.25 * beat)
    for name, target in (("RightArm", upper), ("RightForeArm", fore), ("RightHand", hand)):
        rotations[:, j[name]] = quat.slerp(rotations[:, j[name]], target, envelope[:, None])
