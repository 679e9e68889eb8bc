"""Run a controller (the MM Character or the baseline) through a scenario, record it, score it, save it.

`run_scenario` steps any controller with `update(dt, inputs, policy=None) -> FrameOutput` over a
scripted input; the input of a step is sampled at the step's midpoint, so runs at different frame rates
see the same commands. A per-frame *policy source* (the seam for gameplay graphs) may supply the match
policy, the active state's name and extra events. `run_graph` runs a gameplay graph's character
(state machine + motion matching + montages) with the scenario's keys driving the graph's variables and
triggers. `write_run` writes the run directory of CONTRACTS.md.

Event times: every event carries `frame` (the output frame's index) and `t`; montage events happen
`offset` seconds into their frame's step, so their `t` is the step's start plus that offset; all other
events (search, jump, range_end, state_entered, state_exited) take the output frame's time. A search
event also carries the debugger's fields (engine.viz.search_info: status, clip, clip_time, channel_costs,
bias, continuing_cost, discarded, ...) and `request`, an index into the record's `search_requests`
that `write_run` turns into the request itself, its ranked candidates and the chosen pose's ghost.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt

from engine.core.errors import ScenarioError
from engine.database.model import MotionDatabase
from engine.eval import metrics as m
from engine.eval.scenario import Sample, Scenario, ScriptedInput, check_step_rate, load_scenario
from engine.montage.events import EVENT_TYPES as MONTAGE_EVENT_TYPES
from engine.search import MatchPolicy

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class PolicyStep:
    """What a policy source says for one frame: the match policy, the active state, extra events."""

    policy: MatchPolicy | None = None
    state: str = ""
    events: tuple[dict[str, Any], ...] = ()


PolicySource = Callable[[float, float, Sample], "PolicyStep | MatchPolicy | None"]
"""Called once per frame with (time at the step's start, dt, the scenario sample)."""


@dataclass(frozen=True, eq=False)
class RunRecord:
    """Per-frame arrays of one run (N frames) and its events; `t` is each output frame's time."""

    name: str
    t: FloatArray
    global_positions: FloatArray
    local_rotations: FloatArray
    local_positions: FloatArray
    root_positions: FloatArray
    root_yaw: FloatArray
    sim_positions: FloatArray
    sim_yaw: FloatArray
    desired_velocity: FloatArray
    desired_yaw: FloatArray
    desired_trajectory: FloatArray
    matched_trajectory: FloatArray
    db_frame: npt.NDArray[np.int64]
    range_index: npt.NDArray[np.int64]
    time: FloatArray
    state: tuple[str, ...]
    searched: npt.NDArray[np.bool_]
    jumped: npt.NDArray[np.bool_]
    in_subset: npt.NDArray[np.bool_]
    events: list[dict[str, Any]] = field(default_factory=list)
    db: MotionDatabase | None = None  # the database it played (run_graph fills it, so write_run needs no db)
    fps: float | None = None  # the step rate for motion.bvh (None: from the mean step)
    # The SearchRequest of each search event, in order (None where the controller does not expose it):
    # `write_run` ranks each one's candidates for the viewer's search debugger (engine.search.explain).
    search_requests: tuple[Any, ...] = ()
    # (N,) the orientation warp's turn of the lower body per frame (rad; FrameOutput.warp_angle, 0 without
    # warping): the output's legs travel along the played clip's direction turned by it (direction compliance).
    warp_angle: FloatArray | None = None


def steps(duration: float, fps: float) -> FloatArray:
    """Fixed steps of 1/fps covering `duration` seconds."""
    check_step_rate(fps, duration)  # bounded step count and size (ScenarioError otherwise)
    n = max(int(math.ceil(duration * fps - 1e-9)), 1)
    return np.full(n, 1.0 / fps)


def jittered_steps(duration: float, fps: float, jitter: float = 0.5, seed: int = 0) -> FloatArray:
    """Irregular steps around 1/fps (± `jitter` of it, seeded) covering `duration` seconds."""
    check_step_rate(fps, duration)
    rng = np.random.default_rng(seed)
    out, total = [], 0.0
    while total < duration - 1e-9:
        dt = min((1.0 + rng.uniform(-jitter, jitter)) / fps, duration - total)
        out.append(dt)
        total += dt
    return np.asarray(out)


def run_scenario(controller: Any, script: ScriptedInput, dts: Sequence[float], db: MotionDatabase,
                 policy_source: PolicySource | None = None) -> RunRecord:
    """Step `controller` through `script` with the given steps and record every output frame."""
    rows: dict[str, list[Any]] = {k: [] for k in _RECORDED}
    events: list[dict[str, Any]] = []
    requests: list[Any] = []
    now = 0.0
    for frame, dt in enumerate(dts):
        dt = float(dt)
        sample = script.at(now + 0.5 * dt)
        step = policy_source(now, dt, sample) if policy_source is not None else None
        if isinstance(step, MatchPolicy) or step is None:
            step = PolicyStep(policy=step)
        out = controller.update(dt, sample.inputs, policy=step.policy)
        now += dt
        policy = getattr(controller, "policy", None)
        tags = policy.tags if policy is not None else None
        for event in (*step.events, *out.events):
            events.append(_with_search({"t": now, "frame": frame, **event}, out, controller, db, requests))
        _record(rows, out, now, step.state, bool(db.frame_mask(tags)[out.db_frame]))
    return _finish(script.name, rows, events, requests=requests)


_RECORDED = ("t", "global_positions", "local_rotations", "local_positions", "root_positions", "root_yaw",
             "sim_positions", "sim_yaw", "desired_velocity", "desired_yaw", "desired_trajectory",
             "matched_trajectory", "db_frame", "range_index", "time", "state", "searched", "jumped", "in_subset",
             "warp_angle")


def _record(rows: dict[str, list[Any]], out: Any, now: float, state: str, in_subset: bool) -> None:
    """Append one FrameOutput to the per-frame rows."""
    rows["t"].append(now)
    rows["global_positions"].append(out.global_positions)
    rows["local_rotations"].append(out.local_rotations)
    rows["local_positions"].append(out.local_positions)
    rows["root_positions"].append(out.root_position)
    rows["root_yaw"].append(out.root_yaw)
    rows["sim_positions"].append(out.sim_position)
    rows["sim_yaw"].append(out.sim_yaw)
    rows["desired_velocity"].append(out.desired_velocity)
    rows["desired_yaw"].append(out.desired_yaw)
    rows["desired_trajectory"].append(out.trajectory)
    rows["matched_trajectory"].append(out.matched_trajectory)
    rows["db_frame"].append(out.db_frame)
    rows["range_index"].append(out.range_index)
    rows["time"].append(out.time)
    rows["state"].append(state)
    rows["searched"].append(out.searched)
    rows["jumped"].append(out.jumped)
    rows["in_subset"].append(in_subset)
    rows["warp_angle"].append(float(getattr(out, "warp_angle", 0.0)))


def _finish(name: str, rows: dict[str, list[Any]], events: list[dict[str, Any]],
            db: MotionDatabase | None = None, fps: float | None = None, requests: Sequence[Any] = ()) -> RunRecord:
    arrays = {k: np.asarray(v) for k, v in rows.items() if k != "state"}
    return RunRecord(name=name, state=tuple(rows["state"]), events=events, db=db, fps=fps,
                     search_requests=tuple(requests), **arrays)


def _with_search(event: dict[str, Any], out: Any, controller: Any, db: MotionDatabase,
                 requests: list[Any]) -> dict[str, Any]:
    """A search event with what the debugger shows (engine.viz.search_info: status, clip and time, cost per
    channel, biases, discards), its request kept in `requests` (the event's `request` indexes it)."""
    if event.get("type") != "search" or out.search is None:
        return event
    from engine.viz.search_info import search_summary

    character = getattr(controller, "character", controller)
    event.update({k: v for k, v in search_summary(out.search, db).items() if k != "frame"})
    event["request"] = len(requests)
    requests.append(getattr(character, "last_request", None))
    return event


def _graph_inputs(sample: Sample, triggers: Sequence[str], variables: Any) -> dict[str, Any]:
    """A GraphCharacter's inputs for one step: the character's own inputs (those the graph also declares
    only once the scenario has set them), the scenario's variables, and the triggers fired this step."""
    inputs: dict[str, Any] = {}
    for f in dataclasses.fields(sample.inputs):
        value = getattr(sample.inputs, f.name)
        if f.name in variables and value is None:
            continue  # unset in the scenario: the graph keeps its own default
        inputs[f.name] = value
    inputs.update(sample.variables)
    for name in triggers:
        inputs[name] = True
    return inputs


def _graph_engine(engine_or_graph_path: Any, database: Any) -> Any:
    from engine.runtime.engine import Engine

    if isinstance(engine_or_graph_path, Engine):
        if database is not None:
            raise ScenarioError("run_graph: pass `database=` with a graph path, not with a loaded Engine",
                                hint="Engine.load(graph, database=db) already chose the database")
        return engine_or_graph_path
    return Engine.load(engine_or_graph_path, database=database)


def _scripted(scenario: Any) -> ScriptedInput:
    if isinstance(scenario, ScriptedInput):
        return scenario
    if isinstance(scenario, Scenario):
        return ScriptedInput(scenario)
    return ScriptedInput(load_scenario(scenario))


def run_graph(engine_or_graph_path: Any, scenario: Any, *, fps: float | None = None,
              database: Any = None, dts: Sequence[float] | None = None,
              settings: Any = None) -> RunRecord:
    """Run a gameplay graph's character through a scenario and record every frame and event.

    engine_or_graph_path: an `Engine` or a graph YAML path (loaded with `database`, default the graph's
    own `database:`; a MotionDatabase, store .npz or manifest .yaml); scenario: a path, a Scenario or a
    ScriptedInput — its keys drive the graph's variables (`stick`, `gait`, `strafe` and `variables:`)
    and `triggers:`, checked against the graph's declarations first (ScenarioError at the key);
    fps: step rate (default the scenario's), or explicit `dts`; settings: CharacterSettings (default the
    engine's). The record's `state` is the active leaf state per frame, `in_subset` whether the played
    frame is in the active state's tag subset; events are the machine's, the search's and the montages'
    (see the module docstring for their `t`).
    """
    from engine.eval.scenario import check_against_graph

    engine = _graph_engine(engine_or_graph_path, database)
    script = _scripted(scenario)
    check_against_graph(script.scenario, engine.graph.variables, f"graph {engine.graph.name or engine.graph.file!r}")
    if dts is None:
        rate = float(fps) if fps is not None else float(script.scenario.fps)
        if not (math.isfinite(rate) and rate > 0):
            raise ScenarioError(f"fps must be a positive number, got {fps!r}")
        dts = steps(script.duration, rate)
    hero = engine.spawn(settings)
    db = engine.db
    variables = engine.graph.variables
    rows: dict[str, list[Any]] = {k: [] for k in _RECORDED}
    events: list[dict[str, Any]] = []
    requests: list[Any] = []
    now = 0.0
    for frame, dt in enumerate(dts):
        dt = float(dt)
        sample = script.at(now + 0.5 * dt)
        inputs = _graph_inputs(sample, script.triggers_between(now, now + dt), variables)
        out = hero.update(dt, inputs)
        start, now = now, now + dt
        for event in out.events:
            when = start + float(event["offset"]) if event.get("type") in MONTAGE_EVENT_TYPES else now
            events.append(_with_search({"t": when, "frame": frame, **event}, out, hero.character, db, requests))
        in_subset = bool(db.frame_mask(hero.character.policy.tags)[out.db_frame])  # cached per query by the db
        _record(rows, out, now, hero.state, in_subset)
    mean_dt = float(np.mean(dts)) if len(dts) else 0.0
    return _finish(script.name, rows, events, db, 1.0 / mean_dt if mean_dt > 0 else None, requests)


def played_contacts(db: MotionDatabase, range_index: npt.NDArray[np.int64], time: FloatArray
                    ) -> npt.NDArray[np.bool_]:
    """(N, 2) foot contacts of the played poses: a pose between two frames is in contact only when both
    frames are (the nearest frame alone would count lift-off and landing half a frame early)."""
    start = db.ranges[range_index, 0]
    stop = db.ranges[range_index, 1]
    position = np.maximum(time, 0.0) * db.fps
    i0 = np.minimum(start + np.floor(position + 1e-9).astype(np.int64), stop - 1)
    between = (position - np.floor(position + 1e-9)) > 1e-6
    i1 = np.where(between, np.minimum(i0 + 1, stop - 1), i0)
    return db.contacts[i0] & db.contacts[i1]


def data_foot_skate(db: MotionDatabase, record: RunRecord) -> float:
    """Label-based skate (cm/s, as `locked_skate_cm_s`) the database's own clips have along the frames the run played, at the run's
    rate: consecutive output frames in one range without a jump, feet taken from the clip in its own
    world. The floor for this scenario's motion (the database-wide raw figure mixes in slower clips)."""
    key = "eval.world_feet"
    if key not in db._cache:
        from engine.motion.kinematics import forward_kinematics

        _, world = forward_kinematics(db.skeleton.parents, db.local_rotations, db.local_positions)
        left, right = m.foot_joints(db)
        db._cache[key] = world[:, [list(left), list(right)]].astype(np.float64)  # (F, 2, K, 3)
    feet = db._cache[key]
    start = db.ranges[record.range_index, 0]
    stop = db.ranges[record.range_index, 1]
    position = np.maximum(record.time, 0.0) * db.fps
    i0 = np.minimum(start + np.floor(position).astype(np.int64), stop - 1)
    i1 = np.minimum(i0 + 1, stop - 1)
    u = (position - np.floor(position))[:, None, None, None]
    played = feet[i0] + (feet[i1] - feet[i0]) * u  # (N, 2, K, 3)
    contacts = played_contacts(db, record.range_index, record.time)
    dt = np.diff(record.t)
    same = (record.range_index[1:] == record.range_index[:-1]) & ~record.jumped[1:] & (dt > 0)
    speed = m.planted_speeds(played, dt)  # (N-1, 2)
    ok = same[:, None] & contacts[1:] & contacts[:-1]
    weights = np.broadcast_to(dt[:, None], ok.shape)[ok]
    return float((speed[ok] * weights).sum() / weights.sum() * 100.0) if weights.sum() > 0 else 0.0


def compute_metrics(record: RunRecord, db: MotionDatabase,
                    settings: m.MetricSettings = m.MetricSettings()) -> dict[str, float | None]:
    """The metrics of docs/quality.md for one run (None where the scenario commands no such change):
    `metrics.METRIC_NAMES` (output-only ones first), then `metrics.EXTRA_METRIC_NAMES` (the raw played
    clips' figures beside them, like for like; see `engine.eval.quality`)."""
    from engine.eval.quality import run_quality

    t = np.concatenate([[0.0], record.t])
    positions = np.concatenate([record.global_positions[:1], record.global_positions])
    contacts = played_contacts(db, record.range_index, record.time)
    contacts = np.concatenate([contacts[:1], contacts])
    jumps_per_s, segment = m.jitter(record.t, record.jumped)
    desired_speed = np.hypot(record.desired_velocity[:, 0], record.desired_velocity[:, 2])
    quality = run_quality(record, db, settings)
    values = {
        **quality,
        "locked_skate_cm_s": m.locked_skate(positions, contacts, m.foot_joints(db), t),
        "jumps_per_s": jumps_per_s,
        "tracking_error_m": m.tracking_error(record.sim_positions, record.root_positions),
        "heading_response_s": m.heading_response(record.t, record.desired_yaw, record.root_yaw, settings),
        "speed_response_s": m.speed_response(record.t, desired_speed, record.root_positions, settings),
        "tag_compliance": m.tag_compliance(record.in_subset),
        "raw_locked_skate_cm_s": data_foot_skate(db, record),
        "mean_segment_s": segment,
    }
    return {name: values[name] for name in m.METRIC_NAMES + m.EXTRA_METRIC_NAMES}


def graph_metrics(record: RunRecord) -> dict[str, Any]:
    """Gameplay-graph figures of a run: `state_changes` (state_entered events after the first frame),
    `tag_compliance_by_state` (share of each state's frames in its subset) and `montage_events` (count)."""
    states = np.asarray(record.state, dtype=str)
    by_state = {str(name): float(record.in_subset[states == name].mean()) for name in sorted(set(record.state))}
    return {
        "state_changes": sum(1 for e in record.events if e.get("type") == "state_entered" and e["frame"] > 0),
        "tag_compliance_by_state": by_state,
        "montage_events": sum(1 for e in record.events if e.get("type") in MONTAGE_EVENT_TYPES),
    }


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(float(value)) else None
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    return value


def write_run(record: RunRecord, db: MotionDatabase | str | Path, out_dir: str | Path | None = None,
              fps: float | None = None, metrics: dict[str, float | None] | None = None, *,
              candidates: int = 5) -> Path:
    """Write `motion.bvh`, `frames.npz`, `events.jsonl` and `metrics.json` into `out_dir` (through
    `engine.viz.recorder.Recorder` and `engine.viz.rundir.write_run_dir`, the documented export API).

    `write_run(record, db, out_dir, fps)`, or `write_run(record, out_dir)` for a record that carries
    its database and rate (as `run_graph`'s do). Each search event keeps its request (`request`: query,
    tags, current frame, history, non-default settings) and, with `candidates` > 0, that many ranked
    candidates (`best`) and near misses (`near_misses`) with clip names, times and costs per channel.
    """
    from engine.core import quat
    from engine.viz.recorder import Recorder
    from engine.viz.rundir import write_run_dir
    from engine.viz.search_info import candidate_fields, ghost_pose, request_fields

    if not isinstance(db, MotionDatabase):
        if out_dir is not None:
            raise TypeError("write_run(record, out_dir) takes no second folder; pass write_run(record, db, out_dir, fps)")
        db, out_dir = record.db, db
        if db is None:
            raise ScenarioError("this run record carries no database; call write_run(record, db, out_dir, fps)")
    if out_dir is None:
        raise TypeError("write_run needs an output folder")
    if fps is None:
        fps = record.fps if record.fps else (1.0 / float(np.mean(np.diff(np.concatenate([[0.0], record.t]))))
                                           if len(record.t) else 30.0)
    names = np.asarray(db.skeleton.names, dtype=str)
    frames = dict(
        t=record.t, joint_names=names, parents=np.asarray(db.skeleton.parents, dtype=np.int64),
        global_positions=record.global_positions.astype(np.float32),
        root_positions=record.root_positions, root_yaw=record.root_yaw, sim_positions=record.sim_positions,
        sim_yaw=record.sim_yaw, desired_velocity=record.desired_velocity, desired_yaw=record.desired_yaw,
        desired_trajectory=record.desired_trajectory, matched_trajectory=record.matched_trajectory,
        db_frame=record.db_frame, range_index=record.range_index,
        state=np.asarray(record.state, dtype=str) if record.state else np.zeros(0, dtype="<U1"),
        searched=record.searched, jumped=record.jumped, in_subset=record.in_subset,
    )
    events = []
    for event in record.events:
        index = event.get("request") if event.get("type") == "search" else None
        if isinstance(index, int):  # the in-memory index into record.search_requests (None past its end)
            event = dict(event)
            request = record.search_requests[index] if 0 <= index < len(record.search_requests) else None
            fields = request_fields(request) if request is not None else None
            if fields is None:
                del event["request"]
            else:
                event["request"] = fields
            if request is not None and candidates > 0 and event.get("channel_costs"):
                event.update(candidate_fields(db, request, candidates))
            at, chosen = event.get("frame"), event.get("best_frame")
            if isinstance(at, int) and 0 <= at < len(record.t) and isinstance(chosen, int) and chosen >= 0:
                event["ghost"] = ghost_pose(db, chosen, record.root_positions[at], quat.from_yaw(record.root_yaw[at]))
        events.append(event)
    if metrics is None:
        metrics = compute_metrics(record, db)
    # Every file is written atomically: a run that fails half-way keeps the previous run's files whole.
    out = write_run_dir(out_dir, frames, events, metrics)
    Recorder.from_arrays(db.skeleton, float(fps), record.local_rotations, record.local_positions,
                         name=record.name or "run").save_bvh(out / "motion.bvh")
    return out
