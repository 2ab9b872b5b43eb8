"""Process memory: glibc malloc's heaps per process, and handing freed pages back."""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import threading

log = logging.getLogger(__name__)

# mallopt's parameter number for the arena limit (glibc's malloc.h).
_M_ARENA_MAX = -8


def _libc() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(ctypes.util.find_library("c"))
    except (OSError, TypeError):
        return None


def limit_malloc_arenas(arenas: int) -> bool:
    """Let glibc's malloc keep at most ``arenas`` heaps (0: leave its default).

    glibc gives threads up to eight heaps per core; a service's Zenoh and
    worker threads each fill one with short-lived arrays, freed but too
    fragmented to return, and resident memory creeps up for hours. Returns
    False where the C library is not glibc (nothing to limit).
    """
    if arenas <= 0:
        return False
    mallopt = getattr(_libc(), "mallopt", None)
    if mallopt is None:
        log.debug("no glibc mallopt here: malloc arenas left as they are")
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_ARENA_MAX, arenas))


def trim_malloc_every(period_s: float, stop: threading.Event) -> bool:
    """Hand freed heap pages back to the system every ``period_s`` until ``stop``.

    glibc returns a heap's memory only from its top: a planning cycle's
    arrays, freed, leave tens of megabytes resident below whatever was
    allocated after them (a soak's planner: 16-17 MB in use, 2-52 MB freed
    but held, the resident size swinging with it). ``malloc_trim`` releases
    the free pages inside the heap too, a few milliseconds' walk. Returns
    False (nothing started) for ``period_s`` 0 or a C library without it.
    """
    trim = getattr(_libc(), "malloc_trim", None)
    if period_s <= 0 or trim is None:
        return False
    trim.argtypes = (ctypes.c_size_t,)

    def run() -> None:
        while not stop.wait(period_s):
            trim(0)

    threading.Thread(target=run, name="malloc-trim", daemon=True).start()
    return True
