"""mecanav.runtime.memory: the malloc arena limit takes effect for later threads."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO

# Eight threads allocate at once; then glibc's malloc_info lists its heaps.
PROGRAM = """
import ctypes, ctypes.util, sys, tempfile, threading
from mecanav.runtime.memory import limit_malloc_arenas
limited = limit_malloc_arenas(int(sys.argv[1]))
barrier = threading.Barrier(8)
def work():
    barrier.wait()
    blocks = [bytearray(4096) for _ in range(2000)]
    barrier.wait()
threads = [threading.Thread(target=work) for _ in range(8)]
for t in threads: t.start()
for t in threads: t.join()
libc = ctypes.CDLL(ctypes.util.find_library("c"))
libc.fopen.restype = ctypes.c_void_p
libc.malloc_info.argtypes = (ctypes.c_int, ctypes.c_void_p)
libc.fclose.argtypes = (ctypes.c_void_p,)
with tempfile.NamedTemporaryFile(suffix=".xml") as out:
    f = libc.fopen(out.name.encode(), b"w")
    libc.malloc_info(0, f)
    libc.fclose(f)
    print(limited, open(out.name).read().count("<heap nr="))
"""


def run_program(program: str, *arguments: object) -> list[str]:
    """``program`` in a fresh interpreter (malloc set up from scratch): its words."""
    done = subprocess.run(
        [sys.executable, "-c", program, *map(str, arguments)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def heaps(arenas: int) -> tuple[str, int]:
    limited, count = run_program(PROGRAM, arenas)
    return limited, int(count)


def test_threads_share_at_most_the_arenas_allowed():
    limited, count = heaps(0)
    if count <= 2:
        pytest.skip(f"this C library made {count} heaps for 8 threads anyway")
    assert limited == "False"  # 0 leaves the default
    limited, count = heaps(2)
    assert limited == "True" and count <= 2


# 64 MB in 4 KiB blocks, one more block on top, all but that one freed; the
# resident size is read before, and after the trimming thread has handed back
# argv[2] MB (at most 10 s). With no trimmer, after a deliberate 0.5 s in
# which nothing may hand them back.
TRIM_PROGRAM = """
import sys, threading, time
from mecanav.runtime.memory import trim_malloc_every
def rss_mb():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
blocks = [bytearray(4096) for _ in range(16_000)]
pin = bytearray(4096)
del blocks
held = rss_mb()
stop = threading.Event()
started = trim_malloc_every(float(sys.argv[1]), stop)
deadline = time.monotonic() + (10.0 if started else 0.5)
while held - rss_mb() < float(sys.argv[2]) and time.monotonic() < deadline:
    time.sleep(0.01)  # the poll interval
stop.set()
print(started, held - rss_mb())
"""


WANTED_MB = 40


def released_mb(period_s: float) -> tuple[str, float]:
    started, released = run_program(TRIM_PROGRAM, period_s, WANTED_MB)
    return started, float(released)


def test_trimming_hands_back_freed_pages_below_the_heaps_top():
    started, released = released_mb(0)
    assert started == "False" and released < 5  # held without it
    started, released = released_mb(0.05)
    if started == "False":
        pytest.skip("this C library has no malloc_trim")
    assert released >= WANTED_MB, f"only {released:.1f} MB handed back in 10 s"
