"""The process's C heap: glibc's malloc held to HEAP_ARENAS arenas.

glibc gives threads that allocate at the same time arenas of their own, up to eight per core,
and memory freed into an arena mostly stays in the process. A harvest session's threads
(ONNX Runtime's pool, Mesa's, the progress bar's) spread a stop's frames, windows and models
over several arenas: a 25-stop session's resident memory rose 1.17 -> 1.58 GB from its first
quarter to its last and peaked at 1.91 GB; with two arenas it stayed at 0.94-1.23 GB, peaked at
1.26 GB, and ran no slower (bench/README.md). Set as the process starts (the command line, an
evaluation's worker), before the threads that would take arenas."""

from __future__ import annotations

import ctypes

M_ARENA_MAX = -8  # glibc's mallopt parameter (malloc.h)
HEAP_ARENAS = 2


def bound_heap_arenas() -> bool:
    """Whether the C library took the bound (False where it is not glibc's)."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(M_ARENA_MAX, HEAP_ARENAS))
