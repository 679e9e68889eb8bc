"""Packaged data files: the demo database manifest (procedural clips) and friends."""

from __future__ import annotations

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent


def demo_manifest_path() -> Path:
    """The packaged manifest of the procedural demo database (`generated:` clips with tags)."""
    return DATA_DIR / "demo" / "manifest.yaml"
