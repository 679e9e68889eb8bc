"""The browser viewer: one self-contained `index.html` per run directory (data embedded, no fetches).

Reads the run directory format (`frames.npz`, `events.jsonl`, `metrics.json`); only `t`,
`joint_names`, `parents` and `global_positions` are required, every other array is optional.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from engine.core.atomic import atomic_write_text
from engine.core.errors import StatematchError

TEMPLATE = Path(__file__).with_name("viewer_template.html")
DATA_MARKER = "__STATEMATCH_DATA__"
REQUIRED_ARRAYS = ("t", "joint_names", "parents", "global_positions")
MAX_EVENTS = 5000
"""Events embedded in the page (the earliest ones); the rest are counted, not shown."""


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _json_safe(value: Any) -> Any:
    """Events and metrics as strict JSON (NaN/inf become None, numpy scalars plain numbers)."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def load_run(run_dir: str | Path) -> dict[str, Any]:
    """The arrays of `run_dir/frames.npz` plus its events and metrics (empty when absent)."""
    run_dir = Path(run_dir)
    frames_path = run_dir / "frames.npz"
    if not frames_path.is_file():
        raise StatematchError(
            f"no frames.npz in {run_dir}", path=run_dir,
            hint="point at a run directory written by `statematch run --out DIR` or `statematch demo`",
        )
    try:
        with np.load(frames_path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (ValueError, OSError) as error:
        raise StatematchError(f"cannot read {frames_path}: {error}", path=frames_path) from None
    missing = [name for name in REQUIRED_ARRAYS if name not in arrays]
    if missing:
        raise StatematchError(
            f"{frames_path} lacks the array(s) {', '.join(missing)}", path=frames_path,
            hint="a run directory needs t, joint_names, parents and global_positions",
        )
    n = arrays["t"].shape[0]
    positions = arrays["global_positions"]
    if positions.ndim != 3 or positions.shape[0] != n or positions.shape[2] != 3:
        raise StatematchError(
            f"{frames_path}: global_positions has shape {positions.shape}, expected ({n}, J, 3)", path=frames_path
        )
    if arrays["joint_names"].shape != (positions.shape[1],) or arrays["parents"].shape != (positions.shape[1],):
        raise StatematchError(
            f"{frames_path}: joint_names {arrays['joint_names'].shape} and parents {arrays['parents'].shape} "
            f"must both have one entry per joint ({positions.shape[1]})", path=frames_path,
        )
    # An optional array written empty means "not recorded" (e.g. `state` of a run without a graph).
    arrays = {k: v for k, v in arrays.items() if k in REQUIRED_ARRAYS or v.size > 0}
    for name, array in arrays.items():
        if name not in ("joint_names", "parents") and array.shape[:1] != (n,):
            raise StatematchError(
                f"{frames_path}: array {name!r} has {array.shape[0] if array.ndim else 0} rows, expected {n} "
                "(one per frame)", path=frames_path,
            )
    events: list[dict] = []
    events_path = run_dir / "events.jsonl"
    if events_path.is_file():
        for number, line in enumerate(events_path.read_text(encoding="utf-8").splitlines(), start=1):
            if line.strip():
                try:
                    event = json.loads(line)
                except json.JSONDecodeError as error:
                    raise StatematchError(f"bad JSON: {error.msg}", path=events_path, line=number, col=error.colno) from None
                if not isinstance(event, dict):
                    raise StatematchError("each line must be a JSON object", path=events_path, line=number)
                events.append(event)
    metrics: dict = {}
    metrics_path = run_dir / "metrics.json"
    if metrics_path.is_file():
        try:
            metrics = json.loads(metrics_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as error:
            raise StatematchError(f"bad JSON: {error.msg}", path=metrics_path, line=error.lineno, col=error.colno) from None
    return {"arrays": arrays, "events": events, "metrics": metrics, "name": run_dir.resolve().name}


def viewer_payload(run: dict[str, Any], title: str | None = None) -> dict[str, Any]:
    """The JSON object the page reads: arrays as base64 little-endian float32/int32/uint8."""
    a = run["arrays"]
    n, joints = a["global_positions"].shape[:2]
    payload: dict[str, Any] = {
        "title": title or run["name"],
        "frames": int(n),
        "joints": int(joints),
        "names": [str(s) for s in a["joint_names"]],
        "parents": [int(p) for p in a["parents"]],
        "t": _b64(a["t"], "<f4"),
        "positions": _b64(a["global_positions"], "<f4"),
    }
    for key in ("root_positions", "sim_positions"):
        if key in a and a[key].shape == (n, 3):
            payload[key] = _b64(a[key], "<f4")
    if "root_yaw" in a and a["root_yaw"].shape == (n,):
        payload["root_yaw"] = _b64(a["root_yaw"], "<f4")
    for key in ("desired_trajectory", "matched_trajectory"):
        if key in a and a[key].ndim == 3 and a[key].shape[2] == 3 and a[key].shape[1] > 0:
            payload[key] = {"samples": int(a[key].shape[1]), "data": _b64(a[key], "<f4")}
    for key in ("db_frame", "range_index"):
        if key in a and a[key].shape == (n,):
            payload[key] = _b64(a[key], "<i4")
    for key in ("searched", "jumped"):
        if key in a and a[key].shape == (n,):
            payload[key] = _b64(a[key].astype(bool), "u1")
    if "state" in a and a["state"].shape == (n,):
        states = [str(s) for s in a["state"]]
        names = sorted({s for s in states if s})
        if names:
            lookup = {s: i for i, s in enumerate(names)}
            payload["state"] = {"names": names, "index": _b64(np.array([lookup.get(s, -1) for s in states]), "<i4")}
    # A search's `request` (its query vector, for answering it again) is not shown: left out of the page.
    events = [{k: v for k, v in e.items() if k != "request"} if e.get("type") == "search" else e for e in run["events"]]
    payload["events"] = _json_safe(events[:MAX_EVENTS])
    payload["events_dropped"] = max(len(events) - MAX_EVENTS, 0)
    payload["metrics"] = _json_safe(run["metrics"])
    return payload


def render_viewer(payload: dict[str, Any]) -> str:
    """The page's HTML with `payload` embedded (any `</` escaped so it cannot close the script tag)."""
    text = json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    template = TEMPLATE.read_text(encoding="utf-8")
    if template.count(DATA_MARKER) != 1:
        raise StatematchError(f"viewer template {TEMPLATE} must hold the data marker exactly once")
    return template.replace(DATA_MARKER, text)


def compare_payload(run: dict[str, Any]) -> dict[str, Any]:
    """A second run shown beside the first: its name, times, joint positions, root path and metrics."""
    a = run["arrays"]
    out: dict[str, Any] = {"title": run["name"], "frames": int(a["t"].shape[0]), "joints": int(a["global_positions"].shape[1]),
                           "parents": [int(p) for p in a["parents"]], "t": _b64(a["t"], "<f4"),
                           "positions": _b64(a["global_positions"], "<f4"), "metrics": _json_safe(run["metrics"])}
    if "root_positions" in a and a["root_positions"].shape == (out["frames"], 3):
        out["root_positions"] = _b64(a["root_positions"], "<f4")
    return out


def rank_searches(run: dict[str, Any], db: Any, top: int = 5) -> int:
    """Fill in the ranked candidates (`best`, `near_misses`) of every search event of `run` that kept its
    request but not its candidates (e.g. a rollout shard), answering it again on `db`; returns how many."""
    from engine.viz.search_info import candidate_fields, request_from_fields

    filled = 0
    for event in run["events"]:
        fields = event.get("request")
        if event.get("type") != "search" or "best" in event or not isinstance(fields, dict):
            continue
        query = fields.get("query")
        if not isinstance(query, list) or len(query) != db.num_features:
            raise StatematchError(f"search at t={event.get('t')} has a {len(query or [])}-value query; the database "
                                  f"has {db.num_features} features", hint="pass the database the run played")
        event.update(candidate_fields(db, request_from_fields(fields), top))
        filled += 1
    return filled


def write_viewer(run_dir: str | Path, out: str | Path | None = None, *, title: str | None = None,
                 compare: str | Path | None = None, database: Any = None) -> Path:
    """Write the viewer page for `run_dir` (default `run_dir/index.html`); returns its path. `compare`:
    a second run directory drawn beside the first (its character to the side, its metrics in a column);
    `database`: the MotionDatabase the run played, to rank the candidates of searches recorded without them."""
    run = load_run(run_dir)
    if database is not None:
        rank_searches(run, database)
    out = Path(out) if out is not None else Path(run_dir) / "index.html"
    payload = viewer_payload(run, title)
    if compare is not None:
        payload["compare"] = compare_payload(load_run(compare))
    atomic_write_text(out, render_viewer(payload))
    return out


LIVE_CSP = "default-src 'none'; connect-src 'self';"


def render_live_page(names: list[str], parents: list[int], *, trajectory_samples: int = 0, title: str = "play",
                     script: str = "", max_frames: int = 1800) -> str:
    """The viewer page in live mode (`statematch play`): no embedded frames; `script` (inline JS, run
    after the viewer) feeds frames through `window.statematchViewer.append`. The page's security policy
    additionally allows connections back to the server that served it (its websocket)."""
    payload = {"title": title, "live": True, "live_max_frames": int(max_frames), "frames": 0,
               "joints": len(names), "names": [str(n) for n in names], "parents": [int(p) for p in parents],
               "trajectory_samples": int(trajectory_samples), "events": [], "events_dropped": 0, "metrics": {}}
    html = render_viewer(payload)
    html = html.replace("default-src 'none';", LIVE_CSP, 1)
    if script:
        html = html.replace("</body>", "<script>\n" + script.replace("</", "<\\/") + "\n</script>\n</body>", 1)
    return html
