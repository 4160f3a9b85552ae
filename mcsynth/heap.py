"""The C allocator's settings for large array work: keep freed memory for reuse.

glibc serves allocations above a threshold (128 KiB, raised dynamically
up to 32 MiB) with ``mmap`` and returns them with ``munmap`` when freed,
and it trims the heap top beyond 128 KiB.  The engines and the verifier
allocate and free arrays of tens of megabytes thousands of times, so each
one is faulted in page by page again: on the 20x20 flow that was 5.5 s of
system time out of 28 s.  :func:`keep_freed_memory` fixes the threshold at
32 MiB and lets the heap keep up to 4 GiB of freed memory (with 256 MiB
of top padding), as ``MALLOC_MMAP_THRESHOLD_`` and friends would
(mallopt(3)); the process's peak memory is what it was, it is just not
returned to the system between arrays.

Called once by the ``mcsynth`` command, not on import: a library caller
keeps its own allocator settings.  Elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ["keep_freed_memory"]

# mallopt(3) parameters of glibc's <malloc.h>
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3


def keep_freed_memory(mmap_threshold: int = 32 << 20, trim_threshold: int = 4 << 30,
                      top_pad: int = 256 << 20) -> bool:
    """Set the allocator as the module docstring says; False where that is not glibc."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        # the C library is loaded already: its symbols are the process's (find_library
        # would start ldconfig, a process per command)
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    # mallopt's value is an int: the 4 GiB trim threshold saturates at its maximum
    cap = (1 << 31) - 1
    ok = all(mallopt(p, min(v, cap)) == 1 for p, v in (
        (_M_MMAP_THRESHOLD, mmap_threshold), (_M_TRIM_THRESHOLD, trim_threshold),
        (_M_TOP_PAD, top_pad)))
    return ok
