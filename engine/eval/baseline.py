"""The classic state-machine baseline that motion matching replaces, run through the same scenarios.

States idle / walk / run (and strafe left / right, walk back when the data has them) each own one
looping clip picked from the database by its median root velocity. The desired speed (with
hysteresis) picks the state; a state change or a loop wrap cross-fades over `crossfade` seconds; the
root turns toward the simulated facing with a damper and moves with the playing clip's root motion.
It exposes the Character's `update(dt, inputs, policy=None) -> FrameOutput`, so the runner and the
metrics treat both alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import StatematchError
from engine.core.settings_check import check_fields as _check_fields
from engine.core.spring import damper_exact
from engine.database.model import MotionDatabase
from engine.eval import settings_rules as _rules
from engine.runtime.character import FrameOutput
from engine.runtime.intent import Inputs, IntentSettings, compute_intent, wrap_angle
from engine.runtime.player import playback_data, root_displacement, sample_pose
from engine.runtime.pose import forward_kinematics_levels, kinematic_levels
from engine.runtime.trajectory import SimState, SimulationSettings, predict, step_simulation

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class BaselineSettings:
    """Tunables of the state-machine baseline."""

    def __post_init__(self) -> None:  # a bad value fails here, naming the field (engine.eval.settings_rules)
        _check_fields(self, _rules.BASELINE)

    intent: IntentSettings = IntentSettings()  # the same input mapping as the MM character
    simulation: SimulationSettings = SimulationSettings()  # only for the desired path it is measured against
    idle_speed: float = 0.3  # m/s: below this desired speed the idle state plays
    hysteresis: float = 0.15  # m/s either side of a threshold before the state changes
    crossfade: float = 0.25  # s of cross-fade on a state change or loop wrap
    turn_halflife: float = 0.1  # s: the root's facing is damped toward the simulated facing
    loop_margin: float = 0.15  # share of a clip skipped at each end when looping (starts and stops)
    min_clip_seconds: float = 1.0  # clips shorter than this are not picked


@dataclass(frozen=True)
class ClipChoice:
    """One state's clip: its range and loop window [start, stop) in seconds, its median root velocity."""

    state: str
    range_index: int
    loop_start: float
    loop_stop: float
    velocity: tuple[float, float]  # (lateral x, forward z) m/s in the root frame


def _range_velocities(db: MotionDatabase) -> FloatArray:
    """(R, 2) median root velocity (x, z) of each range in its own root frame."""
    local = quat.inv_rotate(np.asarray(db.root_rotations, dtype=np.float64),
                            np.asarray(db.root_velocities, dtype=np.float64))
    return np.array([np.median(local[a:b][:, [0, 2]], axis=0) if b > a else (0.0, 0.0) for a, b in db.ranges])


def choose_clips(db: MotionDatabase, settings: BaselineSettings) -> dict[str, ClipChoice]:
    """The clip of every state, chosen by how close each range's median velocity is to the state's."""
    data = playback_data(db)
    velocity = _range_velocities(db)
    turning = np.array([np.median(np.abs(db.root_angular_velocities[a:b])) if b > a else 0.0 for a, b in db.ranges])
    durations = np.array([data.duration(r) for r in range(db.num_ranges)])
    long_enough = durations >= settings.min_clip_seconds
    if not long_enough.any():
        long_enough = durations >= durations.max()
    walk, run = settings.intent.speeds("walk"), settings.intent.speeds("run")
    targets = {
        "walk": (0.0, walk.forward),
        "idle": (0.0, 0.0),
        "run": (0.0, run.forward),
        "walk_back": (0.0, -walk.back),
        "strafe_left": (walk.side, 0.0),
        "strafe_right": (-walk.side, 0.0),
    }
    choices: dict[str, ClipChoice] = {}
    for state, target in targets.items():
        # Straight clips only: 1 rad/s of turning counts like 1 m/s of velocity error.
        error = np.linalg.norm(velocity - np.asarray(target), axis=-1) + turning
        error = np.where(long_enough, error, np.inf)
        r = int(np.argmin(error))
        tolerance = max(0.5 * np.linalg.norm(target), 0.3)
        if state == "idle" and error[r] > settings.idle_speed:
            # No standing clip in the data: idle holds the walk clip's first loop pose.
            walk_choice = choices["walk"]
            choices["idle"] = ClipChoice("idle", walk_choice.range_index, walk_choice.loop_start,
                                         walk_choice.loop_start, (0.0, 0.0))
            continue
        if state not in ("idle", "walk", "run") and error[r] > tolerance:
            continue  # the data has no such motion: that state falls back to walk
        d = durations[r]
        choices[state] = ClipChoice(state, r, settings.loop_margin * d, (1.0 - settings.loop_margin) * d,
                                    (float(velocity[r, 0]), float(velocity[r, 1])))
    return choices


class BaselineController:
    """A speed-threshold state machine over looping clips, with cross-fades and a steered root."""

    def __init__(self, db: MotionDatabase, settings: BaselineSettings = BaselineSettings()) -> None:
        if db.num_frames == 0:
            raise StatematchError("the motion database has no frames to play")
        self.db = db
        self.settings = settings
        self.data = playback_data(db)
        self.clips = choose_clips(db, settings)
        self.policy = None
        self._levels = kinematic_levels(db.skeleton.parents)
        self.sim = SimState.at()
        self.root_position = np.zeros(3)
        self.root_yaw = 0.0
        self.state = "idle"
        self.time = self.clips["idle"].loop_start
        self.previous: tuple[str, float] | None = None  # the clip fading out and its time
        self.fade = 1.0  # 1 = fully on the current clip
        self.waypoint = 0

    def _pick_state(self, velocity: FloatArray, facing: float, strafe: bool) -> str:
        s = self.settings
        speed = float(np.hypot(velocity[0], velocity[2]))
        walk_run = 0.5 * (s.intent.speeds("walk").forward + s.intent.speeds("run").forward)
        low = s.idle_speed + (s.hysteresis if self.state == "idle" else -s.hysteresis)
        if speed < max(low, 0.05):
            return "idle"
        c, sn = math.cos(facing), math.sin(facing)
        lateral = velocity[0] * c - velocity[2] * sn
        forward = velocity[0] * sn + velocity[2] * c
        if strafe and abs(lateral) > abs(forward):
            state = "strafe_left" if lateral > 0 else "strafe_right"
            return state if state in self.clips else "walk"
        if strafe and forward < 0 and "walk_back" in self.clips:
            return "walk_back"
        high = walk_run + (-s.hysteresis if self.state == "run" else s.hysteresis)
        return "run" if speed > high else "walk"

    def update(self, dt: float, inputs: Inputs | Mapping[str, Any] | None = None, policy: Any = None) -> FrameOutput:
        """Advance by `dt` seconds (the same contract as Character.update; `policy` is ignored)."""
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0.0):
            raise StatematchError(f"update needs a finite dt >= 0 seconds, got {dt}")
        s = self.settings
        inputs = Inputs.coerce(inputs)
        intent = compute_intent(inputs, self.sim.position, self.sim.yaw, self.waypoint, s.intent)
        self.waypoint = intent.waypoint
        self.sim = step_simulation(self.sim, intent.velocity, intent.facing_yaw, dt, s.simulation)

        # State machine: speed thresholds pick the clip; a change starts a cross-fade.
        events: list[dict[str, Any]] = []
        jumped = False
        state = self._pick_state(intent.velocity, intent.facing_yaw, inputs.strafe)
        if state != self.state:
            events.append({"type": "state_change", "from": self.state, "to": state})
            self.previous, self.fade = (self.state, self.time), 0.0
            self.state, self.time = state, self.clips[state].loop_start
            jumped = True
        clip = self.clips[self.state]
        t0 = self.time
        if clip.loop_stop > clip.loop_start:
            self.time += dt
        if clip.loop_stop > clip.loop_start and self.time >= clip.loop_stop:  # loop: fade end -> loop start
            self.previous, self.fade = (self.state, min(self.time, clip.loop_stop)), 0.0
            self.time = clip.loop_start + (self.time - clip.loop_stop)
            t0 = clip.loop_start
            events.append({"type": "loop", "state": self.state})
            jumped = True
        self.fade = min(1.0, self.fade + dt / s.crossfade) if s.crossfade > 0 else 1.0

        rot, pos, _, _ = sample_pose(self.data, clip.range_index, self.time)
        move, dyaw = root_displacement(self.data, clip.range_index, t0, self.time)
        if self.previous is not None and self.fade < 1.0:
            prev_clip = self.clips[self.previous[0]]
            pt0 = self.previous[1]
            pt1 = min(pt0 + dt, self.data.duration(prev_clip.range_index))
            self.previous = (self.previous[0], pt1)
            prot, ppos, _, _ = sample_pose(self.data, prev_clip.range_index, pt1)
            pmove, pdyaw = root_displacement(self.data, prev_clip.range_index, pt0, pt1)
            w = self.fade * self.fade * (3.0 - 2.0 * self.fade)  # smoothstep
            rot = quat.slerp(prot, rot, w)
            pos = ppos + (pos - ppos) * w
            move = pmove + (move - pmove) * w
        else:
            self.previous = None

        # Root: facing damped toward the simulated character's (the same springs the MM character is
        # driven by, so both see the same input dynamics); translation from the clip's root motion.
        self.root_yaw = wrap_angle(self.root_yaw + float(damper_exact(0.0, wrap_angle(self.sim.yaw - self.root_yaw),
                                                                      s.turn_halflife, dt)))
        c, sn = math.cos(self.root_yaw), math.sin(self.root_yaw)
        self.root_position = self.root_position + np.array([move[0] * c + move[2] * sn, 0.0,
                                                            -move[0] * sn + move[2] * c])
        root_rotation = quat.from_yaw(self.root_yaw)
        roots = self.data.roots
        local_rot, local_pos = rot.copy(), np.array(pos, dtype=np.float64)
        local_rot[roots] = quat.mul(root_rotation, rot[roots])
        local_pos[roots] = quat.rotate(root_rotation, local_pos[roots]) + self.root_position
        global_positions = forward_kinematics_levels(self._levels, local_rot, local_pos)
        times = (1 / 3, 2 / 3, 1.0)
        traj, dirs, _ = predict(self.sim, intent.velocity, intent.facing_yaw, times, s.simulation)
        db_frame = self.data.frame(clip.range_index, self.time)
        return FrameOutput(
            local_rotations=local_rot, local_positions=local_pos, global_positions=global_positions,
            root_position=self.root_position.copy(), root_rotation=root_rotation,
            sim_position=self.sim.position.copy(), sim_yaw=self.sim.yaw,
            desired_velocity=intent.velocity, desired_yaw=intent.facing_yaw,
            range_index=clip.range_index, time=self.time, db_frame=db_frame, search=None,
            trajectory=traj, trajectory_directions=dirs,
            matched_trajectory=np.repeat(self.root_position[None], len(times), axis=0), trajectory_times=times,
            searched=False, jumped=jumped, events=events,
        )
