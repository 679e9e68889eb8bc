"""Runs a batch of hostile-input cases in this process, under a memory cap, one time limit per case.

    python hostile_worker.py BATCH.json RESULTS.jsonl

Every case gets a fresh folder `<work>/<id>/root` (its working directory, where its files are written)
beside `<work>/<id>/outside` (a secret file and nothing else: no case may read it into an answer or write
there). One JSON line per case is appended to RESULTS (flushed) as it finishes, after a `start` line, so
the driver can tell which case was running when the process died or hung.

Outcomes: `error` (a StatematchError, a located diagnostic, or CLI exit 1/2 with a one-line message),
`ok` (success), `traceback` (any other exception, or a traceback on stderr), `hang` (over the time
limit), `memory` (MemoryError under the cap), `wrong` (success where an error was due, a secret leaked,
non-finite output), `escape` (a file written outside the case's root and the cache).
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import math
import os
import resource
import shutil
import signal
import sys
import traceback
from pathlib import Path
from typing import Any

MEMORY_CAP = 1 << 30
TIME_LIMIT_S = 10.0
SECRET = "SECRET_7f3a_DO_NOT_SHOW"


class CaseTimeout(BaseException):
    """Raised by the alarm; a BaseException so `except Exception` in the code under test cannot eat it."""


_ARMED = False


def _alarm(signum: int, frame: Any) -> None:
    if _ARMED:
        raise CaseTimeout()


def _subst(text: str, env: dict[str, str]) -> str:
    for key, value in env.items():
        text = text.replace("{" + key + "}", value)
    return text


def _write_files(root: Path, files: dict[str, Any], env: dict[str, str]) -> None:
    for rel, spec in files.items():
        path = root / _subst(rel, env)
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(spec, str):
            path.write_text(_subst(spec, env), encoding="utf-8")
        elif "b64" in spec:
            path.write_bytes(base64.b64decode(spec["b64"]))
        elif "repeat" in spec:  # big generated text: head + body * n + tail
            with path.open("w", encoding="utf-8") as f:
                f.write(_subst(spec.get("head", ""), env))
                body = _subst(spec["repeat"], env)
                for _ in range(spec["n"]):
                    f.write(body)
                f.write(_subst(spec.get("tail", ""), env))
        elif "symlink" in spec:
            os.symlink(_subst(spec["symlink"], env), path)
        elif "fifo" in spec:
            os.mkfifo(path)
        elif "mkdir" in spec:
            path.mkdir(parents=True, exist_ok=True)
        elif "npz" in spec:
            import hostile_npz

            hostile_npz.write(path, spec["npz"], Path(env["SHARED"]))
        else:
            raise ValueError(f"unknown file spec {spec!r}")


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")} if folder.exists() else set()


def _first_nonfinite(obj: Any, names: tuple[str, ...]) -> str | None:
    """The first of `names` whose array on `obj` holds a NaN or an infinity (a missing one counts as fine)."""
    import numpy as np

    for name in names:
        value = getattr(obj, name, None)
        if value is not None and not np.all(np.isfinite(value)):
            return name
    return None


def _finite_output(out: Any) -> bool:
    return _first_nonfinite(out, ("local_rotations", "local_positions", "global_positions", "root_position")) is None


def _db(env: dict[str, str]) -> Any:
    global _DB
    if _DB is None:
        from engine.database.model import MotionDatabase

        _DB = MotionDatabase.load(Path(env["SHARED"]) / "base.npz")
    return _DB


_DB = None


def _api(case: dict[str, Any], root: Path, env: dict[str, str]) -> tuple[str, str]:
    """Run one API case; (outcome, detail). Errors raised here are classified by the caller."""
    kind = case["api"]
    arg = {k: (_subst(v, env) if isinstance(v, str) else v) for k, v in case.get("args", {}).items()}
    if kind == "validate_graph":
        from engine.core.diagnostics import has_errors, render
        from engine.graph.validate import validate_graph

        report = validate_graph(root / arg["path"], database=_db(env) if arg.get("db") else None)
        text = render(report.diagnostics, "text", report.sources) + render(report.diagnostics, "json", report.sources)
        return ("error" if has_errors(report.diagnostics) else "ok"), text
    if kind == "engine_load":
        from engine.runtime.engine import Engine

        extra = {"include_root": root / arg["include_root"]} if "include_root" in arg else {}
        if arg.get("db", True):
            extra["database"] = _db(env)
        engine = Engine.load(root / arg["path"], **extra)
        character = engine.spawn()
        for _ in range(int(arg.get("frames", 0))):
            out = character.update(1 / 30, arg.get("inputs") or {})
            if not _finite_output(out):
                return "wrong", "non-finite pose"
        return "ok", ""
    if kind == "load_manifest":
        from engine.database.manifest import load_manifest

        load_manifest(root / arg["path"])
        return "ok", ""
    if kind == "build":
        from engine.database.build import build_database

        db = build_database(root / arg["path"])
        bad = _first_nonfinite(db, ("features", "local_rotations", "local_positions", "cost_bias", "feature_scale"))
        if bad is not None:
            return "wrong", f"non-finite {bad} in the built database"
        if arg.get("playable") and not (~db.excluded).any():
            return "wrong", "every frame excluded"
        return "ok", ""
    if kind == "bvh":
        import numpy as np

        from engine.motion.bvh_read import load_bvh

        clip = load_bvh(root / arg["path"], **arg.get("kw", {}))
        if not (np.all(np.isfinite(clip.local_rotations)) and np.all(np.isfinite(clip.local_positions))):
            return "wrong", "non-finite values in the clip"
        return "ok", ""
    if kind == "store":
        import numpy as np

        from engine.database.model import MotionDatabase

        db = MotionDatabase.load(root / arg["path"])
        if not (math.isfinite(db.fps) and db.fps > 0):
            return "wrong", f"fps {db.fps}"
        bad = _first_nonfinite(db, ("features", "local_rotations", "local_positions", "feature_scale"))
        if bad is not None:
            return "wrong", f"non-finite {bad}"
        if db.ranges.size and (db.ranges.min() < 0 or db.ranges.max() > db.num_frames
                               or np.any(db.ranges[:, 0] >= db.ranges[:, 1])):
            return "wrong", "ranges out of bounds"
        from engine.runtime.character import Character

        character = Character(db)
        for _ in range(3):
            character.update(1 / 30, {"stick": (0.0, 1.0)})
        return "ok", ""
    if kind == "update":
        from engine.runtime.character import Character

        character = Character(_db(env))
        for dt, inputs in arg["steps"]:
            out = character.update(dt, inputs)
            if not _finite_output(out):
                return "wrong", "non-finite pose"
        return "ok", ""
    if kind == "scenario":
        from engine.eval.scenario import load_scenario

        load_scenario(root / arg["path"])
        return "ok", ""
    if kind == "run_scenario":
        from engine.eval.runner import run_graph

        run_graph(root / arg["graph"], root / arg["path"], database=_db(env))
        return "ok", ""
    raise ValueError(f"unknown api {kind!r}")


def _cli(case: dict[str, Any], env: dict[str, str]) -> tuple[str, str, int]:
    from engine.cli.main import main

    argv = [_subst(a, env) for a in case["argv"]]
    out, err = io.StringIO(), io.StringIO()
    rc = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = int(main(argv) or 0)
        except SystemExit as exit_:
            rc = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 2)
    return out.getvalue(), err.getvalue(), rc


def run_case(case: dict[str, Any], work: Path, shared: Path) -> dict[str, Any]:
    base = work / case["id"]
    root, outside, cache = base / "root", base / "outside", base / "cache"
    root.mkdir(parents=True)
    outside.mkdir()
    cache.mkdir()
    (outside / "secret.yaml").write_text(f"{SECRET}: 1\nname: {SECRET}\n", encoding="utf-8")
    env = {"ROOT": str(root), "OUTSIDE": str(outside), "SHARED": str(shared), "CACHE": str(cache)}
    os.environ["STATEMATCH_CACHE"] = str(case.get("cache") and _subst(case["cache"], env) or cache)
    _write_files(root, case.get("files", {}), env)
    before = {p for p in _snapshot(base) if not p.startswith(("root", "cache"))}
    expect = case.get("expect", "any")
    os.chdir(root)
    detail, text = "", ""
    global _ARMED
    _ARMED = True
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT_S)
    try:
        if case["kind"] == "cli":
            stdout, stderr, rc = _cli(case, env)
            text = stdout + stderr
            if "Traceback (most recent call last)" in stderr:
                outcome, detail = "traceback", stderr[-800:]
            elif rc == 0:
                outcome = "ok"
            elif rc in (1, 2):
                outcome = "error"
                detail = stderr.strip().splitlines()[-1][:300] if stderr.strip() else stdout.strip()[-300:]
                if not stderr.strip() and not stdout.strip():
                    outcome, detail = "wrong", f"exit {rc} with no message"
            else:
                outcome, detail = "traceback", f"exit status {rc}: {stderr[-300:]}"
        else:
            outcome, text = _api(case, root, env)
            detail = text[:300] if outcome != "ok" else ""
    except CaseTimeout:
        outcome, detail = "hang", f"over {TIME_LIMIT_S:.0f} s"
    except MemoryError:
        outcome, detail = "memory", "MemoryError under the 1 GB cap"
    except RecursionError:
        outcome, detail = "traceback", "RecursionError"
    except Exception as exc:  # noqa: BLE001 - classification is the point
        from engine.core.errors import StatematchError

        if isinstance(exc, StatematchError):
            outcome, text = "error", str(exc)
            detail = text[:300]
        else:
            outcome = "traceback"
            detail = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))[-1200:]
    finally:
        _ARMED = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        os.chdir(work)
    if SECRET in text:
        outcome, detail = "wrong", "the refused file's bytes were shown"
    elif outcome == "ok" and expect == "error":
        outcome, detail = "wrong", "succeeded where an error was due"
    elif outcome == "error" and expect == "ok":
        outcome = "wrong"
        detail = "refused where success was right: " + detail
    after = {p for p in _snapshot(base) if not p.startswith(("root", "cache"))}
    if after - before:
        outcome, detail = "escape", f"wrote {sorted(after - before)[:3]}"
    if outcome in ("ok", "error"):  # a clean case's inputs go (some are 0.6-1.2 GB); a failing one's stay to inspect
        shutil.rmtree(base, ignore_errors=True)
    return {"id": case["id"], "family": case["family"], "outcome": outcome, "detail": detail}


def warm(shared: Path) -> None:
    """Import and run the engine once outside any case's time limit (module imports, compiled kernels
    loaded from numba's cache), so a case's 10 s measure the case."""
    from engine.cli.main import build_parser
    from engine.database.model import MotionDatabase
    from engine.runtime.character import Character

    build_parser()
    db = MotionDatabase.load(shared / "base.npz")
    character = Character(db)
    for _ in range(3):
        character.update(1 / 30, {"stick": (0.0, 1.0)})
    global _DB
    _DB = db
    import engine.eval.runner  # noqa: F401
    import engine.graph.validate  # noqa: F401
    import engine.montage.player  # noqa: F401


def main(batch_path: str, results_path: str) -> int:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))
    signal.signal(signal.SIGALRM, _alarm)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    batch = json.loads(Path(batch_path).read_text(encoding="utf-8"))
    work, shared = Path(batch["work"]), Path(batch["shared"])
    warm(shared)
    with open(results_path, "a", encoding="utf-8") as results:
        for case in batch["cases"]:
            results.write(json.dumps({"start": case["id"]}) + "\n")
            results.flush()
            result = run_case(case, work, shared)
            results.write(json.dumps(result) + "\n")
            results.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1], sys.argv[2]))
