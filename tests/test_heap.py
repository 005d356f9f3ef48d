"""The C heap's arena bound (clasp_cli/heap.py): threads that allocate at once share
HEAP_ARENAS arenas instead of taking one each."""

import subprocess
import sys

import pytest

from clasp_cli.heap import HEAP_ARENAS

THREADS = """
import ctypes, sys, threading
if sys.argv[1] == "bound":
    from clasp_cli.heap import bound_heap_arenas
    assert bound_heap_arenas()
together = threading.Barrier(6)
def work():
    kept = [bytes(2000 + k) for k in range(200)]  # above pymalloc's 512 bytes: glibc's malloc
    together.wait()  # alive at once, so that no thread's arena is free for another
threads = [threading.Thread(target=work) for _ in range(6)]
for t in threads: t.start()
for t in threads: t.join()
ctypes.CDLL(None).malloc_stats()  # glibc: one "Arena N:" block each
"""


def arenas(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", THREADS, mode], capture_output=True, text=True, check=True)
    return sum(line.startswith("Arena ") for line in out.stderr.splitlines())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_six_threads_share_the_bounded_arenas():
    assert arenas("free") > HEAP_ARENAS  # unbounded, the six threads took arenas of their own
    assert arenas("bound") == HEAP_ARENAS
