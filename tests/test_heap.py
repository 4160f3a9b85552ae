"""The allocator setting of the mcsynth command: freed arrays are reused without page faults."""

from __future__ import annotations

import subprocess
import sys

import pytest

_PROBE = """
import resource, sys
import numpy as np
if sys.argv[1] == "tuned":
    from mcsynth.heap import keep_freed_memory
    assert keep_freed_memory()
def cycle():
    # arrays of growing and shrinking sizes, as a fixpoint's iterations make them
    held = []
    for mib in (4, 12, 20, 28, 8, 24):
        a = np.empty(mib << 20, dtype=np.uint8)
        a.fill(1)
        held.append(a)
    held.clear()
cycle()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    cycle()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], check=True,
                         capture_output=True, text=True).stdout
    return int(out.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_arrays_are_reused_without_faulting_them_in_again() -> None:
    plain, tuned = _faults("plain"), _faults("tuned")
    # 20 cycles of 96 MiB: glibc's own settings fault thousands of pages in again per cycle
    assert plain > 20 * 1000
    assert tuned < plain / 10
