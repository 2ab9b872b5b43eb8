"""Running ``mecanav`` as a user types it: a real child process, bounded in time."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO


def mecanav(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mecanav", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
