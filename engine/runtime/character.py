"""One motion-matched character: `Character(db).update(dt, inputs) -> FrameOutput`, at any frame rate.

The whole frame reads top to bottom in `Character.update`: input → intent → simulation → predicted
trajectory → (search when due) → jump + inertialize (the pose and the root's own velocity) → advance
time (time-warped toward the simulation) → root motion → sync with the simulation → forward kinematics
→ foot locking → output. Everything a user tunes is in `CharacterSettings`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, replace
from typing import Any, Generic, Mapping, TypeVar

import numpy as np
import numpy.typing as npt

from engine.core import quat
from engine.core.errors import StatematchError
from engine.core.spring import damper_alpha
from engine.database.model import MotionDatabase
from engine.runtime import copying as _copying
from engine.runtime import inertialize as inert
from engine.runtime.footlift import SwingLift, foot_height_table
from engine.runtime.compiled_frame import Frame, covers
from engine.runtime.crowd_kernels import foot_lock_params
from engine.runtime.crowd_state import packed_row
from engine.runtime.footlock import FootLockState, legs_of, lock_feet_in_place, planted_heights, planted_toe_heights
from engine.runtime.frame_state import ArrayState
from engine.runtime.intent import Inputs, check_dt, compute_intent, wrap_angle
from engine.runtime.player import (
    PlaybackData, frame_pair, playback_data, root_displacement_xz, root_velocity_xz, sample_pose, cached_subset_run_ends,
)
from engine.runtime.pose import kinematic_levels
from engine.runtime.query_kernel import NUMBA as QUERY_NUMBA
from engine.runtime.query_kernel import matched_numba, query_numba
from engine.runtime.pose_kernel import (
    NUMBA, pose_frame_numba, pose_frame_numpy, slerp_numba, transition_numba,
)
from engine.runtime.settings import CharacterSettings
from engine.runtime.trajectory import SimState, TrajectoryHistory, step_and_predict, trajectory_at
from engine.runtime.warp import WarpState, apply_warp, apply_warp_compiled, step_warp, warp_targets
from engine.search import MatchPolicy
from engine.search.request import SearchRequest
from engine.search.result import SearchResult
from engine.search.calm import holds_give_way
from engine.search.settings import forced_search_settings

FloatArray = npt.NDArray[np.float64]

_TRAJECTORY_KINDS = ("trajectory_position", "trajectory_direction", "trajectory_velocity")
DEFAULT_TIMES = (1 / 3, 2 / 3, 1.0)


@dataclass(frozen=True, eq=False)
class FrameOutput:
    """What one `update` produced.

    local_rotations (J, 4) / local_positions (J, 3): the shown pose in the skeleton's local space, root
    joints in world space (ready for BVH); global_positions (J, 3) world; root_position (3,) and
    root_rotation (4,): the character root; sim_position (3,) / sim_yaw: the simulated character;
    desired_velocity (3,) / desired_yaw: what the input asked for this frame;
    range_index / time / db_frame: where the player is; search: the last SearchResult (None before
    any); trajectory / trajectory_directions (S, 3): the predicted world samples at `trajectory_times`;
    matched_trajectory (S, 3): the current database frame's trajectory samples placed in the world;
    searched / jumped: whether this frame searched / jumped; events: dicts with a `type`;
    curves: montage curve name -> value this tick (a graph character's montages; empty otherwise);
    warp_angle: the orientation warp's turn of the lower body (rad, 0 without warping).
    """

    local_rotations: FloatArray
    local_positions: FloatArray
    global_positions: FloatArray
    root_position: FloatArray
    root_rotation: FloatArray
    sim_position: FloatArray
    sim_yaw: float
    desired_velocity: FloatArray
    desired_yaw: float
    range_index: int
    time: float
    db_frame: int
    search: Any
    trajectory: FloatArray
    trajectory_directions: FloatArray
    matched_trajectory: FloatArray
    trajectory_times: tuple[float, ...]
    searched: bool
    jumped: bool
    events: list[dict[str, Any]]
    curves: dict[str, float] = field(default_factory=dict)
    warp_angle: float = 0.0  # rad: the orientation warp's hips turn this frame (engine.runtime.warp; 0 when off)

    @property
    def root_yaw(self) -> float:
        return float(quat.yaw(self.root_rotation))


_NEW = object.__new__


class _ReportField:
    """A report field of `ReportedOnRead` (db_frame, range_index, time): made with the other two the first
    time any of them is read, then a plain value (a write, as the dataclass's own __init__ makes, sets it)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        if obj is None:
            return self
        d = obj.__dict__
        if self.name not in d:
            d["db_frame"], d["range_index"], d["time"] = d.pop("_pending_report")()
        return d[self.name]

    def __set__(self, obj: Any, value: Any) -> None:
        obj.__dict__[self.name] = value


def _plain_frame(fields: dict[str, Any]) -> FrameOutput:
    """A FrameOutput with these fields (what a ReportedOnRead pickles or copies as)."""
    made = _NEW(FrameOutput)
    made.__dict__.update(fields)
    return made


class ReportedOnRead(FrameOutput):
    """A learned character's FrameOutput whose `db_frame`, `range_index` and `time` (the database frame nearest
    to the shown state: an exact search of tens of microseconds, engine.runtime.learned_source) are made
    when one of them is first read, so a game that never reads them does not pay for them. The same values
    as an eager report; a copy or pickle is a plain FrameOutput with them filled."""

    db_frame = _ReportField()
    range_index = _ReportField()
    time = _ReportField()

    def __reduce__(self) -> tuple:
        return _plain_frame, ({f.name: getattr(self, f.name) for f in dataclasses.fields(FrameOutput)},)


def reported_frame(fields: dict[str, Any], learned: Any) -> FrameOutput:
    """The FrameOutput of these fields (every field, `db_frame` the player's frame). With a learned source
    its report replaces db_frame, range_index and time: at once where it is a look-up, else when first read."""
    cls = FrameOutput
    if learned is not None:
        found = learned.report_later(fields["db_frame"])
        if callable(found):
            cls = ReportedOnRead
            del fields["db_frame"], fields["range_index"], fields["time"]
            fields["_pending_report"] = found
        else:
            fields["db_frame"], fields["range_index"], fields["time"] = found
    out = _NEW(cls)
    out.__dict__.update(fields)
    return out


def _turn(x: float, z: float, yaw: float) -> tuple[float, float]:
    """A ground-plane vector (x, z) rotated by `yaw` about +Y: from a root's own frame into the world."""
    c, s = math.cos(yaw), math.sin(yaw)
    return x * c + z * s, -x * s + z * c


def _cached_planted_heights(db: Any, legs: tuple) -> FloatArray | None:
    """`planted_heights` (a median over the database's contact frames: milliseconds on the real ones),
    once per database and legs; each character gets its own copy."""
    key = ("runtime.planted_heights", tuple(leg.foot for leg in legs))
    cache = db._cache
    if key not in cache:
        cache[key] = planted_heights(db, legs)
    found = cache[key]
    return None if found is None else found.copy()


_SEARCH: list[Any] = []  # the search layer's entry point, resolved on the first search (once it is importable)


def _search(db: MotionDatabase, request: SearchRequest, backend: str) -> Any:
    if not _SEARCH:
        from engine.search import search

        _SEARCH.append(search)
    return _SEARCH[0](db, request, backend=backend)


def run_steps(steps: Any, db: MotionDatabase, backend: str) -> Any:
    """Drive a frame generator (`Character.steps`, `GraphCharacter.steps`) to its end, answering each
    SearchRequest it yields with `search(db, request, backend)`; returns the generator's value."""
    try:
        request = next(steps)
        while True:
            request = steps.send(_search(db, request, backend))
    except StopIteration as done:
        return done.value


class Deferred:
    """A search record made when first read: `source.record(index, name)` is a crowd search's `last_request` or
    `last_search` (engine.runtime.crowd, which builds no request or result objects for searches nobody reads);
    the same object on every read. A copy or pickle carries the records themselves. The price on a single
    character: each read of `last_search` / `last_request` goes through a descriptor (`_DeferredField`), a
    dict look-up and a type check more than a plain attribute."""

    __slots__ = ("source", "index")

    def __init__(self, source: Any, index: int) -> None:
        self.source, self.index = source, index

    def __reduce__(self) -> tuple:
        made = (self.source.record(self.index, "last_request"), self.source.record(self.index, "last_search"))
        return (Deferred, (_Made(made), 0))


class _Made:
    """A Deferred's records once made (its copies and pickles)."""

    __slots__ = ("made",)

    def __init__(self, made: tuple) -> None:
        self.made = made

    def record(self, index: int, name: str) -> Any:
        return self.made[0] if name == "last_request" else self.made[1]


_Record = TypeVar("_Record")


class _DeferredField(Generic[_Record]):
    """A Character attribute that may hold a Deferred: made and kept on first read (a write into the instance
    dict, which wakes no parked crowd character: engine.runtime.crowd_park)."""

    def __init__(self, name: str) -> None:
        self.name, self.slot = name, "_" + name

    def __get__(self, obj: Any, owner: Any = None) -> _Record:
        if obj is None:
            return self  # type: ignore[return-value]  # (read on the class: the descriptor itself)
        d = obj.__dict__
        value = d.get(self.slot)
        if type(value) is Deferred:
            value = d[self.slot] = value.source.record(value.index, self.name)
        return value

    def __set__(self, obj: Any, value: _Record | Deferred) -> None:
        obj.__dict__[self.slot] = value


class Character(ArrayState):
    """A motion-matched character driven by input, one `update(dt, inputs)` per frame.

    db: the motion database; policy: the active MatchPolicy (tag subset, search settings, interrupt
    mode) — assign `character.policy` (or pass `policy=` to update) to change it any frame; settings:
    CharacterSettings. The first update always searches (with no current frame).
    Tag compliance: every played frame stays in the policy's subset (while the current frame is in it):
    when playing on would leave it, a search is forced (reason `subset_end`), and when nothing better
    survives the subset's last frame is held rather than playing out of it.
    learned: a LearnedModel (engine.learned): learned motion matching in the same frame loop — the
    projector searches, the stepper steps and the decompressor gives poses (engine.runtime.learned_source);
    DecompressorOnly(model): the lookup search on `db`'s features, poses from the decompressor;
    `db` may then be the database it was trained on (for reporting nearest frames) or the model itself.
    """

    # the latest SearchResult (None before the first search)
    last_search: _DeferredField[SearchResult | None] = _DeferredField("last_search")
    # the latest search's SearchRequest (for debuggers)
    last_request: _DeferredField[SearchRequest | None] = _DeferredField("last_request")

    def __init__(self, db: Any, policy: MatchPolicy | None = None,
                 settings: CharacterSettings = CharacterSettings(), learned: Any | None = None) -> None:
        self._learned = None
        if learned is not None:  # the hook: a generated buffer replaces the database (see learned_source)
            from engine.runtime.learned_source import learned_source

            self._learned = learned_source(learned, db if isinstance(db, MotionDatabase) else None)
            db = self._learned.db
        if db.num_frames == 0 or db.num_ranges == 0:
            raise StatematchError("the motion database has no frames to play")
        self.db = db
        self.settings = settings
        self.policy = policy if policy is not None else MatchPolicy()
        self.data: PlaybackData = playback_data(db)
        self._levels = kinematic_levels(db.skeleton.parents)
        self._layout_channels(db)
        self._legs = legs_of(db)
        # The numbers the frame carries, in one row of arrays (frame_state.ArrayState: the attributes below).
        # (with the compiled frame's argument rows beside them: compiled_frame.py)
        self._st = packed_row(db.skeleton.num_joints, len(self._legs), len(self._future_times),
                              len(self._output_times) if self._matched_channel is not None else 0,
                              len(foot_lock_params(settings.foot_lock, 1.0 / 60.0)), db.features.shape[1])
        start = np.array(settings.start_position, dtype=np.float64)
        start[1] = 0.0
        self.sim = SimState.at(start, settings.start_yaw)
        self.history = TrajectoryHistory(settings.simulation.history_seconds)
        self.root_position = start.copy()
        self.root_yaw = float(settings.start_yaw)
        self.range_index = 0
        self.time = 0.0
        self.clock = 0.0
        self.waypoint = 0
        self.offsets = inert.Offsets.zeros(db.skeleton.num_joints)
        self._offset_halflife = self.settings.inertialization_halflife  # of the offsets now decaying
        self._root_offset = inert.RootOffset()  # the root's own velocity offset after a jump
        self._rate = 1.0  # the clip's playback rate last frame (time warping)
        self._frame_start_yaw = self.root_yaw  # the root's facing when this frame's root motion began
        self._animation_move = (0.0, 0.0, 0.0)  # this frame's root motion (world x, z and yaw), before sync
        self.last_search = None
        self.last_request = None
        self._search_timer = 0.0
        self._spike_timer = 0.0
        self._last_jump_clock = -math.inf  # when the clip now playing was jumped to
        self._started = False
        self._prev_policy: MatchPolicy | None = self.policy
        self._prev_desired_velocity: FloatArray | None = None
        self._prev_desired_yaw = float(settings.start_yaw)
        self._prev_velocity_change = 0.0
        self._prev_rotation_change = 0.0
        self._selected: list[tuple[int, float]] = []
        self._run_ends: dict[str, npt.NDArray[np.int64]] = {}
        self._parents = np.asarray(db.skeleton.parents, dtype=np.int64)
        kernel = settings.pose_kernel
        if kernel == "auto":
            kernel = "numba" if NUMBA else "numpy"
        if kernel == "numba" and not NUMBA:
            raise StatematchError("the numba pose kernel was asked for but numba is not installed",
                                  hint="pip install 'statematch[fast]' or use pose_kernel='numpy'")
        if kernel not in ("numba", "numpy"):
            raise StatematchError(f"unknown pose kernel {kernel!r}", hint="use 'auto', 'numba' or 'numpy'")
        self._pose_frame = pose_frame_numba if kernel == "numba" else pose_frame_numpy
        self._slerp = slerp_numba if kernel == "numba" else quat.slerp
        self._transition = transition_numba if kernel == "numba" else inert.transition
        self._apply_warp = apply_warp_compiled if kernel == "numba" else apply_warp
        self._compiled_query = kernel == "numba" and QUERY_NUMBA
        self._st.lock_state[0] = FootLockState.empty(len(self._legs)).data
        self._foot_lock = FootLockState(self._st.lock_state[0])  # a view of the row
        # (a learned source plays a short generated buffer: it gives the planted heights of the data it learned)
        self._planted_heights = ((_cached_planted_heights(db, self._legs) if self._learned is None
                                  else self._learned.planted_heights(self._legs)) if self._legs else None)
        self._planted_toes = (planted_toe_heights(db, self._legs, self._planted_heights)
                              if self._legs and settings.foot_lock.kinematic_toe else None)
        self._warp = WarpState()
        # Swing-foot clearance: its height table is the database's own poses (a learned source replaces the
        # table with its buffer's whenever it regenerates the buffer).
        self._lift = (SwingLift(self._legs, foot_height_table(db, self._legs))
                      if self._legs and settings.foot_lock.enabled and settings.foot_lock.swing_lift_halflife > 0.0
                      else None)
        if self._lift is not None:
            self._lift.state = self._st.lift_state[0]  # a view of the row
        self._alphas: tuple[float, Any, tuple[float, float, float]] = (math.nan, None, (0.0, 0.0, 0.0))
        self._covered_for: Any = None  # the settings `_compiled` was decided for
        self._compiled = False  # whether the compiled kernels run this character's frames (compiled_frame.covers)
        self._frame: Frame | None = None  # its compiled frame, made on first use
        self.history.push(0.0, self.sim)

    def __deepcopy__(self, memo: dict) -> "Character":
        """A copy that runs on its own, sharing the database and plans (engine.runtime.copying)."""
        return _copying.deep_copy(self, memo)

    def __copy__(self) -> "Character":
        return _copying.shallow_copy(self)

    def __reduce__(self) -> tuple:
        return _copying.reduce(self)  # its state with the buffer views kept as views (engine.runtime.copying)

    def _layout_channels(self, db: MotionDatabase) -> None:
        """Which feature columns the prediction fills, and at which sample times."""
        channels = [c for c in db.feature_layout.channels if c.kind in _TRAJECTORY_KINDS]
        times = sorted({float(t) for c in channels for t in c.times})
        self._times = np.array(times, dtype=np.float64)
        self._past = self._times < 0.0
        self._has_past = bool(self._past.any())
        self._future_times = self._times[~self._past]
        self._channels = [(c.kind, c.start, [times.index(float(t)) for t in c.times]) for c in channels]
        # For _query: per trajectory column pair, its kind (row of the stacked samples), time and x column.
        layout = [(_TRAJECTORY_KINDS.index(kind), t, start + 2 * k) for kind, start, idx in self._channels
                  for k, t in enumerate(idx)]
        self._query_layout = tuple(np.array([row[i] for row in layout], dtype=np.int64) for i in range(3))
        self._query_layout += (self._query_layout[2] + 1,)
        pos = [c for c in channels if c.kind == "trajectory_position"]
        self._matched_channel = pos[0] if pos else None
        self._output_times = tuple(float(t) for t in pos[0].times) if pos else DEFAULT_TIMES
        self._output_idx = np.array([int(np.searchsorted(self._times, t)) for t in self._output_times], dtype=np.int64)
        # The usual layout: the output times are every sample time, in order (no past samples), so the
        # predicted samples are shown as they are.
        self._output_all = bool(np.array_equal(self._output_idx, np.arange(len(self._times))))
        # For _tracks: the future samples' x columns of the position and direction channels and their times.
        future = [(c.kind, c.start + 2 * k, float(t)) for c in channels for k, t in enumerate(c.times) if float(t) > 0.0]
        self._track_pos = [(col, t) for kind, col, t in future if kind == "trajectory_position"]
        self._track_dir = [col for kind, col, _ in future if kind == "trajectory_direction"]

    def update(self, dt: float, inputs: Inputs | Mapping[str, Any] | None = None,
               policy: MatchPolicy | None = None, blend: Any | None = None) -> FrameOutput:
        """Advance the character by `dt` seconds (any value >= 0) under this frame's input.

        blend: how a jump made this frame is shown — an object with `mode` ("inertialize" or "none", a
        cut) and `halflife` (seconds, None for the settings' default), e.g. a graph transition's `blend:`.
        """
        return run_steps(self.steps(dt, inputs, policy, blend), self.db, self.settings.search_backend)

    # The frame, top to bottom.
    def steps(self, dt: float, inputs: Inputs | Mapping[str, Any] | None = None,
              policy: MatchPolicy | None = None, blend: Any | None = None):
        """`update` as a generator: yields the frame's SearchRequest (when it searches), takes its
        SearchResult back by `send`, and returns the FrameOutput (StopIteration.value). A crowd answers
        many characters' requests with one batched search this way (`engine.runtime.crowd`).

        Where the compiled kernels cover the frame (engine.runtime.compiled_frame.covers: numba, a stick
        input, no warping, ...) it runs as the crowd's two kernels with N = 1; otherwise as the Python frame
        below (`_python_steps`), the same motion."""
        dt = check_dt(dt)  # a real number of seconds in [0, MAX_DT] (intent.py)
        inputs = Inputs.coerce(inputs)
        if policy is not None:
            self.policy = policy
        if self.settings is not self._covered_for:
            self._covered_for = self.settings
            self._compiled = covers(self, learned=True)  # (a learned character too: its source searches)
        if (self._compiled and inputs.desired_velocity is None and inputs.path is None
                and self.policy.settings.hold_tracking_m <= 0.0):
            frame = self._frame
            if frame is None:
                frame = self._frame = Frame(self)
            return frame.steps(dt, inputs, blend)
        return self._python_steps(dt, inputs, blend)

    def _python_steps(self, dt: float, inputs: Inputs, blend: Any | None):
        """The frame in Python, stage by stage (as `steps`; dt checked, inputs coerced, policy set)."""
        s = self.settings
        data = self.data
        events: list[dict[str, Any]] = []

        # 1. Intent: desired velocity and facing from the input.
        intent = compute_intent(inputs, self.sim.position, self.sim.yaw, self.waypoint, s.intent)
        self.waypoint = intent.waypoint

        # 2. Input spikes: a sharp change in what is asked, detected on its falling edge.
        if self._prev_desired_velocity is None or dt <= 0.0:
            velocity_change = rotation_change = 0.0
        else:
            cx, cy, cz = (intent.velocity - self._prev_desired_velocity).tolist()
            # The sum written out as the compiled frame writes it: a BLAS dot may fuse its multiply-adds
            # on some CPUs, and the two frames must agree to the bit.
            velocity_change = math.sqrt(cx * cx + cy * cy + cz * cz) / dt
            rotation_change = abs(wrap_angle(intent.facing_yaw - self._prev_desired_yaw)) / dt
        spike = ((self._prev_velocity_change >= s.velocity_change_threshold > velocity_change)
                 or (self._prev_rotation_change >= s.rotation_change_threshold > rotation_change))
        if dt > 0.0:
            self._prev_velocity_change, self._prev_rotation_change = velocity_change, rotation_change
        self._prev_desired_velocity, self._prev_desired_yaw = intent.velocity, intent.facing_yaw

        # 3-4. Simulation sprung toward the intent, and its predicted trajectory at the database's sample
        # times (exact for any dt; past samples come from the history ring).
        self.sim, traj_pos, traj_dir, traj_vel = step_and_predict(
            self.sim, intent.velocity, intent.facing_yaw, dt, self._future_times, s.simulation)
        self.clock += dt
        if self._has_past:  # past samples come from the history ring, kept only for them
            self.history.push(self.clock, self.sim)
            past = trajectory_at(self.sim, intent.velocity, intent.facing_yaw, self._times[self._past],
                                 self.clock, self.history, s.simulation)
            traj_pos, traj_dir, traj_vel = (self._merge(f, p) for f, p in zip((traj_pos, traj_dir, traj_vel), past))

        # 5. Should we search this frame?
        self._search_timer -= dt
        self._spike_timer -= dt
        reason = None
        if not self._started:
            reason = "start"
        elif (self.policy is not self._prev_policy and self.policy != self._prev_policy
              and self._policy_interrupts(self._prev_policy, self.policy)):
            reason = "policy"
        elif self.time + dt >= data.duration(self.range_index):
            reason = "range_end"
        elif self._subset_limit(self.time) < self.time + dt - 1e-9:
            reason = "subset_end"  # playing on would leave the active subset (e.g. a short tagged run)
        elif spike and self._spike_timer <= 0.0:
            reason = "input"
            self._spike_timer = s.spike_cooldown
        elif self._search_timer <= 0.0:
            reason = "interval"
        self._prev_policy = self.policy

        # 6. Search: pose part from the current frame's features, trajectory part from the prediction.
        searched = jumped = False
        current = data.frame(self.range_index, self.time)
        if reason is not None:
            searched = True
            # Regular searches stay on a fixed grid of the interval (forced ones do not move it), so
            # every frame rate searches at nearly the same moments.
            while self._search_timer <= 0.0:
                self._search_timer += s.search_interval
            q_pos, q_vel = traj_pos, traj_vel
            if s.warp.orientation and s.warp.match:  # 6w. warp-aware matching (engine.runtime.warp)
                q_pos, q_vel = self._warp_turned(traj_pos, traj_vel)
            query = self._query(current, q_pos, traj_dir, q_vel)
            self._selected = [(f, t) for f, t in self._selected
                              if self.clock - t < self.policy.settings.reselect_history_s]
            request = SearchRequest(
                # At a range's (or the subset's) end playing on is no option, so there is no current frame to keep.
                query=query, tags=self.policy.tags,
                current_frame=current if self._started and reason not in ("range_end", "subset_end") else None,
                # (a forced search answers a changed command at once: no selection threshold)
                settings=self.policy.settings if reason == "interval" else forced_search_settings(self.policy.settings),
                history=tuple((f, self.clock - t) for f, t in self._selected),
            )
            self.last_request = request
            if self._learned is not None:  # the projector answers and regenerates the played buffer
                result = self._learned.search(self, request)
                data = self.data
                current = data.frame(self.range_index, self.time)
            else:
                result = yield request
            self.last_search = result
            best = int(result.frame)
            calm = self._calm_hold(reason, result, best, current)
            events.append({"type": "search", "reason": reason, "best_frame": best,
                           "cost": float(result.cost) if best >= 0 else None,
                           "kept_current": bool(result.kept_current) or calm is not None, "current_frame": current,
                           **({"held": calm} if calm is not None else {})})
            if best >= 0 and calm is None and (not self._started or (not result.kept_current and best != current)):
                jumped = True
                to_range = int(self.db.range_of_frame[best])
                to_time = data.time_of(best, to_range)
                dst = sample_pose(data, to_range, to_time, self._slerp)
                if self._started and blend is not None and blend.mode == "none":
                    self.offsets = inert.Offsets.zeros(self.db.skeleton.num_joints)  # a cut, as authored
                    self._root_offset = inert.RootOffset()
                elif self._started:
                    # 7. Inertialize: the shown pose stays where it was; the offset decays from here. The
                    # root too keeps its velocity and turning rate, easing into the new clip's.
                    src = sample_pose(data, self.range_index, self.time, self._slerp)
                    self.offsets = self._transition(self.offsets, src[0], src[2], src[1], src[3],
                                                    dst[0], dst[2], dst[1], dst[3])
                    self._root_offset = inert.root_transition(
                        self._root_offset, self._world_root_velocity(self.range_index, self.time),
                        self._world_root_velocity(to_range, to_time))
                    if self._lift is not None:
                        self._lift.start(to_time)
                self._offset_halflife = (blend.halflife if blend is not None and blend.halflife is not None
                                         else s.inertialization_halflife)
                events.append({"type": "jump", "from_frame": current, "to_frame": best,
                               "from_range": self.range_index, "to_range": to_range, "to_time": to_time})
                self._selected.append((best, self.clock))
                self._last_jump_clock = self.clock
                self.range_index, self.time = to_range, to_time
        self._started = True

        # 8. Advance time; past the range's end the last pose is held (a search was forced above), and so
        # is the last frame of the active subset when the search found nothing to leave it for.
        # The clip plays a little faster or slower to catch up with the simulation along its own direction
        # of travel (time warping): the feet stay planted, where sliding the root would skate them.
        t0 = self.time
        self._rate = self._playback_rate(dt)
        step = dt * self._rate
        end = data.duration(self.range_index)
        limit = self._subset_limit(t0)
        held = limit < min(t0 + step, end) - 1e-9
        self.time = max(t0, limit) if held else min(t0 + step, end)
        if t0 < end <= t0 + step and not held:
            events.append({"type": "range_end", "range": self.range_index,
                           "db_frame": int(self.data.ranges[self.range_index][1]) - 1})

        # 9. Root motion from the animation, then sync toward the simulation (pull, then clamp).
        lx, lz, dyaw = root_displacement_xz(data, self.range_index, t0, self.time if held else t0 + step)
        self._frame_start_yaw = self.root_yaw
        self._root_offset, offset_x, offset_z, offset_yaw = inert.root_decay(self._root_offset,
                                                                             self._offset_halflife, dt)
        move_x, move_z = _turn(lx, lz, self.root_yaw)
        move_x, move_z = move_x + offset_x, move_z + offset_z
        self.root_position = np.array([self.root_position[0] + move_x, self.root_position[1],
                                       self.root_position[2] + move_z])
        self.root_yaw = self.root_yaw + dyaw + offset_yaw
        self._animation_move = (move_x, move_z, dyaw + offset_yaw)  # this frame's own root motion, world
        self._sync(math.hypot(move_x, move_z), dt)

        # 10. Sample the pose at the new time, decay and apply the inertialization offsets, place it
        # under the character root and run forward kinematics (one pass, see pose_kernel).
        i0, i1, u = frame_pair(data, self.range_index, self.time)
        local_rot, local_pos, global_positions, self.offsets = self._pose_frame(
            self._levels, self._parents, data.roots, data.rotations[i0], data.rotations[i1],
            data.positions[i0], data.positions[i1], u if i1 != i0 else 0.0, self.offsets,
            self._offset_halflife, dt, self.root_yaw, self.root_position)
        if s.warp.orientation or s.warp.stride:
            global_positions = self._warped(local_rot, local_pos, global_positions, dt)
        if self._lift is not None:  # 10c. a swing foot the blend holds lower than its clip is lifted
            self._lift_swing_feet(local_rot, global_positions, i0, i1, u if i1 != i0 else 0.0, dt)
        if self._legs and s.foot_lock.enabled:
            # 11. Foot locking: planted feet stay put while blends and sync move the body.
            contacts = self.db.contacts[i0] & self.db.contacts[i1]
            # (With foot_lock.kinematic_contact, a foot the shown pose plants counts too: low and slow.)
            lock_feet_in_place(self._foot_lock, self._legs, contacts, self._parents, local_rot, global_positions,
                               dt, s.foot_lock, self.root_yaw, self._planted_heights, float(self.root_position[1]),
                               self._planted_toes)
        half = 0.5 * self.root_yaw
        root_rotation = np.array([math.cos(half), 0.0, math.sin(half), 0.0])

        db_frame = data.frame(self.range_index, self.time)
        matched = self._matched(db_frame)
        # FrameOutput(...) with every field, its instance dict filled at once (the frozen dataclass's
        # __init__ sets each of its 22 fields through object.__setattr__): the same record.
        return reported_frame({
            "local_rotations": local_rot, "local_positions": local_pos, "global_positions": global_positions,
            "root_position": self.root_position.copy(), "root_rotation": root_rotation,
            "sim_position": self.sim.position.copy(), "sim_yaw": self.sim.yaw,
            "desired_velocity": intent.velocity, "desired_yaw": intent.facing_yaw,
            "range_index": self.range_index, "time": self.time, "db_frame": db_frame, "search": self.last_search,
            "trajectory": self._output_samples(traj_pos), "trajectory_directions": self._output_samples(traj_dir),
            "matched_trajectory": matched, "trajectory_times": self._output_times,
            "searched": searched, "jumped": jumped, "events": events, "curves": {},
            "warp_angle": self._warp.angle if s.warp.orientation else 0.0}, self._learned)

    def apply_root_motion(self, translation: npt.ArrayLike, yaw: float, weight: float) -> tuple[FloatArray, float]:
        """Let a layered animation's root motion (a root-motion montage) drive the character this frame.

        Call after `update`: translation (3,) metres in the character's facing at the frame's start and
        yaw (rad), both already weighted, weight in [0, 1] (as `engine.montage.RootMotion`). The root
        then moves by (1 - weight) x its clip's own root motion + the given one, and the simulation is
        carried along by the same displacement, so the pull toward it does not fight the montage.
        Returns the world displacement (3,) and the yaw change applied on top of what `update` did.
        """
        weight = min(max(float(weight), 0.0), 1.0)
        move_x, move_z, move_yaw = self._animation_move
        t = np.asarray(translation, dtype=np.float64)
        dx, dz = _turn(t[0], t[2], self._frame_start_yaw)
        delta = np.array([dx - weight * move_x, 0.0, dz - weight * move_z])
        dyaw = float(yaw) - weight * move_yaw
        self.root_position = self.root_position + delta
        self.root_yaw = wrap_angle(self.root_yaw + dyaw)
        self.sim = replace(self.sim, position=self.sim.position + delta, yaw=wrap_angle(self.sim.yaw + dyaw))
        return delta, dyaw

    def _warped(self, local_rot: FloatArray, local_pos: FloatArray, global_positions: FloatArray,
                dt: float) -> FloatArray:
        """10b. Orientation / stride warping (engine.runtime.warp) toward the simulation's travel: the
        pose's local rotations change in place; returns the global positions to show."""
        s = self.settings
        wx, wz, _ = self._world_root_velocity(self.range_index, self.time)
        vx, vz = float(self.sim.velocity[0]), float(self.sim.velocity[2])
        self._warp = step_warp(self._warp, warp_targets((wx, wz), (vx, vz), s.warp), s.warp, dt)
        speed = math.hypot(vx, vz)
        travel = (vx / speed, vz / speed) if speed > 1e-9 else (0.0, 0.0)
        warped = self._apply_warp(self._warp, self._parents, local_rot, local_pos, self._legs, travel)
        return global_positions if warped is None else warped

    def _warp_turned(self, positions: FloatArray, velocities: FloatArray) -> tuple[FloatArray, FloatArray]:
        """6w. The predicted travel (positions about the root, velocities) turned back by the orientation
        warp the current clip would take toward the simulation's travel: a clip within the warp's reach of
        the prediction matches as well as one that travels along it (facings are left alone)."""
        wx, wz, _ = self._world_root_velocity(self.range_index, self.time)
        vx, vz = float(self.sim.velocity[0]), float(self.sim.velocity[2])
        angle = warp_targets((wx, wz), (vx, vz), self.settings.warp)[0]
        if angle == 0.0:
            return positions, velocities
        c, s = math.cos(-angle), math.sin(-angle)
        rx, rz = float(self.root_position[0]), float(self.root_position[2])
        pos, vel = positions.copy(), velocities.copy()
        px, pz = positions[:, 0] - rx, positions[:, 2] - rz
        pos[:, 0], pos[:, 2] = rx + px * c + pz * s, rz - px * s + pz * c
        vel[:, 0], vel[:, 2] = velocities[:, 0] * c + velocities[:, 2] * s, -velocities[:, 0] * s + velocities[:, 2] * c
        return pos, vel

    def _lift_swing_feet(self, local_rot: FloatArray, global_positions: FloatArray, i0: int, i1: int, u: float,
                         dt: float) -> None:
        """10c. Swing-foot clearance through a blend (engine.runtime.footlift): the pose changes in place."""
        lift = self._lift
        if lift.pending is None and not lift.active:  # `apply` would do nothing (most frames): skip its arguments
            return
        before = None if lift.pending is None else frame_pair(self.data, self.range_index, lift.pending)
        lift.apply(self._parents, local_rot, global_positions, self._foot_lock.data, (i0, i1, u), before,
                   float(self.root_position[1]), dt, self.settings.foot_lock.swing_lift_halflife,
                   (-math.cos(self.root_yaw), math.sin(self.root_yaw)), self.settings.foot_lock.soft_reach)

    def _calm_hold(self, reason: str, result: Any, best: int, current: int) -> str | None:
        """Why a regular search's jump is refused (None: it may jump): the clip has not yet played
        `min_segment_s`, the best candidate does not beat continuing by the relative `jump_margin` (either only
        while the clip travels the predicted way, `hold_direction_deg`), or the clip still tracks the prediction
        (`hold_tracking_m`, `_tracks`). Forced searches (any reason but "interval") may always jump."""
        rules = self.policy.settings
        if reason != "interval" or best < 0 or result.kept_current or best == current:
            return None
        cont = result.continuing_cost
        if self._learned is not None:  # a learned source decides its own jumps (its buffer follows them)
            calm = None
        elif self.clock - self._last_jump_clock < rules.min_segment_s:
            calm = "min_segment"
        elif rules.jump_margin > 0.0 and cont is not None and result.cost > (1.0 - rules.jump_margin) * cont:
            calm = "jump_margin"
        else:
            calm = None
        # (neither holds a clip that travels the wrong way: engine.search.calm)
        request = self.last_request
        if calm is not None and not (request is not None and holds_give_way(self.db, request, best)):
            return calm
        if rules.hold_tracking_m > 0.0 and self._tracks(current, rules.hold_tracking_m, rules.hold_heading_deg):
            return "tracking"
        return None

    def _tracks(self, frame: int, metres: float, degrees: float) -> bool:
        """Whether the frame's own future trajectory (its features) stays within `metres` x (sample time / last
        sample time) of the last request's predicted positions and within `degrees` of its directions."""
        request = self.last_request
        if request is None or not self._track_pos:
            return False
        raw = request.query.astype(np.float64) * self.db.feature_scale + self.db.feature_mean
        own = self.db.features[frame] * self.db.feature_scale + self.db.feature_mean
        last = max(t for _, t in self._track_pos)
        warp = max(self.settings.time_warp, 0.0)
        for col, t in self._track_pos:
            # Along the clip's own path the time warp absorbs up to `time_warp` of its distance; across it the
            # gap must stay within the tolerance.
            px, pz = own[col], own[col + 1]
            dx, dz = raw[col] - px, raw[col + 1] - pz
            reach = math.hypot(px, pz)
            if reach > 1e-9:
                along = (dx * px + dz * pz) / reach
                across = (dz * px - dx * pz) / reach
                along = max(abs(along) - warp * reach, 0.0)
            else:
                along, across = dx, dz
            if math.hypot(along, across) > metres * t / last:
                return False
        if self._track_dir:
            limit = math.cos(math.radians(degrees))
            for col in self._track_dir:
                ax, az, bx, bz = raw[col], raw[col + 1], own[col], own[col + 1]
                norm = math.hypot(ax, az) * math.hypot(bx, bz)
                if norm > 1e-12 and (ax * bx + az * bz) < limit * norm:
                    return False
        return True

    def _merge(self, future: FloatArray, past: FloatArray) -> FloatArray:
        out = np.empty((len(self._times), 3))
        out[~self._past] = future
        out[self._past] = past
        return out

    def _subset_limit(self, time: float) -> float:
        """Seconds into the current range up to which playback stays in the active policy's subset: the
        time of the last frame of the in-subset run holding the current frame (infinite without a tag
        query, or when the current frame is already outside the subset, e.g. under do_not_interrupt)."""
        tags = self.policy.tags
        if tags is None or self._learned is not None:  # learned: the projector keeps to the subset
            return math.inf
        run_ends = self._run_ends.get(tags)
        if run_ends is None:
            run_ends = self._run_ends[tags] = cached_subset_run_ends(self.db, tags)
        last = int(run_ends[self.data.frame(self.range_index, time)])
        return math.inf if last < 0 else self.data.time_of(last, self.range_index)

    def _policy_interrupts(self, old: MatchPolicy | None, new: MatchPolicy) -> bool:
        if new.interrupt == "force":
            return True
        if new.interrupt == "on_subset_change":
            return old is None or old.tags != new.tags
        return False

    def _query(self, frame: int, positions: FloatArray, directions: FloatArray, velocities: FloatArray
               ) -> npt.NDArray[np.float32]:
        """The search query: the current frame's raw features with the trajectory part replaced by the
        prediction, expressed in the character root's frame (as CONTRACTS.md defines), normalised."""
        db = self.db
        mean, scale = db.feature_mean, db.feature_scale
        c, s = math.cos(self.root_yaw), math.sin(self.root_yaw)
        if self._compiled_query:  # the same operations in one compiled call (engine.runtime.query_kernel)
            return query_numba(db.features, frame, mean, scale, self.root_position, c, s, positions, directions,
                               velocities, self._query_layout)
        # db.denormalize / db.normalize, inlined (the same float64 operations, without their checks).
        raw = db.features[frame].astype(np.float64) * scale + mean
        # The three kinds at once, (3, S, 3): the same elementwise products as one kind at a time.
        samples = np.stack((positions - self.root_position, directions, velocities))
        sx, sz = samples[:, :, 0], samples[:, :, 2]
        kinds, times, x_cols, z_cols = self._query_layout
        raw[x_cols] = (sx * c - sz * s)[kinds, times]
        raw[z_cols] = (sx * s + sz * c)[kinds, times]
        return ((raw - mean) / scale).astype(np.float32)

    def _output_samples(self, samples: FloatArray) -> FloatArray:
        if self._matched_channel is None or not len(self._times):
            return np.repeat(self.sim.position[None], len(self._output_times), axis=0)
        return samples if self._output_all else samples[self._output_idx]

    def _matched(self, frame: int) -> FloatArray:
        """World positions of the database frame's own trajectory-position samples under the character root."""
        ch = self._matched_channel
        if ch is None:
            return np.repeat(self.root_position[None], len(self._output_times), axis=0)
        key = ("runtime.matched_samples", ch.start, ch.stop)
        local = self.db._cache.get(key)
        if local is None:  # every frame's samples (F, S, 2) in its root frame, denormalised once
            cols = slice(ch.start, ch.stop)
            raw = self.db.features[:, cols].astype(np.float64) * self.db.feature_scale[cols] + self.db.feature_mean[cols]
            local = self.db._cache[key] = raw.reshape(len(raw), -1, 2)
        c, s = math.cos(self.root_yaw), math.sin(self.root_yaw)
        # Scalar arithmetic on the few samples (the same float64 operations as the array form, in order).
        rx, rz = float(self.root_position[0]), float(self.root_position[2])
        if self._compiled_query:  # the same arithmetic compiled (engine.runtime.query_kernel)
            return matched_numba(local, frame, rx, rz, c, s)
        return np.array([[rx + x * c + z * s, 0.0, rz - x * s + z * c] for x, z in local[frame].tolist()])

    def _world_root_velocity(self, range_index: int, time: float) -> tuple[float, float, float]:
        """The clip root's velocity at a player position as it shows under the character root now
        (x, z in the world, at this frame's playback rate) and its turning rate."""
        vx, vz, w = root_velocity_xz(self.data, range_index, time)
        wx, wz = _turn(vx, vz, self.root_yaw)
        return wx * self._rate, wz * self._rate, w * self._rate

    def _playback_rate(self, dt: float) -> float:
        """How fast the clip plays this frame: 1 ± at most `time_warp`, so that the root's own motion
        closes the gap to the simulation along the clip's direction of travel (halflife as the pull's)."""
        s = self.settings
        if s.time_warp <= 0.0 or dt <= 0.0:
            return 1.0
        vx, vz, _ = root_velocity_xz(self.data, self.range_index, self.time)
        speed = math.hypot(vx, vz)
        if speed < s.time_warp_min_speed:
            return 1.0
        wx, wz = _turn(vx, vz, self.root_yaw)
        lag = ((self.sim.position[0] - self.root_position[0]) * wx
               + (self.sim.position[2] - self.root_position[2]) * wz) / speed
        catch_up = lag * self._sync_alphas(dt)[2]
        rate = 1.0 + catch_up / (speed * dt)
        return min(max(rate, 1.0 - s.time_warp), 1.0 + s.time_warp)

    def _sync_alphas(self, dt: float) -> tuple[float, float, float]:
        """`damper_alpha` of the sync's position and rotation halflives and of the time warp's at `dt`,
        kept for the last dt (frames usually share one)."""
        cached = self._alphas
        if cached[0] != dt or cached[1] is not self.settings:
            s = self.settings
            cached = self._alphas = (dt, s, (damper_alpha(s.adjustment_position_halflife, dt),
                                             damper_alpha(s.adjustment_rotation_halflife, dt),
                                             damper_alpha(s.time_warp_halflife, dt)))
        return cached[2]

    def _sync(self, moved: float, dt: float) -> None:
        """Pull the character root toward the simulation, then clamp it within the allowed distance/angle.
        moved: metres the animation's own root motion covered this frame. Scalar code: this runs every frame."""
        s = self.settings
        sim = self.sim  # (read once: each read builds a record)
        sim_x, sim_z = float(sim.position[0]), float(sim.position[2])
        x, z = float(self.root_position[0]), float(self.root_position[2])
        alpha, rotation_alpha, _ = self._sync_alphas(dt)
        pull_x, pull_z = (sim_x - x) * alpha, (sim_z - z) * alpha
        if s.adjustment_velocity_ratio > 0.0:
            # Never slide faster than a fraction of the animation's own speed: keeps the feet planted.
            limit = s.adjustment_velocity_ratio * moved
            n = math.hypot(pull_x, pull_z)
            if n > limit:
                pull_x, pull_z = pull_x * (limit / n), pull_z * (limit / n)
        x, z = x + pull_x, z + pull_z
        if s.adjustment_turn_follow_rate > 0.0:  # the turn follow
            w = sim.angular_velocity
            gap = wrap_angle(sim.yaw - self.root_yaw)
            if abs(w) >= s.adjustment_turn_follow_rate and gap * w > 0.0:
                # the root lags a turning simulation: it turns at least at the simulation's rate (this frame's
                # turn less the clip's own, within the gap)
                sign = math.copysign(1.0, w)
                lacking = min(max(abs(w) * dt - sign * self._animation_move[2], 0.0), abs(w) * dt, abs(gap))
                self.root_yaw += sign * lacking
        self.root_yaw += wrap_angle(sim.yaw - self.root_yaw) * rotation_alpha
        dx, dz = x - sim_x, z - sim_z
        dist = math.hypot(dx, dz)
        if dist > s.clamp_distance:
            x, z = sim_x + dx * (s.clamp_distance / dist), sim_z + dz * (s.clamp_distance / dist)
        self.root_position = np.array([x, self.root_position[1], z])
        dyaw = wrap_angle(self.root_yaw - sim.yaw)
        if abs(dyaw) > s.clamp_angle:
            self.root_yaw = sim.yaw + math.copysign(s.clamp_angle, dyaw)
        self.root_yaw = wrap_angle(self.root_yaw)
