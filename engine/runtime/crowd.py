"""Crowds: `engine.spawn_crowd(n)` steps N graph characters of one engine with one batched search per frame.

`crowd.update(dt, inputs)` takes the frame's inputs per character — a list of n mappings (as
`GraphCharacter.update` takes), a mapping of input name to n per-character values (a column: an (n, 2)
array for a vec2 like `stick`, a list of strings for an enum), or None — and returns the n FrameOutputs
(a `CrowdOutputs` sequence: each FrameOutput is made when first read; `crowd.update(...).frame` is the
`CrowdFrame` of arrays, (n, J, 3) global positions etc., for callers that read a crowd at once).

Each character keeps its own state machine, montages, events and Python-side motion-matching objects
(policy, last search, selected history); the numbers of its motion matching live in arrays
(`engine.runtime.crowd_state`). A frame: every character's machine tick (`GraphCharacter.before_core`'s
work, done in the crowd's own loop; a tick that can only advance the machine's clocks skips its guards,
`engine.graph.batch_tick`);
the compiled `pre_search` kernel (stages 1-6 of `Character.steps`) for all characters at once; one
`search_arrays` over the searching characters' query rows (plan ids by subset and settings, one compiled call
per plan; those on their own path through `search_batch`); the compiled `post_search` kernel (stages 6-11);
then each character's events and `GraphCharacter.after_core`. A searching kernel character's `last_request` /
`last_search` and its frame's own events are made from the frame's arrays when first read (`_Searches`,
`character.Deferred`, `_FrameEvents`): the same records, and none built for searches nobody reads. A
character whose frame needs what the kernels do not cover — a montage playing, an AI path or desired-velocity
input, a learned model, warping, past trajectory samples, the numpy pose kernel or no numba — runs that frame
on its own `GraphCharacter` path with the state copied over and back, exactly. The motion equals N separate
characters' (`tests/runtime/test_crowd*.py`).
The pose's slerp angle between each database frame and the next, per joint, and its sine are worked out
once per database (`slerp_angles`: 2 x frames x joints float64, 27 MB for Bandai's 76k frames of 22 joints,
cached on the database at a crowd's first compiled pose) and shared by its crowds, so a crowd's pose does two
transcendentals fewer per joint than a single character's (the same pose, bit for bit).

Parking (`engine.runtime.crowd_park`): a character whose frame was steady (last frame's inputs, a steady
tick) is parked at the end of the frame — its machine's clocks kept in arrays, its graph character,
machine, montage layer and Character switched to classes whose attribute access wakes it — and while its
inputs stay the same and no timed transition comes due its frames are pure array work (no Python per
character but its search request when it searches). Reading or touching it from outside, through the
crowd's list or a reference kept from before, wakes it first with the clocks its ticks would have left.

Level of detail: `importance` (n,) in [0, 1] per character (default 1: off) stretches a character's regular
search interval by `1 / max(importance, LOD_FLOOR)` (forced searches — a policy change, a range or subset
end, an input spike — still happen on time) and evaluates its pose every `pose_interval(importance)` frames
(importance 0.5: every 2nd, 0.25 and below: every 4th; staggered over the crowd). Between evaluations
the last pose moves rigidly with the root (the root, trajectory and search go on every frame), and such a
character has no swing lift and its foot locks run at the pose's rate. At importance 1 the motion is
exactly a single character's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from itertools import chain, repeat
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.graph.batch_tick import QuietTicks
from engine.runtime import crowd_kernels as ck
from engine.runtime.compiled_frame import covers, kernel_data
from engine.runtime.character import Deferred, FrameOutput
from engine.runtime.crowd_park import PLAIN_SET, ParkedClocks
from engine.runtime.crowd_state import CrowdState, settings_row
from engine.runtime.intent import MAX_INPUT, Inputs, check_dt
from engine.runtime.settings import CharacterSettings
from engine.search import calm
from engine.search import arrays as search_arrays_mod
from engine.search.arrays import STATUS_NAMES
from engine.search.request import SearchRequest
from engine.search.result import PENDING, PENDING_INDEX, SearchResult
from engine.search.settings import SearchSettings, forced_search_settings

_NEW = object.__new__

# The lowest importance the level of detail honours (a character searches at least every 1/LOD_FLOOR intervals).
LOD_FLOOR = 0.1
# The most frames between two pose evaluations of a character at low importance (see `pose_interval`).
POSE_LOD_MAX = 4


def pose_interval(importance: float) -> int:
    """Frames between two pose evaluations at this importance: 1 (every frame) at 1, else round(1 /
    importance) up to POSE_LOD_MAX (0.5: every 2nd frame, 0.25 and below: every 4th)."""
    if importance >= 1.0:
        return 1
    return int(min(POSE_LOD_MAX, max(1, round(1.0 / max(importance, 1.0 / POSE_LOD_MAX)))))


@dataclass(frozen=True, eq=False)
class CrowdFrame:
    """One crowd frame as arrays, row i for character i (the fields of FrameOutput, stacked): local_rotations
    (n, J, 4), local_positions / global_positions (n, J, 3), root_position / sim_position (n, 3),
    root_rotation (n, 4), sim_yaw / desired_yaw / time (n,), desired_velocity (n, 3), range_index /
    db_frame (n,), trajectory / trajectory_directions / matched_trajectory (n, S, 3), searched / jumped (n,);
    the Python per character: search results (`search`, a read-only sequence), events (`events`, a list),
    curves; `trajectory_times` (S,)."""

    local_rotations: np.ndarray
    local_positions: np.ndarray
    global_positions: np.ndarray
    root_position: np.ndarray
    root_rotation: np.ndarray
    sim_position: np.ndarray
    sim_yaw: np.ndarray
    desired_velocity: np.ndarray
    desired_yaw: np.ndarray
    range_index: np.ndarray
    time: np.ndarray
    db_frame: np.ndarray
    trajectory: np.ndarray
    trajectory_directions: np.ndarray
    matched_trajectory: np.ndarray
    searched: np.ndarray
    jumped: np.ndarray
    search: Sequence  # of SearchResult | None per character: a read-only sequence, each record made when first read
    event_rows: Any  # the events per character, each row made when first read (read them as `events`)
    curves: list
    trajectory_times: tuple
    outputs: list  # a FrameOutput per character once made (those on their own path: at once)

    @property
    def events(self) -> list:
        """The event lists per character, a plain list (every row made at this read: a caller reading one
        character's events pays for its own through `crowd.update(...)[i].events`)."""
        rows = self.event_rows
        return rows.resolved() if type(rows) is _FrameEvents else rows

    def output(self, i: int) -> FrameOutput:
        """Character i's FrameOutput (views of the arrays), made once."""
        out = self.outputs[i]
        if out is None:
            search, events = self.search[i], self.event_rows[i]  # (either column makes a pending row here)
            out = self.outputs[i] = FrameOutput(
                local_rotations=self.local_rotations[i], local_positions=self.local_positions[i],
                global_positions=self.global_positions[i], root_position=self.root_position[i],
                root_rotation=self.root_rotation[i], sim_position=self.sim_position[i],
                sim_yaw=float(self.sim_yaw[i]), desired_velocity=self.desired_velocity[i],
                desired_yaw=float(self.desired_yaw[i]), range_index=int(self.range_index[i]),
                time=float(self.time[i]), db_frame=int(self.db_frame[i]), search=search,
                trajectory=self.trajectory[i], trajectory_directions=self.trajectory_directions[i],
                matched_trajectory=self.matched_trajectory[i], trajectory_times=self.trajectory_times,
                searched=bool(self.searched[i]), jumped=bool(self.jumped[i]),
                events=events if events is not None else [],
                curves=self.curves[i] if self.curves[i] is not None else {})
        return out


class CrowdOutputs(Sequence):
    """The n FrameOutputs of a crowd frame, each made when first read; `.frame` is the CrowdFrame."""

    def __init__(self, frame: CrowdFrame) -> None:
        self.frame = frame

    def __len__(self) -> int:
        return len(self.frame.outputs)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self.frame.output(k) for k in range(len(self))[i]]
        n = len(self)
        k = int(i)
        if not -n <= k < n:
            raise IndexError(f"crowd frame index {i} out of range for {n} characters")
        return self.frame.output(k % n)


class Crowd:
    """N graph characters of one engine, stepped together (see the module docstring)."""

    def __init__(self, engine: Any, n: int, settings: CharacterSettings | Sequence[CharacterSettings] | None = None,
                 importance: npt.ArrayLike | None = None) -> None:
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
            raise StatematchError(f"a crowd needs a whole number of characters >= 0, got {n!r}")
        n = int(n)
        if settings is None or isinstance(settings, CharacterSettings):
            per = [settings] * n
        else:
            per = list(settings)
            if len(per) != n:
                raise StatematchError(f"{len(per)} settings given for a crowd of {n} characters",
                                      hint="pass one CharacterSettings, or exactly one per character")
        self.engine = engine
        self.characters = [engine.spawn(s) for s in per]
        # Each character's motion-matching Character, read by the frame's own loops without touching the
        # graph character (which would wake a parked one, `engine.runtime.crowd_park`).
        self._chars = [g.character for g in self.characters]
        self._park = ParkedClocks(n)  # the steady characters parked between frames and their clocks
        self._base_interval = [c.character.settings.search_interval for c in self.characters]
        self._quiet = QuietTicks()  # the machines' ticks, quiet ones without their guards
        self._memos: list[Any] = [None] * n  # each machine's last tick (`batch_tick.Memo`)
        self._layouts: dict[tuple[str, ...], tuple] = {}  # input names -> `_layout_of`
        # Per character on the kernels last frame: (its tick, policy row, gait, settings, gait speeds).
        self._glue: list[Any] = [None] * n
        self._glue_ok = np.zeros(n, dtype=np.bool_)  # glue[i] holds last frame's stick bits (a steady candidate)
        self._last_bits: tuple | None = None  # last frame's `_input_bits`
        self._frame_bits: tuple | None = None  # this frame's, until its update finishes
        self._compared = np.zeros(n, dtype=np.bool_)  # `_same_inputs`' characters compared at once
        self._differs = np.zeros(n, dtype=np.bool_)  # those of them whose inputs' values surely differ from last frame's
        self._gait_codes: dict[Any, int] = {_MISSING: 0, None: 1}  # gait name -> code in `_input_bits`
        self.importance = np.ones(n)
        self._pose_every = np.ones(n, dtype=np.int64)  # `pose_interval` of each character's importance
        self._lod_rows = np.zeros(0, dtype=np.int64)  # the characters whose pose_every > 1
        self._held: tuple = ()  # their last pose shown (rotations, positions, global positions), (n, J, .)
        self.stepped_in_arrays = 0  # how many characters the compiled kernels stepped in the last frame
        self._setup()
        if importance is not None:
            self.set_importance(importance)

    def __len__(self) -> int:
        return len(self.characters)

    def set_importance(self, importance: npt.ArrayLike) -> None:
        """Per-character importance in [0, 1] (level of detail, see the module docstring)."""
        values = np.asarray(importance, dtype=np.float64).reshape(-1)
        if values.shape[0] != len(self) or not np.all(np.isfinite(values)) or np.any(values < 0) or np.any(values > 1):
            raise StatematchError(f"importance needs {len(self)} values in [0, 1]",
                                  hint="one float per character, 1 = full detail")
        self.importance = values
        for c, base, imp in zip(self.characters, self._base_interval, values.tolist()):
            interval = base / max(imp, LOD_FLOOR)
            if c.character.settings.search_interval != interval:
                c.character.settings = replace(c.character.settings, search_interval=interval)
        every = np.array([pose_interval(v) for v in values.tolist()], dtype=np.int64)
        if self._arrays:
            changed = np.flatnonzero(every != self._pose_every)
            self._pose_every = every
            for i in changed.tolist():
                if self._kernel[i]:
                    self._set_pose_lod(i)
            self._lod_rows = np.flatnonzero(every > 1)
            self._lock_dt = None
        else:
            self._pose_every = every

    def _set_pose_lod(self, i: int) -> None:
        """Row i's pose level-of-detail columns and swing lift from its pose interval: its next frame
        evaluates the pose (so the pose carried after it is one the kernels made) and the one after that
        comes `every - i % every` frames later (the crowd's evaluations spread over the frames)."""
        st, every = self.state, int(self._pose_every[i])
        st.prm[i, ck.P_POSE_EVERY] = float(every)
        st.prm[i, ck.P_POSE_WAIT] = -float(i % every)
        c = self._chars[i]
        st.prm[i, ck.P_LIFT] = 1.0 if c._lift is not None and every == 1 else 0.0

    @property
    def states(self) -> list[str]:
        """Each character's active leaf state."""
        return [c.state for c in self.characters]

    # --- the arrays ---------------------------------------------------------------------------------

    def _setup(self) -> None:
        """The database's arrays as the kernels read them, and every character's row of the state."""
        n = len(self.characters)
        self._kernel = [False] * n  # stepped by the kernels (else always its own path)
        self._seen: list[Any] = [None] * n  # the settings object each row was filled from
        self._idle_motion: list[Any] = [None] * n  # the root motion each idle montage layer was last left with
        self._last_search: list[Any] = [None] * n  # each character's last SearchResult (FrameOutput.search)
        self._search_profiles: list[Any] = [None] * n  # each character's `_search_profile` (kept while it holds)
        self._policies: dict[int, tuple] = {}  # id(policy) -> (policy, subset row, (min_segment_s, jump_margin))
        self._arrays = False  # whether this crowd has the arrays and kernels (numba, n > 0)
        self._speeds: dict[Any, tuple[Any, tuple[float, float, float]]] = {}  # gait speeds per settings, name
        if n == 0 or not ck.NUMBA:
            return
        c0 = self.characters[0].character
        db, data = c0.db, c0.data
        self._data = data
        kd = kernel_data(c0)  # the database's kernel arrays, shared with the characters' compiled frames
        self._starts, self._stops, self._durations, self._fps = kd.starts, kd.stops, kd.durations, kd.fps
        self._root_xz, self._root_yaw, self._range_of_frame = kd.root_xz, kd.root_yaw, kd.range_of_frame
        self._features, self._norm, self._contacts = kd.features, kd.norm, kd.contacts
        self._parents, self._roots, self._future_times, self._layout = kd.parents, kd.roots, kd.future_times, kd.layout
        self._output_idx = c0._output_idx
        self._legs = c0._legs
        self._leg_rows, self._lift_table = kd.leg_rows, kd.lift_table  # foot-lock legs; the swing lift's clip heights
        self._matched_local = kd.matched_local  # None without a matched position channel (no kernel steps then)
        self._db = db
        self._angles: tuple[np.ndarray, np.ndarray] | None = None  # `slerp_angles`, made at the first compiled pose
        self._run_end_rows: dict[Any, int] = {}
        self._run_ends = np.zeros((0, db.num_frames), dtype=np.int64)
        self._lock_dt: float | None = None
        self.state = CrowdState(n, db.skeleton.num_joints, len(self._legs), len(self._future_times))
        # The kernels' per-character inputs kept from frame to frame (`update`): stick, gait speeds (forward,
        # side, back), subset row, (min_segment_s, jump_margin).
        self._inputs = (np.zeros((n, 2)), np.zeros((n, 3)), np.full(n, -1, dtype=np.int64), np.zeros((n, 2)))
        self._arrays = True
        self._lock_params = np.zeros((n, len(ck.foot_lock_params(c0.settings.foot_lock, 1.0 / 60.0))))
        # The kernels' scratch rows, made once (each call overwrites them before reading).
        self._pre_scratch = ck.pre_search_scratch(len(self._future_times), self._features.shape[1])
        self._post_scratch = ck.post_search_scratch(len(self._parents), self._leg_rows.shape[0])
        for i in range(n):
            self._refresh(i)
        # Every subset the graph's states can ask for, stacked now (not on a state's first entry), and the
        # kernels loaded (compiled on the first crowd of a fresh numba cache) before the first update.
        from engine.graph.machine import all_policies

        for policy in all_policies(self.engine.graph):
            self._subset_row(policy.tags)
        if any(self._kernel):
            self._warm()

    def _warm(self) -> None:
        """One frame of both kernels with no character active: loads (or compiles) them, changes nothing."""
        n = len(self.characters)
        none, no_row, zeros = np.zeros(n, dtype=np.bool_), np.full(n, -1, dtype=np.int64), np.zeros(n)
        pre = self._pre(0.0, none, np.zeros((n, 2)), zeros, none, zeros, np.zeros((n, 3)), none, no_row)
        self._post(0.0, none, pre[5], pre[6], no_row, none, zeros, zeros, zeros, zeros, none, zeros, no_row)
        self._warm_search()

    def _warm_search(self) -> None:
        """One batched search per (backend, policy) the crowd can run — two requests, one with a history — so
        the batched compiled search kernel (which `Engine.prepare`'s single searches do not load) is loaded
        (or compiled, on a fresh numba cache) now rather than on the crowd's first update. Plans are cached
        by value: this changes nothing a character does."""
        from engine.graph.machine import all_policies
        from engine.search import search_batch

        db = self.engine.db
        query = np.zeros(db.num_features, dtype=np.float32)
        backends = {c.character.settings.search_backend for c in self.characters}
        seen: set[tuple[Any, int]] = set()
        for policy in all_policies(self.engine.graph):
            key = (policy.tags if policy.tags is None or type(policy.tags) is str else id(policy.tags),
                   id(policy.settings))
            if key in seen:
                continue
            seen.add(key)
            requests = [SearchRequest(query=query, tags=policy.tags, settings=policy.settings, current_frame=0),
                        SearchRequest(query=query, tags=policy.tags, settings=policy.settings, current_frame=0,
                                      history=((0, 0.0),))]
            for backend in sorted(backends):
                search_batch(db, requests, backend)

    def _same_inputs(self, inputs: Any, rows: Any) -> np.ndarray | None:
        """(n,) whether each character's inputs this frame have last frame's names and bits — a stick of two
        plain floats (bits compared) and the same gait name or none, nothing else — found for the whole crowd
        at once (`_input_bits`; `_compared`: the characters whose inputs this frame and last were of that
        form); None where not every character's are mappings with a stick of two plain floats (each
        character is then compared on its own, `QuietTicks.steady_tick`, as are those not `_compared`)."""
        bits = self._input_bits(inputs, rows)
        # (Kept as last frame's only once this frame's update has finished: a frame that raises part-way
        # leaves some characters' memos behind its inputs, and the next frame then compares them one by one.)
        last, self._last_bits, self._frame_bits = self._last_bits, None, bits
        if bits is None or last is None:
            return None
        sticks, sig = bits
        self._compared = (sig >= 0) & (last[1] >= 0)
        # (Surely other values than last frame's — another gait code, or finite sticks that compare unequal —
        # so their machine's quiet tick, which asks for last frame's inputs, would decline: not tried.)
        old = last[0]
        self._differs = self._compared & ((sig != last[1]) | ((sticks != old).any(axis=1)
                                                            & np.isfinite(sticks).all(axis=1) & np.isfinite(old).all(axis=1)))
        return (sticks.view(np.int64) == last[0].view(np.int64)).all(axis=1) & (sig == last[1]) & self._compared

    def _input_bits(self, inputs: Any, rows: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """The frame's sticks (n, 2) and per character a code of its input names and gait (-1: not a stick
        of plain floats with a gait name or none and nothing else), or None when the frame's inputs are not
        all of that form. Columns: a float (n, 2) `stick` array and optionally a `gait` column."""
        n = len(self.characters)
        if isinstance(inputs, Mapping):
            if "stick" not in inputs or not set(inputs) <= {"stick", "gait"}:
                return None
            column = inputs["stick"]
            if not (isinstance(column, np.ndarray) and column.dtype.kind == "f" and column.shape == (n, 2)):
                return None
            sticks = column.astype(np.float64)
            gaits = inputs.get("gait", None)
            gaits = [_MISSING] * n if gaits is None else (gaits.tolist() if isinstance(gaits, np.ndarray) else list(gaits))
            sizes: Any = len(inputs)
        else:
            try:
                found = [r["stick"] for r in rows]
                gaits = [r.get("gait", _MISSING) for r in rows]
                sizes = np.fromiter(map(len, rows), np.int64, n)
            except (KeyError, TypeError, AttributeError):
                return None
            # Every stick a tuple of two plain floats (checked with C loops: their types, lengths, items').
            if n and not (set(map(type, found)) == {tuple} and set(map(len, found)) == {2}):
                return None
            flat = list(chain.from_iterable(found))
            if n and set(map(type, flat)) != {float}:
                return None
            sticks = np.array(flat, dtype=np.float64).reshape(n, 2)
        code = self._gait_code(gaits)
        if code is None:
            return None
        valid = (sizes == np.where(code != 0, 2, 1)) & (code >= 0)
        return sticks, np.where(valid, code, -1)

    def _gait_code(self, gaits: list) -> np.ndarray | None:
        """Each gait's code in `_gait_codes` (a name seen for the first time gets the next; -1: not a name,
        none or missing), or None for an unhashable gait (the characters' own checks name it)."""
        codes = self._gait_codes
        try:
            distinct = set(gaits)
        except TypeError:
            return None
        for value in distinct:
            if type(value) is str and value not in codes and len(codes) < 256:
                codes[value] = len(codes)
        if len(distinct) == 1:
            return np.full(len(gaits), _code_of(codes, next(iter(distinct))), dtype=np.int64)
        if all(type(value) is str for value in distinct):  # names only: each one's code looked up
            return np.fromiter(map(codes.get, gaits, repeat(-1, len(gaits))), np.int64, len(gaits))
        return np.array([_code_of(codes, g) for g in gaits], dtype=np.int64)

    def _steady(self, same: np.ndarray, dt: float, ticks: list, fast_list: list) -> list[int]:
        """The steady characters of this frame (see `update`): inputs of last frame's bits (`same`), on the
        kernels last frame with a quiet tick, the same settings, an idle layer left as it was, and a machine
        whose tick is steady (`QuietTicks.steady_ticks`, which does their ticks). They keep every
        per-character input of last frame."""
        rows = np.flatnonzero(same & self._glue_ok).tolist()
        if not rows:
            return []
        graph_chars, glue, memos, seen = self.characters, self._glue, self._memos, self._seen
        in_arrays, idle_motion = self._kernel, self._idle_motion
        ok, machines, ok_memos = [], [], []
        for i in rows:
            last = glue[i]
            g = graph_chars[i]
            c = self._chars[i] = g.character
            layer = g.montages
            memo = memos[i]
            if (in_arrays[i] and memo.result is last[0] and c.settings is last[3] and c.settings is seen[i]
                    and (layer is None or (layer.idle and layer.root_motion is idle_motion[i] and not layer.curves))):
                ok.append(i)
                machines.append(g.machine)
                ok_memos.append(memo)
        declined = self._quiet.steady_ticks(machines, ok_memos, ok, dt)
        if declined:
            out = set(declined)
            steady = [i for i in ok if i not in out]
        else:
            steady = ok
        for i in steady:
            graph_chars[i].last_tick = ticks[i] = glue[i][0]
            fast_list[i] = True
        return steady

    def _layout_of(self, names: tuple[str, ...]) -> tuple:
        """How a frame's input names split (`Engine._input_split`: a name known to neither the graph nor the
        character is its GraphError): (split, all the machine's, all the character's, the character's part
        only a stick and a gait), cached per name tuple."""
        split = self.engine._input_split(names)
        layout = (split, split[0] == names, split[1] == names, set(split[1]) <= {"stick", "gait"})
        if len(self._layouts) < 256:
            self._layouts[names] = layout
        return layout

    def _policy_row(self, policy: Any) -> tuple:
        """(policy, its subset row, (min_segment_s, jump_margin), whether it holds tracking clips), kept per
        policy object (the entry holds the policy, so its id stays its own)."""
        rules = policy.settings
        row = self._subset_row(policy.tags) if self._arrays else -1
        found = self._policies[id(policy)] = (policy, row,
                                              (rules.min_segment_s, rules.jump_margin), rules.hold_tracking_m > 0.0)
        return found

    def _eligible(self, c: Any) -> bool:
        """Whether the kernels cover this character's frames (else it always takes its own path)."""
        return covers(c) and self._matched_local is not None and c.data is self._data and c._legs == self._legs

    def _refresh(self, i: int) -> None:
        """Row i after character i's settings changed (or at the start): eligibility, settings, heights."""
        c = self.characters[i].character
        was = bool(self._kernel[i])
        now = self._eligible(c)
        if was and not now:
            self.state.store(i, c)
        elif now and not was:
            self.state.load(c, i)
        self._kernel[i] = now
        self._seen[i] = c.settings
        if now:
            st = self.state
            st.prm[i] = settings_row(c.settings)
            self._set_pose_lod(i)
            if self._legs:
                st.heights[i] = ck.foot_lock_heights(len(self._legs), c._planted_heights, c._planted_toes)
            self._lock_dt = None

    def _subset_row(self, tags: Any) -> int:
        """The row of the stacked subset run ends for a policy's tags (-1: no tags), added on first use."""
        if tags is None:
            return -1
        key = tags if isinstance(tags, (str, tuple)) else id(tags)  # (the policy cache keeps the tags alive)
        row = self._run_end_rows.get(key)
        if row is None:
            from engine.runtime.player import cached_subset_run_ends

            ends = cached_subset_run_ends(self.engine.db, tags)
            self._run_ends = np.ascontiguousarray(np.vstack([self._run_ends, ends[None].astype(np.int64)]))
            row = self._run_end_rows[key] = len(self._run_ends) - 1
        return row

    def _gait_speeds(self, intent: Any, gait: Any) -> tuple[float, float, float]:
        """`IntentSettings.speeds(gait)` as (forward, side, back), cached per settings object and gait name
        (the entry holds the settings object, so its id stays its own)."""
        g = intent.speeds(gait)
        speeds = (g.forward, g.side, g.back)
        if gait is None or type(gait) is str:
            self._speeds[(id(intent), gait)] = (intent, speeds)
        return speeds

    # --- one frame ----------------------------------------------------------------------------------

    def update(self, dt: float, inputs: Sequence[Mapping[str, Any]] | Mapping[str, Any] | None = None
               ) -> CrowdOutputs:
        """Advance every character by `dt` seconds; returns their FrameOutputs in order (a CrowdOutputs)."""
        from engine.search import search_batch

        dt = check_dt(dt)
        rows = self._rows(inputs)
        graph_chars = self.characters
        n = len(graph_chars)
        use_kernels = self._arrays
        st = self.state if use_kernels else None
        fast_list = [False] * n
        ticks: list[Any] = [None] * n
        slow: list[tuple[int, Any]] = []  # (character, its inputs) on its own path this frame
        if use_kernels:
            # The frame's per-character inputs to the kernels: the stick, gait speeds, subset row and calm
            # rules in arrays kept from frame to frame (a steady character's rows are last frame's: nothing
            # to write), the rest made per frame and written where they differ from the defaults.
            stick, speeds, subset_row, rules = self._inputs
            camera, facing_in = np.zeros(n), np.full(n, math.nan)
            strafe, interrupt = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
            cut, blend_halflife = np.zeros(n, dtype=np.bool_), np.full(n, math.nan)
        # 1-2 of the graph frame: every machine's tick (through `QuietTicks`: a tick that can only advance
        # the clocks skips the guards; the same tick result) and its montage calls.
        seen, in_arrays, policies, speeds_of = self._seen, self._kernel, self._policies, self._speeds
        memos, quiet, layouts, glue = self._memos, self._quiet, self._layouts, self._glue
        idle_motion, after = self._idle_motion, []
        quiet_dt = type(dt) is float and 0.0 <= dt < math.inf
        steady_tick = quiet.steady_tick
        order: Any = range(n)
        compared: Any = ()  # per character: whether `_steady` already compared it (then it is not steady)
        differs: Any = ()  # per character: whether its inputs surely differ from last frame's (`_same_inputs`)
        park = self._park
        steady: list[int] = []
        kept_parked = np.zeros(0, dtype=np.int64)
        if use_kernels and quiet_dt:
            same = self._same_inputs(inputs, rows)
            parked = np.flatnonzero(park.parked)
            if same is None:
                park.wake_all()
            else:
                # The parked characters whose inputs are last frame's and whose clocks cross no timed
                # transition stay parked: their steady tick is done in the arrays (the others are woken
                # and go through the checks below, as any character).
                if len(parked):
                    kept_parked = park.advance(parked, same, dt)
                    quiet.quiet += len(kept_parked)
                    same = same & ~park.parked
                compared = self._compared.tolist()
                differs = self._differs.tolist()
                steady = self._steady(same, dt, ticks, fast_list)
                if steady or len(kept_parked):
                    todo = np.ones(n, dtype=np.bool_)
                    todo[steady] = False
                    todo[kept_parked] = False
                    order = np.flatnonzero(todo).tolist()
        else:
            self._last_bits = None
            park.wake_all()
        for i in order:
            g = graph_chars[i]
            raw = rows[i] or _EMPTY
            last = glue[i]
            if last is not None and last[5] is not None and quiet_dt and not (compared and compared[i]):
                # Steady: on the kernels last frame with a quiet tick, the same settings and an idle layer
                # left as it was; a steady tick (inputs of last frame's bits: the same stick and gait) keeps
                # every per-character input of last frame.
                c = g.character
                layer = g.montages
                if (in_arrays[i] and memos[i].result is last[0] and c.settings is last[3] and c.settings is seen[i]
                        and (layer is None or (layer.idle and layer.root_motion is idle_motion[i] and not layer.curves))
                        and steady_tick(g.machine, memos[i], dt, raw)):
                    g.last_tick = ticks[i] = last[0]
                    fast_list[i] = True
                    continue
            # `GraphCharacter.before_core` with the machine's tick through `QuietTicks`, done here (the same
            # effects): a quiet tick compares the frame's inputs with the memo's as given (no copy).
            names = tuple(raw)
            layout = layouts.get(names)
            if layout is None:
                layout = self._layout_of(names)
            machine = g.machine
            memo = memos[i]
            tick = None
            tried = layout[1] and quiet_dt and memo is not None
            if tried and not (differs and differs[i]):  # (other inputs than the memo's: it would decline)
                tick = quiet.quiet_tick(machine, memo, dt, raw)
            if tick is None:
                own = dict(raw) if layout[1] else {k: raw[k] for k in layout[0][0]}
                tick, memos[i] = (quiet.full_tick if tried else quiet.tick)(machine, memo, dt, own)
            g.last_tick = tick
            layer = g.montages
            if layer is not None and tick.montage_calls:
                for call in tick.montage_calls:
                    layer.play_request(call)
            ticks[i] = tick
            c = self._chars[i] = g.character
            if use_kernels and c.settings is not seen[i]:
                self._refresh(i)
            # A character on the kernels last frame whose tick is that frame's (a quiet tick: its policy and
            # no blend) keeps last frame's policy row, and with the same gait and settings its speeds.
            last = glue[i]
            if last is not None and last[0] is tick:
                found = last[1]
            else:
                last = None
                policy = tick.policy if tick.policy is not None else c.policy
                found = policies.get(id(policy))
                if found is None or found[0] is not policy:
                    found = self._policy_row(policy)
            # (A policy holding clips that still track, `hold_tracking_m`, is not in the kernels' calm rules.)
            if not (use_kernels and in_arrays[i] and (layer is None or layer.idle)) or found[3]:
                glue[i] = None
                slow.append((i, dict(raw) if layout[2] else {k: raw[k] for k in layout[0][1]}))
                continue
            # The character's inputs: a stick of two plain floats and a gait name (or none) is the common
            # case, checked here as `Inputs` checks it; anything else goes through `Inputs.coerce`.
            if layout[3]:
                gait = raw.get("gait")
                xy = raw.get("stick", _NO_STICK)
            if (layout[3] and (gait is None or type(gait) is str) and type(xy) is tuple and len(xy) == 2
                    and type(xy[0]) is float and type(xy[1]) is float
                    and abs(xy[0]) <= MAX_INPUT and abs(xy[1]) <= MAX_INPUT):
                stick[i, 0], stick[i, 1] = xy
                simple = layout[1]
            else:
                simple = False
                char_inputs = {k: raw[k] for k in layout[0][1]}
                x = Inputs.coerce(char_inputs)
                if x.desired_velocity is not None or x.path is not None:
                    glue[i] = None
                    slow.append((i, char_inputs))
                    continue
                xy = (float(x.stick[0]), float(x.stick[1]))
                stick[i, 0], stick[i, 1], camera[i], gait = xy[0], xy[1], x.camera_yaw, x.gait
                if x.strafe:
                    strafe[i] = True
                    if x.facing_yaw is not None:
                        facing_in[i] = x.facing_yaw
            fast_list[i] = True
            if tick.events or (layer is not None and (layer.root_motion is not idle_motion[i] or layer.curves)):
                after.append(i)  # the machine's events or the idle layer's frame to do after the kernels
            if last is not None and last[2] is gait and last[3] is c.settings:
                subset_row[i], rules[i, 0], rules[i, 1] = found[1], found[2][0], found[2][1]
                speeds[i, 0], speeds[i, 1], speeds[i, 2] = last[4]
                if last[5] is not (xy if simple else None):
                    glue[i] = last[:5] + (xy if simple else None,)  # (this frame's stick: its bits)
                continue
            policy = found[0]
            # Character.steps' own Python bookkeeping: the policy and whether its change interrupts.
            if tick.policy is not None:
                c.policy = policy
            prev = c._prev_policy
            if policy is not prev:
                interrupt[i] = policy != prev and c._policy_interrupts(prev, policy)
                c._prev_policy = policy
            subset_row[i], rules[i, 0], rules[i, 1] = found[1], found[2][0], found[2][1]
            blend = tick.blend
            if blend is not None:
                cut[i] = blend.mode == "none"
                if blend.halflife is not None:
                    blend_halflife[i] = blend.halflife
            intent = c.settings.intent
            key = (id(intent), gait)
            found = speeds_of.get(key) if gait is None or type(gait) is str else None
            gait_speeds = found[1] if found is not None and found[0] is intent else self._gait_speeds(intent, gait)
            speeds[i, 0], speeds[i, 1], speeds[i, 2] = gait_speeds
            # (The stick kept only when it came as plain floats with a gait name, the machine's inputs all of
            # the frame's: a steady tick then proves this frame's inputs are that stick and gait again.)
            glue[i] = (tick, policies[id(policy)], gait, c.settings, gait_speeds, xy if simple else None) \
                if blend is None and (gait is None or type(gait) is str) else None
        fast = np.array(fast_list, dtype=np.bool_)
        fast[kept_parked] = True
        if use_kernels:
            glue_ok = self._glue_ok
            for i in order:
                last = glue[i]
                glue_ok[i] = last is not None and last[5] is not None
            min_segment, jump_margin = rules[:, 0].copy(), rules[:, 1].copy()

        if use_kernels:
            # Stages 1-6 of Character.steps for every character on the kernels.
            desired_v, desired_yaw, traj_pos, traj_dir, traj_vel, reason, current, query = self._pre(
                dt, fast, stick, camera, strafe, facing_in, speeds, interrupt, subset_row)

        # 6. One batched search: the kernels' characters' searches as arrays (`search_arrays`: the query rows,
        # current frames, plan ids and histories; answers as columns), those of the characters on their own path
        # through `search_batch`.
        searching = np.flatnonzero(reason) if use_kernels else np.zeros(0, dtype=np.int64)
        best = np.full(n, -1, dtype=np.int64)
        kept = np.zeros(n, dtype=np.bool_)
        cost, continuing = np.zeros(n), np.full(n, np.nan)
        db = self.engine.db
        if len(searching):
            self._search_rows(searching, reason, current, query, best, kept, cost, continuing, min_segment,
                              jump_margin)
        requests: list[Any] = []
        owners: list[tuple[int, Any]] = []  # (character, its frame generator)
        chars = self._chars
        outputs: list[Any] = [None] * n
        frames: dict[int, Any] = {}
        for i, char_inputs in slow:
            g = graph_chars[i]
            if self._kernel[i]:
                st.store(i, g.character)
            tick = ticks[i]
            steps = g.character.steps(dt, char_inputs, policy=tick.policy, blend=tick.blend)
            frames[i] = steps
            try:
                requests.append(next(steps))
                owners.append((i, steps))
            except StopIteration as done:
                outputs[i] = done.value
        while requests:  # one round per frame in practice (a frame searches at most once)
            by_backend: dict[str, list[int]] = {}
            for k, (i, _) in enumerate(owners):
                by_backend.setdefault(chars[i].settings.search_backend, []).append(k)
            results: list[Any] = [None] * len(requests)
            for backend, ks in by_backend.items():
                for k, result in zip(ks, search_batch(db, [requests[k] for k in ks], backend)):
                    results[k] = result
            following, following_owners = [], []
            for (i, steps), result in zip(owners, results):
                try:
                    following.append(steps.send(result))
                    following_owners.append((i, steps))
                except StopIteration as done:
                    outputs[i] = done.value
            requests, owners = following, following_owners

        frame = self._finish(dt, fast, ticks, reason, current, best, kept, cost, continuing, min_segment,
                             jump_margin, cut, blend_halflife, subset_row, desired_v, desired_yaw, traj_pos,
                             traj_dir, outputs, after) if use_kernels else None
        # The characters on their own path: the state back into the arrays, then the graph's after half.
        for i, _ in slow:
            g = graph_chars[i]
            if use_kernels and self._kernel[i]:
                st.load(g.character, i)
            out = g.after_core(dt, ticks[i], outputs[i])
            outputs[i] = out
            if frame is not None:
                self._put(frame, i, out)
        if frame is None:
            frame = _frame_of(outputs)
        self.stepped_in_arrays = int(fast.sum())
        self._last_bits, self._frame_bits = self._frame_bits, None
        # This frame's steady characters parked until their inputs change or something outside touches them.
        memos = self._memos
        for i in steady:
            g = graph_chars[i]
            park.park(i, g, g.machine, memos[i], g.montages, g.character)
        return CrowdOutputs(frame)

    def _search_rows(self, searching, reason, current, query, best, kept, cost, continuing, min_segment,
                     jump_margin) -> None:
        """The kernel characters' searches of this frame (rows `searching`): one `search_arrays` per backend over
        the query rows, current frames, plan ids and histories as arrays (a frame with at most `FEW_SEARCHES`
        searching rows: `search_batch` on their requests, which costs less per call). The answers go into best /
        kept / cost / continuing as columns; each character's `last_request` and `last_search` are made from
        them when first read (`_Searches`, `character.Deferred`: the same records `Character.steps` makes);
        the calm holds are lifted where the clip held travels the wrong way."""
        st, chars, db = self.state, self._chars, self.engine.db
        # (The searching rows' numbers as Python values at once, not one scalar at a time.)
        finite = np.isfinite(query[searching]).all(axis=1).tolist()
        clocks, whys = st.clock[searching].tolist(), reason[searching].tolist()
        starts, currents = st.started[searching].tolist(), current[searching].tolist()
        interval, range_end, subset_end = ck.INTERVAL, ck.RANGE_END, ck.SUBSET_END
        plans: list[tuple[Any, Any]] = []
        plan_ids: dict[tuple[Any, int], int] = {}  # (tags, id(settings)) -> index in plans (which hold them)
        # backend -> its rows, current frames (-1: none), plan ids, history lengths, history pairs, and the
        # requests made at once (rows whose query, tags or settings the SearchRequest constructor must check)
        batches: dict[str, tuple[list, list, list, list, list, dict]] = {}
        profiles = self._search_profiles
        for i, ok, clock, why, started, cur in zip(searching.tolist(), finite, clocks, whys, starts, currents):
            c = chars[i]
            policy, own = c.policy, c.settings
            profile = profiles[i]
            if profile is None or profile[0] is not policy or profile[1] is not own:
                profile = profiles[i] = _search_profile(policy, own)
            settings, key = profile[3] if why == interval else profile[4]
            selected = c._selected
            history: Any = ()
            if selected:
                keep = settings.reselect_history_s
                selected = [(f, t) for f, t in selected if clock - t < keep]
                PLAIN_SET(c, "_selected", selected)
                history = [(f, clock - t) for f, t in selected]
            tags = policy.tags
            current_frame = cur if started and why != range_end and why != subset_end else -1
            backend = profile[2]
            batch = batches.get(backend)
            if batch is None:
                batch = batches[backend] = ([], [], [], [], [], {})
            if not (ok and key is not None):  # (the constructor checks these and names what is wrong)
                request = SearchRequest(query=query[i], tags=tags, current_frame=None if current_frame < 0 else
                                        current_frame, settings=settings, history=tuple(history))
                history = list(request.history)
                batch[5][len(batch[0])] = request
                key = (id(tags), id(settings))
            plan = plan_ids.get(key)
            if plan is None:
                plan = plan_ids[key] = len(plans)
                plans.append((tags, settings))
            batch[0].append(i)
            batch[1].append(current_frame)
            batch[2].append(plan)
            batch[3].append(len(history))
            if history:
                batch[4].extend(history)
        last_search = self._last_search
        for backend, (rows, curs, group, lengths, pairs, made) in batches.items():
            m = len(rows)
            offsets = np.zeros(m + 1, dtype=np.int64)
            np.cumsum(lengths, out=offsets[1:])
            r = np.array(rows, dtype=np.int64)
            # (frame, seconds) pairs as one float64 array: the frames are ints, exact in float64.
            flat = np.array(pairs, dtype=np.float64).reshape(len(pairs), 2)
            if pairs and not (set(map(type, [f for f, _ in pairs])) <= {int}
                              and set(map(type, [a for _, a in pairs])) <= {float} and not np.isnan(flat[:, 1]).any()):
                flat = self._normalised_pairs(r, query, curs, group, plans, pairs, offsets, made)
            searches = _Searches(db, backend, query[r], np.array(curs, dtype=np.int64), plans,
                                 np.array(group, dtype=np.int64), flat[:, 0].astype(np.int64),
                                 np.ascontiguousarray(flat[:, 1]), offsets, made)
            b, keep, b_cost, cont = searches.answer(m <= FEW_SEARCHES)
            best[r], kept[r], continuing[r] = b, keep, cont
            cost[r] = np.where(b >= 0, b_cost, 0.0)
            if searches.results is not None:  # (made already: the records themselves)
                for i, request, result in zip(rows, searches.requests, searches.results):
                    d = chars[i].__dict__  # (a dict write: wakes no parked character)
                    d["_last_request"], d["_last_search"] = request, result
                    last_search[i] = result
            else:
                for k, i in enumerate(rows):
                    d = chars[i].__dict__
                    d["_last_request"] = d["_last_search"] = last_search[i] = Deferred(searches, k)
            # (The calm holds asked only where `post_search`'s calm rule would hold — a jump to another frame,
            # not the current one kept, inside the min segment or the margin: elsewhere lifting them changes
            # nothing. The same comparisons as the kernel's, on the same numbers.)
            seg, margin, c_cost = min_segment[r], jump_margin[r], cost[r]
            holds = ((b >= 0) & ~keep & (b != current[r])
                     & ((st.clock[r] - st.last_jump_clock[r] < seg)
                        | ((margin > 0.0) & (cont == cont) & (c_cost > (1.0 - margin) * cont))))
            asked = np.flatnonzero(holds)
            if len(asked):
                lifted = self._lifted(searches, asked, r, reason, min_segment, jump_margin, b)
                min_segment[lifted] = jump_margin[lifted] = 0.0  # a clip travelling the wrong way is not held

    def _lifted(self, searches, asked, r, reason, min_segment, jump_margin, b) -> np.ndarray:
        """The crowd rows among `r[asked]` whose calm holds give way (`engine.search.calm.holds_lifted` of each
        one's request and winner), worked out on the arrays: the same float64 operations on the same numbers,
        with `np.hypot` for `math.hypot`; a row whose answer hangs on a comparison within a hair of equal (where
        the two could round apart) is asked `holds_lifted` itself."""
        db = self.engine.db
        i = r[asked]
        regular = (reason[i] == ck.INTERVAL) & ((min_segment[i] > 0.0) | (jump_margin[i] > 0.0))
        cur, best = searches.curs[asked], b[asked]
        first = calm._first_sample(db)  # (kept in db._cache)
        if first is None:
            return i[:0]
        col, t = first
        plans = searches.group[asked]
        # Per plan: (hold_direction_deg > 0, its cosine, hold_winner_deg > 0, its cosine), as calm works them out.
        rules = np.array([(s.hold_direction_deg > 0.0, math.cos(math.radians(s.hold_direction_deg)),
                           s.hold_winner_deg > 0.0, math.cos(math.radians(s.hold_winner_deg)))
                          for _, s in searches.plans])[plans].T
        ok = regular & (rules[0] > 0.0) & (cur >= 0) & (cur < db.num_frames)
        mean, scale = db.feature_mean, db.feature_scale
        mx, sx, mz, sz = float(mean[col]), float(scale[col]), float(mean[col + 1]), float(scale[col + 1])
        q = searches.query[asked]
        qx, qz = q[:, col].astype(np.float64) * sx + mx, q[:, col + 1].astype(np.float64) * sz + mz
        distance = np.hypot(qx, qz)
        moving = ~(distance < calm.MOVING_SPEED * t)
        near = _near(distance, calm.MOVING_SPEED * t)

        def travel(frames):
            rows = db.features[np.clip(frames, 0, db.num_frames - 1)]
            return rows[:, col].astype(np.float64) * sx + mx, rows[:, col + 1].astype(np.float64) * sz + mz

        cx, cz = travel(cur)
        own = np.hypot(cx, cz)
        dot, bound = qx * cx + qz * cz, rules[1] * distance * own
        current_ok = ~((own < 0.5 * distance) | (dot < bound))
        near_current = _near(own, 0.5 * distance) | _near(dot, bound)
        # The winner buys direction as calm._winner_buys: not off, and not short or gaining WINNER_GAIN of the
        # asked distance along the asked direction over the current clip.
        wx, wz = travel(best)
        own = np.hypot(wx, wz)
        dot, bound = qx * wx + qz * wz, rules[3] * distance * own
        gain, needed = qx * (wx - cx) + qz * (wz - cz), calm.WINNER_GAIN * distance * distance
        winner_ok = ~(dot < bound) & (~(own < 0.5 * distance) | (gain >= needed))
        near_winner = _near(own, 0.5 * distance) | _near(dot, bound) | _near(gain, needed)
        winner_asked = (rules[2] > 0.0) & (best >= 0) & (best < db.num_frames)
        lifted = ok & moving & ~current_ok & (~winner_asked | winner_ok)
        unsure = ok & (near | (moving & (near_current | (~current_ok & winner_asked & near_winner))))
        for k in np.flatnonzero(unsure).tolist():
            row = int(i[k])
            lifted[k] = calm.holds_lifted(db, searches.request(int(asked[k])), bool(reason[row] == ck.INTERVAL),
                                     float(min_segment[row]), float(jump_margin[row]), int(best[k]))
        return i[lifted]

    @staticmethod
    def _normalised_pairs(r, query, curs, group, plans, pairs, offsets, made) -> np.ndarray:
        """The history pairs of a batch where some frame is not a plain int or some age not a plain float:
        each row's history through the SearchRequest constructor (which normalises it or names what is
        wrong); the requests it made kept in `made`. Returns the (frame, seconds) pairs as float64."""
        out: list = []
        for k in range(len(r)):
            request = made.get(k)
            if request is None:
                tags, settings = plans[group[k]]
                request = made[k] = SearchRequest(
                    query=query[r[k]], tags=tags, current_frame=None if curs[k] < 0 else curs[k], settings=settings,
                    history=tuple(pairs[offsets[k]:offsets[k + 1]]))
            out.extend(request.history)
        lengths = [len(made[k].history) for k in range(len(r))]
        offsets[1:] = np.cumsum(lengths)
        return np.array(out, dtype=np.float64).reshape(len(out), 2)

    def _finish(self, dt, fast, ticks, reason, current, best, kept, cost, continuing, min_segment, jump_margin,
                cut, blend_halflife, subset_row, desired_v, desired_yaw, traj_pos, traj_dir, outputs, after) -> CrowdFrame:
        """Stages 6-11 on the kernels, then each kernel character's events and idle montage layer."""
        st = self.state
        n = len(self.characters)
        (hold, jumped, jump_from_range, jump_to_time, range_ended, out_rot, out_pos, out_global, root_rotation,
         db_frame, matched) = self._post(dt, fast, reason, current, best, kept, cost, continuing, min_segment,
                                         jump_margin, cut, blend_halflife, subset_row)
        idx = self._output_idx
        c0 = self._chars[0]
        range_index = st.range_index.copy()
        frame = CrowdFrame(
            local_rotations=out_rot, local_positions=out_pos, global_positions=out_global,
            root_position=st.root_pos.copy(), root_rotation=root_rotation, sim_position=st.sim_pos.copy(),
            sim_yaw=st.sim_yaw.copy(), desired_velocity=desired_v, desired_yaw=desired_yaw,
            range_index=range_index, time=st.time.copy(), db_frame=db_frame,
            trajectory=traj_pos[:, idx], trajectory_directions=traj_dir[:, idx], matched_trajectory=matched,
            searched=reason != 0, jumped=jumped, search=_SearchColumn(self._last_search, self._last_search),
            # (the events' columns: copies where the frame shows the same array, which a caller may edit)
            event_rows=_FrameEvents(n, (fast & ((reason != 0) | range_ended)).tolist(),
                                    (reason, best, current, hold, cost, kept, jumped.copy(), jump_from_range,
                                     jump_to_time, range_ended, range_index.copy()), self._data.ranges),
            curves=[None] * n,
            trajectory_times=c0._output_times, outputs=outputs)
        all_events, all_curves = frame.event_rows, frame.curves
        # The kernels' characters' own events (search with its calm hold, jump, range end) are made when read
        # (`_FrameEvents`); a jump's clip joins the character's selected history now.
        chars = self._chars
        jumps = np.flatnonzero(fast & jumped & (reason != 0))
        for i, b, clock in zip(jumps.tolist(), best[jumps].tolist(), st.clock[jumps].tolist()):
            chars[i]._selected.append((b, clock))
        # 4-6 of the graph frame with an idle montage layer (GraphCharacter.after_core): the layer, its
        # curves, the machine's events first. (GraphCharacter.advance_idle_layer; an idle layer whose root
        # motion is still the zero one its last `advance_idle` set is not advanced again: that would only
        # replace it with an equal one; `after`: the kernel characters with such a layer, curves or the
        # machine's events, found in `update`'s loop — for the others this would do nothing.)
        idle_motion = self._idle_motion
        for i in after:
            g = self.characters[i]
            layer = g.montages
            if layer is not None:
                if layer.root_motion is not idle_motion[i]:
                    layer.advance_idle(dt)
                    idle_motion[i] = layer.root_motion
                curves = layer.curves
                if curves:
                    g.machine.curves(curves)
                    all_curves[i] = dict(curves)
            tick = ticks[i]
            if tick.events:
                all_events.prepend(i, [dict(e) for e in tick.events])
        return frame

    def _pre(self, dt, fast, stick, camera, strafe, facing_in, speeds, interrupt, subset_row) -> tuple:
        """`crowd_kernels.pre_search` on the state; returns its per-frame outputs."""
        st, n = self.state, len(self.characters)
        samples = len(self._future_times)
        desired_v, desired_yaw = np.zeros((n, 3)), np.zeros(n)
        traj_pos, traj_dir, traj_vel = np.zeros((n, samples, 3)), np.zeros((n, samples, 3)), np.zeros((n, samples, 3))
        reason, current = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        query = np.zeros((n, self._features.shape[1]), dtype=np.float32)
        ck.pre_search(dt, fast, st.prm, stick, camera, strafe, facing_in, speeds, interrupt, subset_row,
                      self._run_ends, self._future_times, self._starts, self._stops, self._durations, self._fps,
                      self._layout, self._features, self._norm,
                      st.sim_pos, st.sim_vel, st.sim_acc, st.sim_yaw, st.sim_w, st.has_prev, st.prev_dv,
                      st.prev_dyaw, st.prev_vc, st.prev_rc, st.clock, st.search_timer, st.spike_timer,
                      st.started, st.range_index, st.time, st.root_pos, st.root_yaw,
                      desired_v, desired_yaw, traj_pos, traj_dir, traj_vel, reason, current, query,
                      *self._pre_scratch)
        return desired_v, desired_yaw, traj_pos, traj_dir, traj_vel, reason, current, query

    def _post(self, dt, fast, reason, current, best, kept, cost, continuing, min_segment, jump_margin, cut,
              blend_halflife, subset_row) -> tuple:
        """`crowd_kernels.post_search` on the state; returns its per-frame outputs."""
        st, n = self.state, len(self.characters)
        joints, samples = len(self._parents), self._matched_local.shape[1]
        hold, jumped = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.bool_)
        jump_from_range, jump_to_time = np.zeros(n, dtype=np.int64), np.zeros(n)
        range_ended = np.zeros(n, dtype=np.bool_)
        out_rot, out_pos, out_global = np.zeros((n, joints, 4)), np.zeros((n, joints, 3)), np.zeros((n, joints, 3))
        root_rotation, db_frame = np.zeros((n, 4)), np.zeros(n, dtype=np.int64)
        matched = np.zeros((n, samples, 3))
        if self._lock_dt != dt:
            self._fill_lock_params(dt)
        if self._angles is None:  # (not at setup: a crowd whose characters all take their own path never needs it)
            self._angles = slerp_angles(self._db, self._data, self._starts, self._stops)
        lod = self._lod_rows
        if len(lod):  # the level of detail's characters: the pose they were last shown, for `_carry_pose`
            if not self._held:
                self._held = (np.zeros((n, joints, 4)), np.zeros((n, joints, 3)), np.zeros((n, joints, 3)))
            out_rot[lod], out_pos[lod], out_global[lod] = self._held[0][lod], self._held[1][lod], self._held[2][lod]
        ck.post_search(dt, fast, st.prm, reason, current, best, kept, cost, continuing, min_segment, jump_margin,
                       cut, blend_halflife, subset_row, self._run_ends, self._starts, self._stops, self._durations,
                       self._fps, self._range_of_frame, self._data.rotations, self._data.positions,
                       self._data.angular_velocities, self._data.velocities, self._root_xz, self._root_yaw,
                       self._parents, self._roots, self._contacts, self._leg_rows, st.heights, self._lock_params,
                       self._matched_local, self._lift_table, *self._angles, st.sim_pos, st.sim_yaw, st.clock, st.started,
                       st.last_jump_clock, st.range_index, st.time, st.root_pos, st.root_yaw, st.rate,
                       st.frame_start_yaw, st.animation_move, st.root_off, st.offset_halflife, st.off_rot, st.off_av,
                       st.off_pos, st.off_vel, st.lock_state, st.lift_state, st.lift_pending, st.lift_active,
                       st.lift_watch, hold, jumped, jump_from_range, jump_to_time, range_ended,
                       out_rot, out_pos, out_global, root_rotation, db_frame, matched,
                       *self._post_scratch)
        if len(lod):
            self._held[0][lod], self._held[1][lod], self._held[2][lod] = out_rot[lod], out_pos[lod], out_global[lod]
        return (hold, jumped, jump_from_range, jump_to_time, range_ended, out_rot, out_pos, out_global,
                root_rotation, db_frame, matched)

    def _fill_lock_params(self, dt: float) -> None:
        """The foot-lock settings and dt per kernel character, as the compiled leg loop reads them."""
        rows: dict[tuple[int, int], np.ndarray] = {}
        every = self._pose_every.tolist()
        for i, c in enumerate(self._chars):
            if self._kernel[i]:
                fl = c.settings.foot_lock
                key = (id(fl), every[i])  # (a pose every k frames: its foot locks step k frames at once)
                row = rows.get(key)
                if row is None:
                    row = rows[key] = ck.foot_lock_params(fl, dt * every[i])
                self._lock_params[i] = row
        self._lock_dt = dt

    def _put(self, frame: CrowdFrame, i: int, out: FrameOutput) -> None:
        """Row i of the frame's arrays := a FrameOutput made on the character's own path."""
        frame.local_rotations[i], frame.local_positions[i] = out.local_rotations, out.local_positions
        frame.global_positions[i], frame.root_position[i] = out.global_positions, out.root_position
        frame.root_rotation[i], frame.sim_position[i] = out.root_rotation, out.sim_position
        frame.sim_yaw[i] = out.sim_yaw
        frame.desired_velocity[i], frame.desired_yaw[i] = out.desired_velocity, out.desired_yaw
        frame.range_index[i], frame.time[i], frame.db_frame[i] = out.range_index, out.time, out.db_frame
        frame.trajectory[i], frame.trajectory_directions[i] = out.trajectory, out.trajectory_directions
        frame.matched_trajectory[i] = out.matched_trajectory
        frame.searched[i], frame.jumped[i] = out.searched, out.jumped
        if type(frame.search) is _SearchColumn:
            frame.search.values[i] = out.search
        else:
            frame.search[i] = out.search
        frame.event_rows[i], frame.curves[i] = out.events, out.curves
        self._last_search[i] = out.search
        if self._held and self._pose_every[i] > 1:  # the pose shown, which the level of detail carries on
            self._held[0][i], self._held[1][i], self._held[2][i] = (out.local_rotations, out.local_positions,
                                                                   out.global_positions)

    def _rows(self, inputs: Any) -> "list[Mapping[str, Any] | None] | _ColumnRows":
        """The frame's per-character input mappings (columns: made per character when read)."""
        n = len(self.characters)
        if inputs is None:
            return [None] * n
        if isinstance(inputs, Mapping):
            columns = {}
            for name, values in inputs.items():
                array = isinstance(values, np.ndarray)
                column = (values if values.ndim == 2 else values.tolist()) if array else list(values)
                if len(column) != n:
                    raise StatematchError(f"input {name!r} has {len(column)} values for a crowd of {n} characters",
                                          hint="give one value per character (e.g. an (n, 2) array for `stick`)")
                if array and values.ndim == 2:  # (n, 2) rows as (x, y) pairs, each made when read
                    column = _Pairs(values)
                columns[name] = column
            return _ColumnRows(columns)
        rows = list(inputs)
        if len(rows) != n:
            raise StatematchError(f"{len(rows)} input mappings for a crowd of {n} characters",
                                  hint="pass one mapping per character (or None), or a mapping of per-character columns")
        return rows


def _search_profile(policy: Any, settings: CharacterSettings) -> tuple:
    """What `Crowd._search_rows` reads of a searching character with this policy and these settings, worked
    out once while both stay the same objects (both are frozen): (policy, settings, search backend, then for
    a regular and a forced search each (its search settings, its plan key: (tags, id(search settings)), or
    None where the SearchRequest constructor must check the tags or settings)). The profile holds the
    settings objects, so their ids stay theirs."""
    tags = policy.tags
    plain = tags is None or type(tags) is str

    def rules(search: Any) -> tuple:
        return search, ((tags, id(search)) if plain and type(search) is SearchSettings else None)

    return (policy, settings, settings.search_backend, rules(policy.settings),
            rules(forced_search_settings(policy.settings)))


SLERP_ANGLES_CACHE_KEY = "runtime.slerp_angles"  # db._cache key prefix of `slerp_angles`' tables


def slerp_angles(db: Any, data: Any, starts: np.ndarray, stops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The slerp angles and their sines per frame and joint of `data.rotations` (`crowd_kernels.slerp_angles`;
    starts / stops: its ranges' frames, as the kernels read them), 2 x F x J float64. Cached on the database
    (`db._cache`, like its playback data), so the table lives and dies with it and every crowd of one engine
    shares it; keyed by the rotations array and the range layout, so another layout makes its own table."""
    rotations = data.rotations
    starts, stops = np.ascontiguousarray(starts, dtype=np.int64), np.ascontiguousarray(stops, dtype=np.int64)
    key = (SLERP_ANGLES_CACHE_KEY, id(rotations), starts.tobytes(), stops.tobytes())
    found = db._cache.get(key)
    if found is not None and found[0] is rotations:  # (the entry holds the rotations: their id is not reused)
        return found[1], found[2]
    theta, sin_theta = np.empty(rotations.shape[:2]), np.empty(rotations.shape[:2])
    ck.slerp_angles(rotations, starts, stops, theta, sin_theta)
    db._cache[key] = (rotations, theta, sin_theta)
    return theta, sin_theta


# At most this many searching rows of one backend in a frame search through `search_batch` on their requests
# (made at once) rather than `search_arrays`, whose fixed cost per call is more than a few requests' Python.
FEW_SEARCHES = 4


def _near(a: np.ndarray, b: Any) -> np.ndarray:
    """Where a and b are within a hair of equal (or either is not finite): comparisons the crowd's array form of
    a Python float check leaves to the check itself (`Crowd._lifted`)."""
    return ~(np.abs(a - b) > 1e-9 * (np.abs(a) + np.abs(b)) + 1e-300)


class _Searches:
    """One frame's kernel searches of one backend as arrays (the query rows, current frames or -1, plan ids into
    `plans`, histories as flat frames / seconds with offsets) and their answers; each row's SearchRequest and
    SearchResult (a character's `last_request` / `last_search`, `character.Deferred`) made when first read, the
    same records `Character.steps` makes. A result's dict fields (`channel_costs`, `bias`, `discarded`) are made
    on their own first read (`engine.search.result.PENDING`): the single search of the same request, whose
    answers `search_arrays` equals."""

    __slots__ = ("db", "backend", "query", "curs", "plans", "group", "hist_f", "hist_s", "offsets", "requests",
                 "results", "answers")

    def __init__(self, db, backend, query, curs, plans, group, hist_f, hist_s, offsets, made) -> None:
        self.db, self.backend, self.query, self.curs, self.plans, self.group = db, backend, query, curs, plans, group
        self.hist_f, self.hist_s, self.offsets = hist_f, hist_s, offsets
        self.requests: list = [made.get(k) for k in range(len(curs))] if made else [None] * len(curs)
        self.results: list | None = None
        self.answers: Any = None

    def answer(self, few: bool) -> tuple:
        """Search: (best frame, kept current, cost, continuing cost or NaN) per row. `few`: through `search_batch`
        on the rows' requests (the results kept as made)."""
        if few:
            from engine.search import search_batch

            requests = self.requests = [self.request(k) for k in range(len(self.curs))]
            results = self.results = search_batch(self.db, requests, self.backend)
            return (np.array([x.frame for x in results], dtype=np.int64),
                    np.array([x.kept_current for x in results], dtype=np.bool_),
                    np.array([x.cost for x in results], dtype=np.float64),
                    np.array([math.nan if x.continuing_cost is None else x.continuing_cost for x in results]))
        a = self.answers = search_arrays_mod.search_arrays(
            self.db, self.query, self.curs, self.plans, self.group,
            history=(self.hist_f, self.hist_s, self.offsets), backend=self.backend)
        return a.frame, a.kept_current, a.cost, a.continuing_cost

    def request(self, k: int) -> SearchRequest:
        request = self.requests[k]
        if request is None:
            tags, settings = self.plans[self.group[k]]
            a, b = self.offsets[k], self.offsets[k + 1]
            cur = int(self.curs[k])
            request = _NEW(SearchRequest)
            # (The query row is already the contiguous float32 (D,) vector a SearchRequest holds, and the
            # history (int frame, float age) pairs as `_normalise_history` gives them back: filled at once.)
            request.__dict__.update({"query": self.query[k], "tags": tags, "current_frame": None if cur < 0 else cur,
                                     "settings": settings,
                                     "history": tuple(zip(self.hist_f[a:b].tolist(), self.hist_s[a:b].tolist()))})
            self.requests[k] = request
        return request

    def result(self, k: int) -> SearchResult:
        if self.results is None:
            self.results = [None] * len(self.curs)
        result = self.results[k]
        if result is None:
            a = self.answers
            if type(a) is not tuple:  # (the answers as Python numbers, at the first result read)
                a = self.answers = (a.frame.tolist(), a.status.tolist(), a.kept_current.tolist(), a.cost.tolist(),
                                    a.continuing_cost.tolist(), a.candidates.tolist(), a.evaluated.tolist(),
                                    a.range_index.tolist(), a.time.tolist())
            cont = a[4][k]
            result = _NEW(SearchResult)
            object.__setattr__(result, "__dict__", {
                "frame": a[0][k], "status": STATUS_NAMES[a[1][k]], "kept_current": a[2][k], "cost": a[3][k],
                "continuing_cost": None if cont != cont else cont, "considered": self.db.num_frames,
                "candidates": a[5][k], "evaluated": a[6][k], "range_index": a[7][k], "time": a[8][k],
                "backend": self.backend, PENDING: self, PENDING_INDEX: k})
            self.results[k] = result
        return result

    def record(self, k: int, name: str) -> Any:
        """Row k's `last_request` or `last_search` (`character.Deferred`)."""
        return self.request(k) if name == "last_request" else self.result(k)

    def explain(self, k: int) -> dict[str, Any]:
        from engine.search import search

        result = search(self.db, self.request(k), self.backend)
        return {"channel_costs": result.channel_costs, "bias": result.bias, "discarded": result.discarded}


def _resolved(value: Any) -> Any:
    return value.source.record(value.index, "last_search") if type(value) is Deferred else value


class _SearchColumn(Sequence):
    """A crowd frame's search results per character (None: never searched), read-only: each made on its first
    read through any path (index, slice, iteration, `in`, `index`, `count`, `==`, `+`, `copy`) and then kept,
    also in `latest` (the crowd's own list) where that still holds the same pending record."""

    __slots__ = ("values", "latest")
    __hash__ = None  # type: ignore[assignment]  # (compares equal to a list, so unhashable like one)

    def __init__(self, values: list, latest: list) -> None:
        self.values, self.latest = list(values), latest

    def __len__(self) -> int:
        return len(self.values)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[k] for k in range(len(self.values))[i]]
        value = self.values[i]
        if type(value) is Deferred:
            made = _resolved(value)
            self.values[i] = made
            if self.latest[i] is value:
                self.latest[i] = made
            return made
        return value

    def __iter__(self) -> Any:
        return (self[k] for k in range(len(self.values)))

    def copy(self) -> list:
        return list(self)

    def __eq__(self, other: Any) -> bool:
        if isinstance(other, Sequence) and not isinstance(other, (str, bytes)):
            return list(self) == list(other)
        return NotImplemented

    def __add__(self, other: Any) -> list:
        return list(self) + list(other) if isinstance(other, Sequence) else NotImplemented

    def __radd__(self, other: Any) -> list:
        return list(other) + list(self) if isinstance(other, Sequence) else NotImplemented

    def __repr__(self) -> str:
        return repr(list(self))


class _FrameEvents(Sequence):
    """A crowd frame's event lists per character (None: none): those the kernels' characters' frames made —
    search (with its calm hold), jump, range end, after the machine's own (`prepend`) — are built from the
    frame's arrays when first read (rows `pending`), the same dicts `Character.steps` makes."""

    def __init__(self, n: int, pending: list, columns: tuple, ranges: Any) -> None:
        self.items: list[Any] = [None] * n
        self.pending, self.columns, self.ranges = pending, columns, ranges
        self.before: dict[int, list] = {}  # the machine's events of a row still pending

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: Any) -> Any:
        n = len(self.items)
        if type(i) is int and 0 <= i < n:
            k = i
        elif isinstance(i, slice):
            return [self[k] for k in range(n)[i]]
        else:
            k = int(i)
            if not -n <= k < n:
                raise IndexError(f"crowd frame index {i} out of range for {n} characters")
            k %= n
        if self.pending[k]:
            self.pending[k] = False
            self.items[k] = self.before.pop(k, []) + self._made(k)
        return self.items[k]

    def __setitem__(self, i: int, events: Any) -> None:
        self.items[i] = events
        self.pending[i] = False
        self.before.pop(i, None)

    def resolved(self) -> list:
        """Every row made: the plain list of event lists (None: none), the frame's `events`."""
        pending = self.pending
        for k in range(len(pending)):
            if pending[k]:
                self[k]
        return self.items

    def prepend(self, i: int, events: list) -> None:
        """The machine's events of row i, before its frame's own."""
        if self.pending[i]:
            self.before[i] = events + self.before.get(i, [])
        else:
            self.items[i] = events + (self.items[i] or [])

    def _made(self, i: int) -> list[dict[str, Any]]:
        if type(self.columns[0]) is not list:  # (the columns as Python numbers, at the first row made)
            self.columns = tuple(c.tolist() for c in self.columns)
        reason, best, current, hold, cost, kept, jumped, from_range, to_time, range_ended, ranges = self.columns
        events: list[dict[str, Any]] = []
        why = reason[i]
        # (ranges: the frame's range after the time advance, which keeps the range jumped to)
        if why:
            b, cur = best[i], current[i]
            held = ck.HOLDS[hold[i]]
            events.append({"type": "search", "reason": ck.REASONS[why], "best_frame": b,
                           "cost": cost[i] if b >= 0 else None,
                           "kept_current": kept[i] or held is not None, "current_frame": cur,
                           **({"held": held} if held is not None else {})})
            if jumped[i]:
                r = ranges[i]
                events.append({"type": "jump", "from_frame": cur, "to_frame": b, "from_range": from_range[i],
                               "to_range": r, "to_time": to_time[i]})
        if range_ended[i]:
            r = ranges[i]
            events.append({"type": "range_end", "range": r, "db_frame": int(self.ranges[r][1]) - 1})
        return events


class _Pairs:
    """An (n, k) input column whose row i reads as a tuple of Python numbers (as `tolist` gives them)."""

    def __init__(self, values: np.ndarray) -> None:
        self.values = values

    def __getitem__(self, i: int) -> tuple:
        return tuple(self.values[i].tolist())


class _ColumnRows:
    """The per-character input mappings of a frame given as columns, each made when read."""

    def __init__(self, columns: dict[str, list]) -> None:
        self.columns = columns

    def __getitem__(self, i: int) -> dict[str, Any]:
        return {name: column[i] for name, column in self.columns.items()}


_NO_STICK = (0.0, 0.0)


def _code_of(codes: dict[Any, int], gait: Any) -> int:
    """A gait's code in `codes`: -1 for anything but a plain str, None or missing (a str subclass such as
    numpy's str_ equals its name, but the characters' own input checks coerce it, so it is not steady)."""
    return codes.get(gait, -1) if type(gait) is str or gait is None or gait is _MISSING else -1


_MISSING = object()  # no gait given (`Crowd._input_bits`)
_EMPTY: dict = {}  # a frame's inputs when none are given (only read)


def _frame_of(outputs: list[FrameOutput]) -> CrowdFrame:
    """A CrowdFrame stacked from FrameOutputs (a crowd stepped without the kernels)."""
    def stack(name: str, shape: tuple = (0,)) -> np.ndarray:
        return np.array([getattr(o, name) for o in outputs]) if outputs else np.zeros(shape)

    return CrowdFrame(
        **{name: stack(name) for name in ("local_rotations", "local_positions", "global_positions", "root_position",
                                           "root_rotation", "sim_position", "sim_yaw", "desired_velocity",
                                           "desired_yaw", "range_index", "time", "db_frame", "trajectory",
                                           "trajectory_directions", "matched_trajectory", "searched", "jumped")},
        search=[o.search for o in outputs], event_rows=[o.events for o in outputs], curves=[o.curves for o in outputs],
        trajectory_times=outputs[0].trajectory_times if outputs else (), outputs=list(outputs))


__all__ = ["Crowd", "CrowdFrame", "CrowdOutputs", "LOD_FLOOR", "POSE_LOD_MAX", "pose_interval"]
