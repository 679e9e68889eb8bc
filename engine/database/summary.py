"""A human summary of a database: clips, frames, minutes, tags with coverage, clusters, bytes."""

from __future__ import annotations

from typing import Any

from engine.database.model import MotionDatabase
from engine.database.store import ARRAYS


def in_memory_bytes(db: MotionDatabase) -> int:
    """Bytes of the per-frame arrays as stored (float32 poses and features, bits, masks)."""
    return int(sum(getattr(db, name).nbytes for name in ARRAYS))


def summarise(db: MotionDatabase, *, file_bytes: int | None = None, clusters: bool = True) -> dict[str, Any]:
    """The summary as plain data (what `statematch build` and `inspect` print, and `--json` writes)."""
    frames = db.num_frames
    tags = []
    for name in db.tag_names:
        count = int(db.frame_mask(name).sum())
        tags.append({"name": name, "frames": count, "coverage": count / frames if frames else 0.0})
    out: dict[str, Any] = {
        "name": db.header.get("name", ""),
        "clips": int(db.header.get("num_sources", db.num_ranges)),
        "ranges": db.num_ranges,
        "frames": frames,
        "fps": db.fps,
        "minutes": frames / db.fps / 60.0,
        "joints": db.skeleton.num_joints,
        "features": db.num_features,
        "channels": [{"name": c.name, "columns": c.size, "weight": c.weight} for c in db.feature_layout.channels],
        "tags": tags,
        "excluded": int(db.excluded.sum()),
        "block_transition_in": int(db.block_transition_in.sum()),
        "bytes": file_bytes if file_bytes is not None else in_memory_bytes(db),
    }
    if clusters:
        out["clusters"] = db.clusters(None).num_clusters
    return out


def render_summary(summary: dict[str, Any]) -> str:
    """The summary as aligned text."""
    lines = [
        f"database {summary['name'] or '(unnamed)'}: {summary['clips']} clips in {summary['ranges']} ranges, "
        f"{summary['frames']} frames at {summary['fps']:g} fps ({summary['minutes']:.2f} min), "
        f"{summary['joints']} joints",
        f"features: {summary['features']} columns = "
        + ", ".join(f"{c['name']}[{c['columns']}]x{c['weight']:g}" for c in summary["channels"]),
    ]
    if "clusters" in summary:
        lines.append(f"clusters: {summary['clusters']} (all frames)")
    lines.append(f"marks: {summary['excluded']} excluded, {summary['block_transition_in']} block_transition_in")
    lines.append(f"bytes: {summary['bytes']} ({summary['bytes'] / max(summary['frames'], 1):.0f} per frame)")
    lines.append(f"tags ({len(summary['tags'])}):")
    width = max((len(t["name"]) for t in summary["tags"]), default=0)
    for t in summary["tags"]:
        lines.append(f"  {t['name']:<{width}}  {t['frames']:>8} frames  {100.0 * t['coverage']:6.1f} %")
    return "\n".join(lines) + "\n"
