"""Solve one GR(1) game with omega (BDDs, ``dd``) and print the verdict as JSON.

Run by mcsynth's benchmark inside omega's own virtual environment, one
process per spec, so a peer's crash or time-out cannot disturb mcsynth.
Input: a JSON file (argv[1]) with ``vars`` ({name: "bool" | [lo, hi]}),
``env`` / ``sys`` (variable names), ``env_init``, ``sys_init``,
``env_action``, ``sys_action`` (TLA+ strings as omega reads them) and
``env_justice`` / ``sys_justice`` (lists of TLA+ state predicates).
Semantics: Mealy (the system sees the environment's move), for every
initial env state there exists a sys state (``\\A \\E``), as gr1c.

Timing (``seconds``, CPU seconds of this process, so that other load on
the machine does not count): measured in this process, from reading the game file
to the realizability verdict -- omega's parsing of the TLA+ formulas, the
BDDs it builds from them, and the fixpoint.  Interpreter start-up and
imports are outside it, and so is one warm-up solve of a tiny game first
(whose objects, with the imports', are then frozen out of the garbage
collector's scans)
(omega's parser builds its tables and CUDD its first manager then), as
mcsynth's side of the benchmark warms up on a tiny spec of its own.
``parse_seconds`` is omega's parser alone on the same formulas, timed after
the run, so that a comparison without text parsing can subtract it.
"""

import gc
import json
import sys
import time

# a two-variable game touching the Boolean and the integer paths of omega's parser
_WARM = {
    "vars": {"a": "bool", "n": [0, 3], "b": "bool", "m": [0, 3]},
    "env": ["a", "n"], "sys": ["b", "m"],
    "env_init": "~ a /\\ (n = 0)", "sys_init": "(m = 0)",
    "env_action": "(n' >= 0) /\\ (n' <= 3)",
    "sys_action": "(b' <=> a') /\\ (m' = n') /\\ (m' >= 0) /\\ (m' <= 3)",
    "env_justice": ["a"], "sys_justice": ["b"],
}


def _solve(spec):
    import omega.games.gr1 as gr1
    import omega.symbolic.temporal as trl

    aut = trl.Automaton()
    decl = {k: ("bool" if v == "bool" else tuple(v)) for k, v in spec["vars"].items()}
    aut.declare_variables(**decl)
    aut.varlist.update(env=spec["env"], sys=spec["sys"])
    aut.init["env"] = spec["env_init"]
    aut.init["sys"] = spec["sys_init"]
    aut.action["env"] = spec["env_action"]
    aut.action["sys"] = spec["sys_action"]
    env_j = spec["env_justice"] or ["TRUE"]
    sys_j = spec["sys_justice"] or ["TRUE"]
    # omega's Streett(1) form: (\/ <>[] ~Je) \/ (/\ []<> Js)
    aut.win["<>[]"] = aut.bdds_from(*["~ (" + j + ")" for j in env_j])
    aut.win["[]<>"] = aut.bdds_from(*sys_j)
    aut.qinit = r"\A \E"
    aut.moore = False
    aut.plus_one = False
    t_build = time.process_time()
    z, yij, xijk = gr1.solve_streett_game(aut)
    realizable = bool(gr1.is_realizable(z, aut))
    return aut, z, yij, xijk, realizable, t_build


def _parse_seconds(spec):
    """The time omega's TLA+ parser alone takes on the game's formulas (after the run).

    omega parses each formula inside the BDD construction; parsing the same
    strings again on their own tells how much of ``seconds`` was text parsing.
    """
    import omega.logic.lexyacc as lexyacc
    parser = lexyacc.Parser()
    parser.parse("a /\\ b")
    texts = [spec[k] for k in ("env_init", "sys_init", "env_action", "sys_action")]
    texts += ["~ (" + j + ")" for j in spec["env_justice"]] + list(spec["sys_justice"])
    t0 = time.process_time()
    for t in texts:
        parser.parse(t)
    return time.process_time() - t0


def main() -> None:
    import omega.games.enumeration  # noqa: F401  (imports stay outside the timed span)
    import omega.games.gr1  # noqa: F401
    import omega.symbolic.temporal  # noqa: F401
    _solve(_WARM)
    # objects of the imports and the warm-up are frozen out of the collector's scans
    gc.collect()
    gc.freeze()
    t0 = time.process_time()
    with open(sys.argv[1], encoding="utf-8") as f:
        spec = json.load(f)
    aut, z, yij, xijk, realizable, t_build = _solve(spec)
    t1 = time.process_time()
    out = {"realizable": realizable, "seconds": t1 - t0, "solve_seconds": t1 - t_build,
           "build_seconds": t_build - t0, "parse_seconds": _parse_seconds(spec)}
    if realizable and len(sys.argv) > 2 and sys.argv[2] == "--strategy":
        # the enumerated strategy, as omega builds it, for strategy-size comparisons
        import omega.games.enumeration as enum
        import omega.games.gr1 as gr1
        gr1.make_streett_transducer(z, yij, xijk, aut)
        g = enum.action_to_steps(aut, env="env", sys="impl", qinit=aut.qinit)
        out["strategy_states"] = len(g)
        out["strategy_seconds"] = time.process_time() - t1
    # omega prints remarks on stdout (an unrealizable initial condition): the verdict
    # is the last line
    sys.stdout.write("\n" + json.dumps(out) + "\n")


if __name__ == "__main__":
    # omega's parser recurses once per operand of a long conjunction
    import threading
    sys.setrecursionlimit(1_000_000)
    threading.stack_size(512 * 1024 * 1024)
    t = threading.Thread(target=main)
    t.start()
    t.join()
