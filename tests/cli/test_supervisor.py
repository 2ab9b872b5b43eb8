"""``mecanav up``'s supervisor: restarts a crashed child with back-off, stops all."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

import pytest

from tests.conftest import REPO, wait_until

pytestmark = pytest.mark.slow

SCRIPT = """
import sys, time
from mecanav.tools.supervisor import Child, supervise
crash = "print('boom'); raise SystemExit(3)"
sleep = "import time; print('up', flush=True); time.sleep(60)"
crasher = Child("crasher", [sys.executable, "-c", crash])
sleeper = Child("sleeper", [sys.executable, "-c", sleep])
sys.exit(supervise([crasher, sleeper]))
"""


def test_a_crashed_child_is_restarted_and_ctrl_c_stops_everything():
    up = subprocess.Popen(
        [sys.executable, "-c", SCRIPT],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Crash at 0 s, restart at 1 s, crash, restart at 3 s: wait for the
    # second restart's line, then the child it starts.
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(up.stderr), daemon=True)
    reader.start()
    wait_until(
        "the second restart",
        lambda: any("restarting in 2 s (restart 2)" in line for line in lines),
        timeout_s=15.0,
    )
    up.send_signal(signal.SIGINT)
    up.wait(timeout=15)
    out = up.stdout.read()  # a few lines: the pipe never filled
    reader.join(5)
    err = "".join(lines)
    assert up.returncode == 0, err
    assert out.count("[crasher] boom") >= 2
    assert "[sleeper] up" in out
    assert "restarting in 1 s (restart 1)" in err
    assert "restarting in 2 s (restart 2)" in err
    # The sleeper was stopped, not left behind.
    assert "sleeper did not stop" not in err
