"""The ``mecanav bench`` contract: metrics with units and targets, one JSON object out.

A benchmark is a function ``run(progress) -> dict[str, Metric]`` in a service's
``bench.py``; ``progress`` takes one line of text for stderr. The CLI adds the
machine and version and prints the JSON (see ``docs/benchmarks.md``).
"""

from __future__ import annotations

import platform
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import msgspec

Progress = Callable[[str], None]


class Metric(msgspec.Struct, frozen=True, kw_only=True):
    """One measured figure; ``target`` is the issue's, ``value`` this run's."""

    value: float
    unit: str
    target: float | None = None
    better: Literal["lower", "higher"] | None = None


class Report(msgspec.Struct, frozen=True, kw_only=True):
    bench: str
    machine: str
    mecanav: str
    metrics: dict[str, Metric]


def machine() -> str:
    """A short description of this machine: CPU model and core count."""
    import os

    model = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def version() -> str:
    """``git describe`` of the source tree, or the package version outside git."""
    from mecanav import __version__

    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.TimeoutExpired):
        return __version__
    return out.stdout.strip() or __version__


def report(bench: str, metrics: dict[str, Metric]) -> bytes:
    """Encode one benchmark's result as the JSON object ``mecanav bench`` prints."""
    return msgspec.json.encode(
        Report(bench=bench, machine=machine(), mecanav=version(), metrics=metrics)
    )
