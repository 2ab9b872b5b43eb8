"""Where the project's shared reference data lives: ``shared/<name>`` beside
the checkout (real lidar logs, real ROS maps), read in place, never copied."""

from __future__ import annotations

from pathlib import Path


def find_shared(name: str, start: str | Path | None = None) -> Path:
    """``shared/<name>`` of the nearest ancestor of ``start`` (default this
    file) that has one. The returned path may not exist."""
    here = Path(start or __file__).resolve()
    for parent in here.parents:
        candidate = parent / "shared" / name
        if candidate.is_dir():
            return candidate
    return Path(__file__).resolve().parents[2] / "shared" / name
