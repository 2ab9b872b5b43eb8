"""Process memory: how many heaps glibc's malloc may grow for a process's threads."""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

log = logging.getLogger(__name__)

# mallopt's parameter number for the arena limit (glibc's malloc.h).
_M_ARENA_MAX = -8


def limit_malloc_arenas(arenas: int) -> bool:
    """Let glibc's malloc keep at most ``arenas`` heaps (0: leave its default).

    glibc gives threads up to eight heaps per core; a service's Zenoh and
    worker threads each fill one with short-lived arrays, freed but too
    fragmented to return, and resident memory creeps up for hours. Returns
    False where the C library is not glibc (nothing to limit).
    """
    if arenas <= 0:
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, TypeError, AttributeError):
        log.debug("no glibc mallopt here: malloc arenas left as they are")
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    return bool(mallopt(_M_ARENA_MAX, arenas))
