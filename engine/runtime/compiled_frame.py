"""One character's frame as two compiled calls: the crowd's kernels (`engine.runtime.crowd_kernels`) with N = 1.

`Character.steps` runs a frame here when the kernels cover it (numba, the compiled pose kernel, a stick
input, no warping, no past trajectory samples, no `hold_tracking_m` rule; see `covers`): `pre_search` (stages 1-6: intent, spikes, simulation, prediction, whether to search, the
query), the search request yielded to the caller (one `search`, or a crowd's `search_batch`), then
`post_search` (stages 6-11: jump + inertialize, time, root motion, sync, pose, swing lift, foot locks,
matched trajectory), on the character's own one-row state (`frame_state.ArrayState`), so nothing is copied
in or out. The Python around the two calls is the bookkeeping `Character.steps` keeps in Python objects
(the policy, the search request and result, the selected-frame history, the events) and the FrameOutput.
So the frame of one character and of a crowd is one implementation; the Python frame in `Character.steps`
stays for what the kernels do not cover, and both give the same motion (tests/runtime/test_compiled_frame.py).

A learned character (`Character(..., learned=...)`, both modes: `engine.runtime.learned_source`) runs here
too: its source answers the search between the two kernels, as in the Python frame (nothing is yielded),
and the kernels play the short buffer the source generates; the buffer's kernel data is rebuilt whenever
the source swaps the buffer (`buffer_kernel_data`: the decompressed poses play the database rows' part).
A crowd keeps learned characters on their own path (`covers(c)` refuses them unless `learned=True`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from engine.runtime import crowd_kernels as ck
from engine.runtime.crowd_state import settings_row
from engine.runtime.footlift import foot_height_table
from engine.search.calm import holds_lifted
from engine.search.request import SearchRequest, _normalise_history
from engine.search.settings import SearchSettings, forced_search_settings

_NEW = object.__new__
_EMPTY_EVENTS: tuple = ()


@dataclass(frozen=True, eq=False)
class KernelData:
    """A database's arrays as the kernels read them (built once per database and playback data)."""

    data: Any  # the PlaybackData they were made from
    starts: np.ndarray
    stops: np.ndarray
    durations: np.ndarray
    fps: float
    root_xz: np.ndarray
    root_yaw: np.ndarray
    range_of_frame: np.ndarray
    features: np.ndarray
    norm: np.ndarray
    contacts: np.ndarray
    parents: np.ndarray
    roots: np.ndarray
    future_times: np.ndarray
    layout: np.ndarray
    leg_rows: np.ndarray
    lift_table: np.ndarray
    matched_local: np.ndarray | None  # None without a matched position channel (the kernels cover nothing then)
    no_run_ends: np.ndarray  # (0, F): the run ends of a policy without tags


def kernel_data(c: Any) -> KernelData:
    """The kernels' arrays for Character c's database (cached on the database, as the crowd builds them)."""
    db, data = c.db, c.data
    key = ("runtime.kernel_data", id(data))
    found = db._cache.get(key)
    if found is not None and found.data is data:
        return found
    kinds, times, x_cols, z_cols = c._query_layout
    ch = c._matched_channel
    c._matched(0)  # fills the database's cache of every frame's matched samples (none without the channel)
    legs = c._legs
    starts, stops, durations, fps, root_xz, root_yaw = data._motion
    made = KernelData(
        data=data,
        # The root-motion arrays the player's compiled functions already take (`PlaybackData._motion`).
        starts=starts, stops=stops, durations=durations, fps=fps, root_xz=root_xz, root_yaw=root_yaw,
        range_of_frame=np.asarray(db.range_of_frame, dtype=np.int64),
        features=np.ascontiguousarray(db.features),
        norm=np.ascontiguousarray(np.stack([np.asarray(db.feature_mean, dtype=np.float64),
                                            np.asarray(db.feature_scale, dtype=np.float64)], axis=1)),
        contacts=np.ascontiguousarray(db.contacts, dtype=np.bool_),
        parents=np.asarray(db.skeleton.parents, dtype=np.int64),
        roots=np.ascontiguousarray(data.roots, dtype=np.bool_),
        future_times=np.ascontiguousarray(c._future_times, dtype=np.float64),
        layout=np.ascontiguousarray(np.stack([kinds, times, x_cols, z_cols], axis=1), dtype=np.int64),
        leg_rows=ck.foot_lock_rows(legs) if legs else np.zeros((0, 5), dtype=np.int64),
        lift_table=foot_height_table(db, legs) if legs else np.zeros((db.num_frames, 0, 2)),
        matched_local=(None if ch is None
                       else np.ascontiguousarray(db._cache[("runtime.matched_samples", ch.start, ch.stop)])),
        no_run_ends=np.zeros((0, db.num_frames), dtype=np.int64))
    db._cache[key] = made
    return made


def buffer_kernel_data(c: Any, base: KernelData | None = None) -> KernelData:
    """The kernels' arrays for the buffer learned Character c plays now (its source regenerates the buffer
    at searches): the buffer's own arrays; the database-wide ones (normalisation, skeleton, layout, legs)
    from `base`, an earlier buffer's kernel data of the same character, when given."""
    if base is None:
        made = kernel_data(c)
        c.db._cache.pop(("runtime.kernel_data", id(c.data)), None)  # (a buffer is played once: not kept)
        base = made
    db, data = c.db, c.data
    starts, stops, durations, fps, root_xz, root_yaw = data._motion
    ch = c._matched_channel
    cache = db._cache
    key = ("runtime.matched_samples", ch.start, ch.stop)
    if key not in cache:
        c._matched(0)  # the buffer's matched samples, cached on it as the Python frame reads them
    lift = c._lift
    made = _NEW(KernelData)  # (the frozen dataclass filled at once: this runs at every buffer swap)
    made.__dict__.update({
        "data": data, "starts": starts, "stops": stops, "durations": durations, "fps": fps, "root_xz": root_xz,
        "root_yaw": root_yaw, "range_of_frame": np.asarray(db.range_of_frame, dtype=np.int64),
        "features": np.ascontiguousarray(db.features), "norm": base.norm,
        "contacts": np.ascontiguousarray(db.contacts, dtype=np.bool_), "parents": base.parents,
        "roots": np.ascontiguousarray(data.roots, dtype=np.bool_), "future_times": base.future_times,
        "layout": base.layout, "leg_rows": base.leg_rows,
        # The swing lift reads the table the source gave it with the buffer (learned_source._install).
        "lift_table": (np.ascontiguousarray(lift.table, dtype=np.float64) if lift is not None
                       else np.zeros((db.num_frames, len(c._legs), 2))),
        "matched_local": np.ascontiguousarray(cache[key]), "no_run_ends": base.no_run_ends})
    return made


def covers(c: Any, learned: bool = False) -> bool:
    """Whether the kernels run Character c's frames under its present settings (the per-frame conditions,
    a stick input and a policy without `hold_tracking_m`, are checked by `Frame.steps`' caller). A learned
    character only with `learned=True` (its own frame: `Character.steps`; a crowd's kernels share one
    database's arrays, which a learned character's buffer is not)."""
    from engine.runtime.pose_kernel import pose_frame_numba

    s = c.settings
    return (ck.NUMBA and c._matched_channel is not None and (learned or c._learned is None)
            and c._pose_frame is pose_frame_numba and not c._has_past and not (s.warp.orientation or s.warp.stride))


# The FrameOutput arrays read from the frame's output buffer, in the order `Frame.steps` unpacks them.
_OUT_ORDER = ("out_rot", "out_pos", "out_global", "root_rotation", "desired_v", "traj_pos", "traj_dir", "matched")

_POLICIES_KEPT = 256  # policies whose subset rows a frame keeps (the graph has a few; more are rebuilt)


class Frame:
    """Character c's frame on the kernels: its kernel data and what it derives from its settings and policies
    (refreshed when they change). The frame's argument rows live beside the state in c's packed row
    (`crowd_state.packed_row`), so each kernel call passes a few buffers."""

    def __init__(self, c: Any) -> None:
        self.c = c
        self.learned = c._learned  # a learned source answers the search and swaps the buffer played
        self.kd = kernel_data(c) if self.learned is None else buffer_kernel_data(c)
        st = c._st
        self.buffers, self.offsets, self.out_length = st.buffers, st.offsets, st.out_length
        table = st.offsets
        # Where the frame's outputs lie in its output buffer: (start, stop, shape) per FrameOutput array.
        self.out_fields = {name: (int(table[k, 0]), int(table[k, 0] + table[k, 1] * table[k, 2]),
                                  tuple(int(d) for d in table[k, 1:1 + len(shape)]))
                           for k, (name, kind, shape) in enumerate(ck.ROW_FIELDS) if kind == "o"}
        # The FrameOutput arrays' (start, stop, shape) in the order `steps` reads them, and desired_yaw's index.
        self.spans = tuple(self.out_fields[name] for name in _OUT_ORDER)
        self.desired_yaw_at = self.out_fields["desired_yaw"][0]
        self.speeds_set: Any = None  # the (intent settings, speeds) now in the row's speeds
        self.settings: Any = None  # the settings object prm / heights were filled from
        self.lock_dt: float | None = None
        self.policies: dict[int, tuple] = {}  # id(policy) -> (policy, subset row, run ends, rules)
        self.speeds_of: dict[Any, tuple] = {}  # gait -> (intent settings, (forward, side, back))

    def _refresh(self) -> None:
        """The settings row, the planted heights and the foot-lock parameters after a settings change."""
        c, st = self.c, self.c._st
        st.prm[0] = settings_row(c.settings)
        st.prm[0, ck.P_LIFT] = 1.0 if c._lift is not None else 0.0
        if c._legs:
            st.heights[0] = ck.foot_lock_heights(len(c._legs), c._planted_heights, c._planted_toes)
        self.settings = c.settings
        self.lock_dt = None

    def _policy(self, policy: Any) -> tuple:
        found = self.policies.get(id(policy))
        if found is None or found[0] is not policy:
            if len(self.policies) >= _POLICIES_KEPT:  # a caller building a policy every frame: stay bounded
                self.policies.clear()
            tags = policy.tags
            if tags is None or self.learned is not None:  # (learned: the source keeps to the subset)
                row, ends = -1, self.kd.no_run_ends
            else:
                from engine.runtime.player import cached_subset_run_ends

                row, ends = 0, np.ascontiguousarray(cached_subset_run_ends(self.c.db, tags)[None].astype(np.int64))
            rules = policy.settings
            found = self.policies[id(policy)] = (policy, row, ends, rules.min_segment_s, rules.jump_margin)
        return found

    def steps(self, dt: float, x: Any, blend: Any):
        """The frame as `Character.steps` runs it (a generator: yields the SearchRequest when it searches,
        returns the FrameOutput); x: the frame's Inputs (a stick input)."""
        from engine.runtime.character import reported_frame

        c, kd, st = self.c, self.kd, self.c._st
        learned = self.learned
        if learned is not None and kd.data is not c.data:  # (a search on the Python path swapped the buffer)
            kd = self.kd = buffer_kernel_data(c, kd)
        fb, ib, bb = self.buffers
        offs = self.offsets
        s = c.settings
        if s is not self.settings:
            self._refresh()
        if self.lock_dt != dt:
            st.lock_params[0] = ck.foot_lock_params(s.foot_lock, dt)
            self.lock_dt = dt
        # The frame's inputs to the kernels.
        stick = x.stick
        row = st.stick[0]
        row[0], row[1] = stick[0], stick[1]
        st.camera[0] = x.camera_yaw
        strafe = st.strafe[0] = bool(x.strafe)
        st.facing[0] = x.facing_yaw if strafe and x.facing_yaw is not None else math.nan
        gait = x.gait
        intent = s.intent
        found = self.speeds_of.get(gait) if gait is None or type(gait) is str else None
        if found is None or found[0] is not intent:
            g = intent.speeds(gait)
            found = (intent, (g.forward, g.side, g.back))
            if gait is None or type(gait) is str:
                self.speeds_of[gait] = found
        if found is not self.speeds_set:  # (the row keeps them: written when they change)
            st.speeds[0] = found[1]
            self.speeds_set = found
        policy, prev = c.policy, c._prev_policy
        st.interrupt[0] = policy is not prev and policy != prev and c._policy_interrupts(prev, policy)
        c._prev_policy = policy
        _, row, run_ends, min_segment, jump_margin = self._policy(policy)
        st.subset_row[0] = row

        # 1-6. Intent, spikes, simulation and prediction, whether to search, the query (crowd_kernels.pre_search).
        out = np.empty(self.out_length)
        query = np.empty((1, kd.features.shape[1]), dtype=np.float32)
        ck.pre_search_row(dt, fb, ib, bb, out, query, offs, run_ends, kd.future_times, kd.starts, kd.stops,
                          kd.durations, kd.fps, kd.layout, kd.features, kd.norm)
        why = st.reason.item(0)
        cur = st.current.item(0)
        events: list[dict[str, Any]] = []
        best = -1
        if why:
            # 6. The search request (as Character.steps makes it), answered by the caller.
            clock = st.clock.item(0)
            settings = policy.settings if why == ck.INTERVAL else forced_search_settings(policy.settings)
            keep = settings.reselect_history_s
            c._selected = selected = [(f, t) for f, t in c._selected if clock - t < keep]
            tags = policy.tags
            current_frame = cur if st.started.item(0) and why != ck.RANGE_END and why != ck.SUBSET_END else None
            history = tuple((f, clock - t) for f, t in selected)
            q = query[0]
            # (q @ q is finite when every value is; a huge one may overflow it: then the constructor checks)
            if (tags is None or type(tags) is str) and type(settings) is SearchSettings and math.isfinite(q @ q):
                request = _NEW(SearchRequest)  # the checked record, filled at once (q is already float32 (D,))
                request.__dict__.update({"query": q, "tags": tags, "current_frame": current_frame,
                                         "settings": settings, "history": _normalise_history(history)})
            else:
                request = SearchRequest(query=q, tags=tags, current_frame=current_frame, settings=settings,
                                        history=history)
            c.last_request = request
            if learned is not None:  # the source answers and may swap the buffer (as in the Python frame)
                result = learned.search(c, request)
                if kd.data is not c.data:
                    kd = self.kd = buffer_kernel_data(c, kd)
                cur = c.data.frame(c.range_index, c.time)
                st.current[0] = cur
            else:
                result = yield request
            c.last_search = result
            best = int(result.frame)
            kept = bool(result.kept_current)
            cost = float(result.cost) if best >= 0 else None
            continuing = result.continuing_cost
            st.best[0], st.kept[0] = best, kept
            st.cost[0] = cost if cost is not None else 0.0
            st.continuing[0] = math.nan if continuing is None else continuing
            # (the calm rules and the blend are read only after a search)
            st.min_segment[0], st.jump_margin[0] = min_segment, jump_margin
            # (a clip travelling the wrong way is not held; a learned source decides its own jumps: its buffer
            # follows them)
            if learned is not None or holds_lifted(c.db, request, why == ck.INTERVAL, min_segment, jump_margin, best):
                st.min_segment[0] = st.jump_margin[0] = 0.0
            if blend is not None:
                st.cut[0] = blend.mode == "none"
                st.blend_halflife[0] = math.nan if blend.halflife is None else blend.halflife
            else:
                st.cut[0], st.blend_halflife[0] = False, math.nan

        # 6-11. Jump + inertialize, time, root motion and sync, pose, swing lift, foot locks (post_search).
        lift = c._lift
        if lift is not None:
            st.lift_pending[0] = math.nan if lift.pending is None else lift.pending
            st.lift_active[0], st.lift_watch[0] = lift.active, lift.watch
        data = kd.data
        ck.post_search_row(dt, fb, ib, bb, out, offs, run_ends, kd.starts, kd.stops, kd.durations, kd.fps,
                           kd.range_of_frame, data.rotations, data.positions, data.angular_velocities,
                           data.velocities, kd.root_xz, kd.root_yaw, kd.parents, kd.roots, kd.contacts, kd.leg_rows,
                           kd.matched_local, kd.lift_table)
        if lift is not None:
            pending = st.lift_pending.item(0)
            lift.pending = None if pending != pending else pending
            lift.active, lift.watch = st.lift_active.item(0), st.lift_watch.item(0)
        range_index = st.range_index.item(0)
        db_frame = st.db_frame.item(0)
        jumped = st.jumped.item(0)
        if why:
            calm = ck.HOLDS[st.hold.item(0)]
            events.append({"type": "search", "reason": ck.REASONS[why], "best_frame": best, "cost": cost,
                           "kept_current": kept or calm is not None, "current_frame": cur,
                           **({"held": calm} if calm is not None else {})})
            if jumped:
                events.append({"type": "jump", "from_frame": cur, "to_frame": best,
                               "from_range": st.jump_from_range.item(0), "to_range": range_index,
                               "to_time": st.jump_to_time.item(0)})
                c._selected.append((best, st.clock.item(0)))
        if st.range_ended.item(0):
            events.append({"type": "range_end", "range": range_index,
                           "db_frame": int(data.ranges[range_index][1]) - 1})
        (r0, r1, rs), (p0, p1, ps), (g0, g1, gs), (q0, q1, qs), (v0, v1, vs), (t0, t1, ts), (d0, d1, ds), \
            (m0, m1, ms) = self.spans
        traj_pos, traj_dir = out[t0:t1].reshape(ts), out[d0:d1].reshape(ds)
        shown_time = st.time.item(0)
        # (with a learned source, what the frame reports: the nearest database frame, or the buffer's own)
        return reported_frame({
            "local_rotations": out[r0:r1].reshape(rs), "local_positions": out[p0:p1].reshape(ps),
            "global_positions": out[g0:g1].reshape(gs), "root_position": st.root_pos[0].copy(),
            "root_rotation": out[q0:q1].reshape(qs), "sim_position": st.sim_pos[0].copy(),
            "sim_yaw": st.sim_yaw.item(0), "desired_velocity": out[v0:v1].reshape(vs),
            "desired_yaw": out.item(self.desired_yaw_at),
            "range_index": range_index, "time": shown_time, "db_frame": db_frame,
            "search": c.last_search,
            "trajectory": traj_pos if c._output_all else traj_pos[c._output_idx],
            "trajectory_directions": traj_dir if c._output_all else traj_dir[c._output_idx],
            "matched_trajectory": out[m0:m1].reshape(ms), "trajectory_times": c._output_times,
            "searched": why != 0, "jumped": jumped, "events": events, "curves": {},
            "warp_angle": 0.0}, learned)  # the compiled frame never warps (`covers` sends warping to Python)


__all__ = ["Frame", "KernelData", "buffer_kernel_data", "covers", "kernel_data"]
