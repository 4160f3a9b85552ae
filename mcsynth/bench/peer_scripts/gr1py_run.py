"""Decide realizability of one gr1c ``.spc`` spec with gr1py and print the verdict as JSON.

Run by mcsynth's benchmark inside gr1py's own virtual environment, one
process per spec.  ``seconds`` (CPU seconds) is measured in this process, from reading
the spec file to the verdict (gr1py's parser, its transition system and
its enumerative fixpoint); interpreter start-up, imports and one warm-up
run on a tiny spec are outside it (their objects frozen out of the garbage
collector's scans), as on mcsynth's side of the benchmark.
"""

import gc
import json
import sys
import time

_WARM = """ENV: a;
SYS: b;
ENVINIT: !a;
ENVTRANS:;
ENVGOAL: []<>a;
SYSINIT: !b;
SYSTRANS: [](b' <-> a');
SYSGOAL: []<>b;
"""


def _realizable(text):
    from gr1py.cli import loads
    from gr1py.solve import check_realizable
    tsys, exprtab = loads(text)
    return bool(check_realizable(tsys, exprtab))


def main() -> None:
    import gr1py.cli  # noqa: F401  (imports stay outside the timed span)
    import gr1py.solve  # noqa: F401
    _realizable(_WARM)
    # objects of the imports and the warm-up are frozen out of the collector's scans
    gc.collect()
    gc.freeze()
    t0 = time.process_time()
    with open(sys.argv[1], encoding="utf-8") as f:
        text = f.read()
    realizable = _realizable(text)
    sys.stdout.write("\n" + json.dumps({"realizable": realizable,
                                        "seconds": time.process_time() - t0}) + "\n")


if __name__ == "__main__":
    sys.setrecursionlimit(100_000)
    main()
