"""One live play session: a graph's character stepped at a fixed rate, inputs from the page, hot reload.

`PlaySession` is plain Python (no web library): the server (`engine.serve.server`) calls `step()` at
the fixed rate, `set_inputs()` when the page sends controls, and `files_changed()` / `prepare()` /
`commit()` to hot-reload. `prepare()` does the slow part (validate, load or rebuild the database,
compile) without touching what runs; only a candidate without errors is committed, so the old graph
keeps running until the new one validates. On commit the character keeps its pose and place when the
database is unchanged, and the machine keeps its variables (those the new graph declares with the same
type) and its active states (when the new graph has them and they play no montage).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Mapping

from engine.core.diagnostics import Diagnostic
from engine.core.errors import StatematchError
from engine.serve.bindings import Bindings, load_bindings
from engine.serve.frames import frame_message


def _diag_json(d: Diagnostic) -> dict[str, Any]:
    return {"file": d.file, "line": d.line, "col": d.col, "severity": d.severity, "code": d.code,
            "message": d.message, "hint": d.hint, "where": f"{d.file}:{d.line}:{d.col}"}


def _error_diagnostics(error: StatematchError, default_file: str) -> list[dict[str, Any]]:
    diags = getattr(error, "diagnostics", None)
    if diags:
        return [_diag_json(d) for d in diags]
    file = str(getattr(error, "path", None) or default_file)
    line = int(getattr(error, "line", None) or 1)
    col = int(getattr(error, "col", None) or 1)
    message = str(error).splitlines()[0] if str(error) else type(error).__name__
    return [{"file": file, "line": line, "col": col, "severity": "error", "code": "",
             "message": message, "hint": getattr(error, "hint", "") or "", "where": f"{file}:{line}:{col}"}]


@dataclasses.dataclass
class Candidate:
    """A reload's outcome: an engine ready to run (None when the graph has errors) and its diagnostics."""

    engine: Any
    diagnostics: list[dict[str, Any]]
    files: dict[Path, float]
    bindings: Bindings | None
    db_file: Path | None = None


class PlaySession:
    """The live character of `graph_path` (see the module docstring).

    database: overrides the graph's `database:` (a manifest or a store); bindings_path: a YAML file of
    key / button overrides (engine.serve.bindings); step: the fixed simulation step in seconds.
    """

    def __init__(self, graph_path: str | Path, *, database: str | Path | None = None,
                 bindings_path: str | Path | None = None, cache_dir: str | Path | None = None,
                 step: float = 1.0 / 30.0) -> None:
        if not (math.isfinite(step) and step > 0.0):
            raise StatematchError(f"the play step must be a positive number of seconds, got {step}")
        self.graph_path = Path(graph_path)
        self.database = Path(database) if database is not None else None
        self.bindings_path = Path(bindings_path) if bindings_path is not None else None
        self.cache_dir = cache_dir
        self.step_s = float(step)
        self.version = 0
        self.engine: Any = None
        self.hero: Any = None
        self.bindings: Bindings | None = None
        self.diagnostics: list[dict[str, Any]] = []
        self.time = 0.0
        self.frames = 0
        self._files: dict[Path, float] = {}
        self._db_file: Path | None = None
        self._inputs: dict[str, Any] = {}
        self._pulses: set[str] = set()
        self.commit(self.prepare())

    # -- status ------------------------------------------------------------------------------------
    @property
    def state(self) -> str:
        """The active leaf state ("" while no graph has loaded)."""
        return self.hero.state if self.hero is not None else ""

    def status(self) -> dict[str, Any]:
        """What `GET /status` returns."""
        return {"graph": str(self.graph_path), "graph_version": self.version, "state": self.state,
                "time": round(self.time, 6), "frames": self.frames, "running": self.hero is not None,
                "diagnostics": list(self.diagnostics),
                "bindings": self.bindings.as_json() if self.bindings is not None else []}

    def hello(self) -> dict[str, Any]:
        """The first websocket message: the skeleton, bindings, version and diagnostics."""
        msg: dict[str, Any] = {"type": "hello", **self.status()}
        if self.engine is not None:
            sk = self.engine.db.skeleton
            msg.update(names=list(sk.names), parents=[int(p) for p in sk.parents], step=self.step_s)
        return msg

    # -- inputs ------------------------------------------------------------------------------------
    def set_inputs(self, values: Mapping[str, Any]) -> list[str]:
        """Controls from the page: held values stay until changed, triggers fire once. Returns the
        names ignored (not inputs of the running graph or the character)."""
        ignored = []
        graph_vars = self.engine.graph.variables if self.engine is not None else {}
        from engine.runtime.engine import _CHARACTER_INPUTS

        for name, value in values.items():
            spec = graph_vars.get(name)
            if spec is None and name not in _CHARACTER_INPUTS:
                ignored.append(name)
                continue
            if isinstance(value, list):
                value = tuple(float(v) for v in value)
            if spec is not None and spec.type == "trigger":
                if value:
                    self._pulses.add(name)
                continue
            self._inputs[name] = value
        return ignored

    # -- stepping ----------------------------------------------------------------------------------
    def step(self) -> dict[str, Any] | None:
        """Advance the character one fixed step; the frame message for the page (None: nothing runs)."""
        if self.hero is None:
            return None
        inputs = dict(self._inputs)
        for name in self._pulses:
            inputs[name] = True
        self._pulses.clear()
        try:
            out = self.hero.update(self.step_s, inputs)
        except StatematchError as error:
            # A bad input value (say an enum value the new graph dropped): report it and run without it.
            self._inputs = {}
            self.diagnostics = self.diagnostics + _error_diagnostics(error, str(self.graph_path))
            out = self.hero.update(self.step_s, {})
        self.time += self.step_s
        self.frames += 1
        return frame_message(out, self.hero, self.time)

    # -- hot reload --------------------------------------------------------------------------------
    def files_changed(self) -> bool:
        """True when a watched file (the graph, its includes, its database manifest, montage clips) changed."""
        for path, mtime in self._files.items():
            if _mtime(path) != mtime:
                return True
        return False

    def prepare(self) -> Candidate:
        """Validate and compile the graph as it is on disk now (slow; changes nothing that runs)."""
        from engine.graph.validate import validate_graph
        from engine.runtime.engine import Engine

        report = validate_graph(self.graph_path)
        files, db_file = _watch_list(self.graph_path, report, self.database)
        if not report.ok or report.graph is None:
            return Candidate(None, [_diag_json(d) for d in report.diagnostics], files, None, db_file)
        database: Any = self.database
        if self.engine is not None and self._same_database(files, db_file):
            database = self.engine.db  # unchanged: reuse it (and keep the character in place)
        try:
            engine = Engine.load(self.graph_path, database=database, cache_dir=self.cache_dir)
            bindings = load_bindings(report.graph, self.bindings_path)
        except StatematchError as error:
            return Candidate(None, _error_diagnostics(error, str(self.graph_path)), files, None, db_file)
        warnings = [_diag_json(d) for d in engine.graph.diagnostics]
        return Candidate(engine, warnings, files, bindings, db_file)

    def commit(self, candidate: Candidate) -> bool:
        """Switch to a prepared candidate when it has no errors (True); else only show its diagnostics."""
        self._files = candidate.files
        self.diagnostics = candidate.diagnostics
        if candidate.engine is None:
            return False
        self._db_file = candidate.db_file
        old_hero, old_engine = self.hero, self.engine
        hero = candidate.engine.spawn()
        if old_hero is not None:
            if old_engine is not None and candidate.engine.db is old_engine.db:
                hero.character = old_hero.character  # same database: keep the pose and the place
            _carry_machine(old_hero.machine, hero.machine)
        self.engine, self.hero, self.bindings = candidate.engine, hero, candidate.bindings
        self.version += 1
        return True

    def _same_database(self, files: dict[Path, float], db_file: Path | None) -> bool:
        """The database file is the one loaded last time, unchanged on disk."""
        return db_file is not None and db_file == self._db_file and self._files.get(db_file) == files.get(db_file)


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime_ns / 1e9
    except OSError:
        return -1.0


def _watch_list(graph_path: Path, report: Any, database: Path | None) -> tuple[dict[Path, float], Path | None]:
    """Files whose change reloads: the graph and its includes, the database manifest (and its clips'
    folder files named in it), the montages' clip files; with their mtimes, and the database file."""
    paths = {graph_path.resolve()}
    for name in report.sources:
        paths.add(Path(name).resolve())
    base = graph_path.parent
    graph = report.graph
    db_path = database
    if db_path is None and graph is not None and graph.database:
        db_path = base / graph.database
    if db_path is not None:
        paths.add(Path(db_path).resolve())
    if graph is not None:
        for spec in graph.montages.values():
            for seg in spec.segments:
                clip = base / seg.clip
                if clip.suffix and clip.is_file():
                    paths.add(clip.resolve())
    return {p: _mtime(p) for p in paths}, (Path(db_path).resolve() if db_path is not None else None)


def _carry_machine(old: Any, new: Any) -> None:
    """Variables and active states of the old machine into the new one where they still fit."""
    values = {k: v for k, v in old.values.items() if k in new.graph.variables
              and new.graph.variables[k].type == old.graph.variables[k].type and old.graph.variables[k].type != "trigger"}
    state = old.state if old.state in new.graph.index else None
    new.restore(state, values)


__all__ = ["Candidate", "PlaySession"]
