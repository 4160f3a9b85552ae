"""Solve one GR(1) game with omega (BDDs, ``dd``) and print the verdict as JSON.

Run by mcsynth's benchmark inside omega's own virtual environment, one
process per spec, so a peer's crash or time-out cannot disturb mcsynth.
Input: a JSON file (argv[1]) with ``vars`` ({name: "bool" | [lo, hi]}),
``env`` / ``sys`` (variable names), ``env_init``, ``sys_init``,
``env_action``, ``sys_action`` (TLA+ strings as omega reads them) and
``env_justice`` / ``sys_justice`` (lists of TLA+ state predicates).
Semantics: Mealy (the system sees the environment's move), for every
initial env state there exists a sys state (``\\A \\E``), as gr1c.
"""

import json
import sys
import time


def main() -> None:
    with open(sys.argv[1], encoding="utf-8") as f:
        spec = json.load(f)
    t0 = time.perf_counter()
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
    t_build = time.perf_counter()
    z, yij, xijk = gr1.solve_streett_game(aut)
    realizable = bool(gr1.is_realizable(z, aut))
    t1 = time.perf_counter()
    out = {"realizable": realizable, "seconds": t1 - t0, "solve_seconds": t1 - t_build}
    if realizable and len(sys.argv) > 2 and sys.argv[2] == "--strategy":
        # the enumerated strategy, as omega builds it, for strategy-size comparisons
        import omega.games.enumeration as enum
        gr1.make_streett_transducer(z, yij, xijk, aut)
        g = enum.action_to_steps(aut, env="env", sys="impl", qinit=aut.qinit)
        out["strategy_states"] = len(g)
        out["seconds"] = time.perf_counter() - t0
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    # omega's parser recurses once per operand of a long conjunction
    import threading
    sys.setrecursionlimit(1_000_000)
    threading.stack_size(512 * 1024 * 1024)
    t = threading.Thread(target=main)
    t.start()
    t.join()
