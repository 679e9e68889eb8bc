"""`Engine.load("graphs/locomotion.yaml").spawn()`: a gameplay graph, its database, and characters that run both.

Each `GraphCharacter.update(dt, inputs)`:
1. ticks the graph's state machine with the inputs it declares as variables;
2. starts the montages the entered states call (when the graph has `montages:`);
3. runs the motion-matching `Character` under the active state's MatchPolicy (with the inputs the
   character understands);
4. advances the montage layer and layers it over the pose; montage events feed back into the machine
   (`montage_blending_out` / `montage_ended` of the latest play arm `on_montage` transitions for the next
   tick; notifies run `on_notify` / `on_notify_end` writes);
5. writes the montages' curve values into the graph's `on_curve` variables (read by the next tick's
   guards);
6. returns a `GraphFrame` (the character's FrameOutput, its `curves` the montage curve values of the
   tick), its `events` led by the machine's `state_exited` / `state_entered` and followed by the
   montage events.

A graph's `database:` may be a store (`.npz`, loaded) or a manifest (`.yaml`): then a store cached under
`cache_dir` (default `$STATEMATCH_CACHE`, else `$XDG_CACHE_HOME/statematch`, else `~/.cache/statematch`) is used when it was built from the same
manifest, the same source file contents and the same store format, and (re)built and saved otherwise.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from engine.core import quat
from engine.core.cache import user_cache_dir
from engine.core.errors import DatabaseError, GraphError
from engine.core.yamlio import include_root_set
from engine.database.model import MotionDatabase
from engine.graph.batch_tick import QuietTicks
from engine.graph.compile import CompiledGraph, compile_report, graph_error
from engine.graph.machine import StateMachine, TickResult
from engine.graph.validate import validate_graph
from engine.runtime import copying as _copying
from engine.runtime.character import Character, FrameOutput, run_steps
from engine.runtime.fk_kernel import forward_kinematics, parents_first
from engine.runtime.intent import Inputs
from engine.runtime.pose import kinematic_levels
from engine.runtime.settings import CharacterSettings

_CHARACTER_INPUTS = frozenset(f.name for f in dataclasses.fields(Inputs))
_NEW = object.__new__
_EMPTY: dict[str, Any] = {}  # no inputs (only read)


def _replaced(out: FrameOutput, **changes: Any) -> FrameOutput:
    """`dataclasses.replace(out, **changes)` for a FrameOutput (no __post_init__, every field in the
    instance dict): the same record, its dict filled at once rather than through the frozen __init__."""
    made = _NEW(type(out))  # (a learned frame's report, still to be made, goes along: character.ReportedOnRead)
    fields = made.__dict__
    fields.update(out.__dict__)
    fields.update(changes)
    return made


# What a graph character's update returns: a FrameOutput whose `curves` holds the montage curve values
# of the tick (empty while no montage with curves plays). One type, so a frame is never copied to add them.
GraphFrame = FrameOutput


def default_cache_dir() -> Path:
    """Where stores built from manifests are kept (see `engine.core.cache.user_cache_dir`)."""
    return user_cache_dir()


def load_or_build_store(manifest_path: str | Path, *, cache_dir: str | Path | None = None,
                        rebuild: bool = False, progress: Callable | None = None) -> MotionDatabase:
    """The database of a manifest: the cached store when it was built from this manifest, these source
    file contents and this store format (`engine.database.cache`), else a fresh build saved to the cache."""
    from engine.database.cache import load_or_build_store as cached_load_or_build

    return cached_load_or_build(manifest_path, cache_dir=cache_dir if cache_dir is not None else default_cache_dir(),
                                rebuild=rebuild, progress=progress)


class GraphCharacter:
    """One character driven by the engine's graph: machine tick, motion matching under its policy, montages."""

    def __init__(self, engine: "Engine", settings: CharacterSettings | None = None) -> None:
        self.engine = engine
        self.machine = StateMachine(engine.graph)
        self.character = Character(engine.db, policy=self.machine.policy(),
                                   settings=settings if settings is not None else engine.settings,
                                   learned=engine.learned)
        self.montages = engine.montage_layer()
        self._levels = kinematic_levels(engine.db.skeleton.parents) if self.montages is not None else None
        parents = np.asarray(engine.db.skeleton.parents, dtype=np.int64)
        self._fk_parents = parents if self.montages is not None and parents_first(parents) else None  # compiled FK
        self.last_tick: TickResult | None = None
        self._memo: Any = None  # what the last tick left (`engine.graph.batch_tick.Memo`): quiet ticks skip the guards

    def __deepcopy__(self, memo: dict) -> "GraphCharacter":
        """A copy that runs on its own (machine, character, montages), sharing the engine, database and
        plans (engine.runtime.copying)."""
        return _copying.deep_copy(self, memo)

    def __copy__(self) -> "GraphCharacter":
        return _copying.shallow_copy(self)

    def __reduce__(self) -> tuple:
        return _copying.reduce(self)  # with the engine pickled beside it (engine.runtime.copying)

    @property
    def state(self) -> str:
        """The active leaf state."""
        return self.machine.state

    def update(self, dt: float, inputs: Mapping[str, Any] | None = None) -> FrameOutput:
        """Advance one frame. Input names the graph declares go to the machine; the character's own
        (stick, gait, strafe, camera_yaw, …) go to the character; a name known to neither is a GraphError."""
        # (`steps`, without its generator around the character's: the same calls in the same order)
        tick, character_inputs = self.before_core(dt, inputs)
        c = self.character
        out = run_steps(c.steps(dt, character_inputs, policy=tick.policy, blend=tick.blend), self.engine.db,
                        c.settings.search_backend)
        return self.after_core(dt, tick, out)

    def steps(self, dt: float, inputs: Mapping[str, Any] | None = None):
        """`update` as a generator (as `Character.steps`): yields the frame's SearchRequest when it
        searches, takes the SearchResult back by `send`, returns the FrameOutput."""
        tick, character_inputs = self.before_core(dt, inputs)
        out = yield from self.character.steps(dt, character_inputs, policy=tick.policy, blend=tick.blend)
        return self.after_core(dt, tick, out)

    def before_core(self, dt: float, inputs: Mapping[str, Any] | None) -> tuple[TickResult, dict[str, Any]]:
        """The frame up to the motion-matching core (1-2 of the module docstring): ticks the machine with
        its inputs and starts the montages entered states call; returns the tick and the character's inputs.
        (A crowd, `engine.runtime.crowd`, does the same work in its own loop, with the same quiet ticks, and
        runs the core of many characters in arrays between the two halves.)"""
        inputs = inputs or _EMPTY
        names = tuple(inputs)
        split = self.engine._input_split(names)
        # (a name list wholly the machine's / the character's: the same dict as the comprehension, copied)
        own = dict(inputs) if split[0] == names else {k: inputs[k] for k in split[0]}
        # The machine's tick; one that can only advance its clocks (the same inputs as last tick, nothing
        # fired, no timed guard: `engine.graph.batch_tick`) skips the guards and gives the same result.
        tick, self._memo = self.engine._quiet.tick(self.machine, self._memo, dt, own)
        self.last_tick = tick
        layer = self.montages
        if layer is not None:
            for call in tick.montage_calls:
                layer.play_request(call)
        return tick, dict(inputs) if split[1] == names else {k: inputs[k] for k in split[1]}

    def after_core(self, dt: float, tick: TickResult, out: FrameOutput) -> FrameOutput:
        """The frame after the motion-matching core (4-6 of the module docstring): the montage layer over
        the core's pose, its events fed back to the machine, the curves, the tick's events first."""
        layer = self.montages
        if layer is None or layer.idle:  # most frames: the character's own pose stands, so it is not copied
            curves = self.advance_idle_layer(dt) if layer is not None else None
        else:
            pose, montage_events = layer.update(dt, out.local_rotations, out.local_positions)
            self._feed_back(montage_events)
            curves = layer.curves
            if curves:
                self.machine.curves(curves)
            if pose.root_motion.weight > 0.0:
                out = self._apply_root_motion(out, pose)
            elif any(w > 0.0 for w in pose.slot_weights.values()):
                out = _replaced(
                    out, local_rotations=pose.local_rotations, local_positions=pose.local_positions,
                    global_positions=forward_kinematics(self._fk_parents, self._levels, pose.local_rotations,
                                                        pose.local_positions))
            out.events.extend(montage_events)
        if tick.events:
            out.events[:0] = [dict(e) for e in tick.events]
        return _replaced(out, curves=dict(curves)) if curves else out

    def advance_idle_layer(self, dt: float) -> dict[str, float]:
        """An idle montage layer's frame: advanced without touching the pose; its curves (written into the
        machine's `on_curve` variables when there are any) are returned."""
        layer = self.montages
        layer.advance_idle(dt)
        curves = layer.curves
        if curves:
            self.machine.curves(curves)
        return curves

    def _apply_root_motion(self, out: FrameOutput, pose: Any) -> FrameOutput:
        """A root-motion montage moves the character: the root (and the simulation with it) by the
        montage's displacement, and the layered pose's root joints re-placed under the moved root."""
        c = self.character
        old_root = c.root_position.copy()
        delta, dyaw = c.apply_root_motion(pose.root_motion.translation, pose.root_motion.yaw, pose.root_motion.weight)
        turn = quat.from_yaw(dyaw)
        rot, pos = pose.local_rotations.copy(), pose.local_positions.copy()
        roots = c.data.roots
        rot[roots] = quat.mul(turn, rot[roots])
        pos[roots] = quat.rotate(turn, pos[roots] - old_root) + c.root_position
        return _replaced(
            out, local_rotations=rot, local_positions=pos,
            global_positions=forward_kinematics(self._fk_parents, self._levels, rot, pos),
            root_position=c.root_position.copy(), root_rotation=quat.from_yaw(c.root_yaw),
            sim_position=c.sim.position.copy(), sim_yaw=c.sim.yaw)

    def _feed_back(self, events: list[dict[str, Any]]) -> None:
        """Montage events the graph listens to: montage ends (of the latest play) and notifies."""
        for event in events:
            kind = event["type"]
            if kind in ("montage_blending_out", "montage_ended"):
                if self.montages.is_current(event):
                    self.machine.montage_event("blending_out" if kind == "montage_blending_out" else "ended",
                                               event["montage"])
            elif kind in ("notify", "notify_begin"):
                self.machine.notify(event["name"])
            elif kind == "notify_end":
                self.machine.notify(event["name"], end=True)


class Engine:
    """A compiled graph with the motion database it runs against."""

    def __init__(self, graph: CompiledGraph, db: MotionDatabase,
                 settings: CharacterSettings | None = None, learned: Any | None = None) -> None:
        self.graph = graph
        self.db = db
        self.settings = settings if settings is not None else CharacterSettings()
        self.learned = learned  # a LearnedModel: characters run learned motion matching (engine.learned)
        self._pose_source: Any = None
        self._layer_layout: tuple[Any, int] | None = None  # (slot specs, root joint) of the montage layers
        self._splits: dict[tuple[str, ...], tuple[tuple[str, ...], tuple[str, ...]]] = {}
        self._quiet = QuietTicks()  # its characters' machine ticks (quiet ones without their guards)

    def _input_split(self, names: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """Which of a frame's input names go to the machine (the graph's variables) and which to the
        character (its own inputs), cached per name tuple; a name known to neither is a GraphError."""
        found = self._splits.get(names)
        if found is None:
            variables = self.graph.variables
            unknown = [k for k in names if k not in variables and k not in _CHARACTER_INPUTS]
            if unknown:
                from engine.core.suggest import suggestion_hint

                raise GraphError(f"unknown input {unknown[0]!r}",
                                 hint=suggestion_hint(unknown[0], sorted(set(variables) | _CHARACTER_INPUTS),
                                                      what="inputs"))
            found = (tuple(k for k in names if k in variables), tuple(k for k in names if k in _CHARACTER_INPUTS))
            if len(self._splits) < 256:
                self._splits[names] = found
        return found

    def montage_layer(self) -> Any:
        """A fresh montage layer for one character (None when the graph declares no montages). The clip
        source (files relative to the graph, or database ranges) is loaded once per engine."""
        if not self.graph.montages:
            return None
        from engine.montage.player import MontageLayer
        from engine.montage.source import build_pose_source

        if self._pose_source is None:
            self._pose_source = build_pose_source(self.graph.montages, base_dir=Path(self.graph.file).parent,
                                                  db=self.db, skeleton=self.db.skeleton)
        if self._layer_layout is None:  # the slots and root joint a layer resolves (bone roles: ms), once
            first = MontageLayer(self.graph.montages, self._pose_source, self.db.skeleton, self.graph.slots or None)
            self._layer_layout = (first.slot_specs, first.root_joint)
            return first
        slots, root_joint = self._layer_layout
        return MontageLayer(self.graph.montages, self._pose_source, self.db.skeleton, slots, root_joint=root_joint)

    @classmethod
    def load(cls, path: str | Path, *, database: str | Path | MotionDatabase | None = None,
             cache_dir: str | Path | None = None, settings: CharacterSettings | None = None,
             learned: Any | None = None, prepare: bool = True,
             include_root: str | Path | None = None) -> "Engine":
        """Load a graph and its database (`database` overrides the graph's `database:`), validate the
        graph against it (GraphError with every diagnostic on errors) and compile it. `learned` (a model
        path or LearnedModel; default the graph's `learned:`) runs learned motion matching; a
        `DecompressorOnly(model)` keeps the lookup search and decompresses the poses.

        prepare: make every state's search plan and load every compiled kernel now (`Engine.prepare`),
        so that no update of a character spawned from it stalls; False defers that work to first use.
        include_root: the folder `!include`s (of the graph and a manifest database) may read from
        (default: each file's own folder, or the root the caller set with `include_root_set`)."""
        if include_root is not None:
            with include_root_set(include_root):
                return cls.load(path, database=database, cache_dir=cache_dir, settings=settings, learned=learned,
                                prepare=prepare)
        report = validate_graph(path, use_cache=False)  # checked again below against the database it loads
        if not report.ok or report.graph is None:
            raise graph_error(report)
        if database is None:
            if report.graph.database is None:
                raise GraphError(f"graph {path} names no `database:`", path=str(path),
                                 hint="add `database: databases/<name>.yaml`, or pass database=")
            database = Path(path).parent / report.graph.database
        if isinstance(database, MotionDatabase):
            db = database
        elif Path(database).suffix == ".npz":
            db = MotionDatabase.load(database)
        else:
            db = load_or_build_store(database, cache_dir=cache_dir)
        checked = validate_graph(path, database=db)
        if learned is None and report.graph.learned is not None:
            learned = Path(path).parent / report.graph.learned
        from engine.learned.model import DecompressorOnly  # local, as learned_source: only a load needs it

        decompressor_only = isinstance(learned, DecompressorOnly)  # the lookup search keeps the tags
        if learned is not None and not decompressor_only and not hasattr(learned, "decompressor"):
            from engine.learned import load_model

            learned = load_model(learned)
        compiled = compile_report(checked)
        if learned is not None and not decompressor_only:
            _check_learned_subsets(compiled, learned, path)
        engine = cls(compiled, db, settings, learned)
        if prepare:
            engine.prepare()
        return engine

    def prepare(self) -> "Engine":
        """Make everything a run can need before its first update (see `engine.runtime.prepare`):
        every policy's search plan and subset caches, the montage clips, the compiled kernels."""
        from engine.runtime.prepare import prepare_engine

        prepare_engine(self)
        return self

    def spawn(self, settings: CharacterSettings | None = None) -> GraphCharacter:
        """A new character running this graph (each has its own machine and motion-matching state)."""
        return GraphCharacter(self, settings)

    def spawn_crowd(self, n: int, settings: CharacterSettings | Any = None, importance: Any = None) -> Any:
        """`n` characters running this graph, stepped together with one batched search per frame
        (`engine.runtime.crowd.Crowd`; settings: one for all or one per character)."""
        from engine.runtime.crowd import Crowd

        return Crowd(self, n, settings, importance)


def _check_learned_subsets(graph: CompiledGraph, model: Any, path: str | Path) -> None:
    """GraphError unless the learned model's projector was trained for every state's tag query."""
    from engine.core.errors import StatematchError
    from engine.learned.inference import subset_index

    for state in graph.states:
        if state.match is not None and not state.match_enums:
            try:
                subset_index(model, state.match)
            except StatematchError as error:
                raise GraphError(f"state {state.name!r}: {error.message}", path=str(path), hint=error.hint) from None


__all__ = ["Engine", "GraphCharacter", "GraphFrame", "default_cache_dir", "load_or_build_store"]
