"""``mcsynth bench certify``: every strategy mcsynth writes, re-verified by SPIN.

Two sets, each run through the command line as a user would:

* **The gr1c corpus.**  For every spec of ``corpus/gr1c/VERDICTS.tsv`` whose
  expected verdict is *realizable*: ``mcsynth synth SPEC --engine explicit``
  (a spec the explicit engine does not finish within the per-spec time-out
  is skipped, with the reason, and listed), then ``mcsynth verify SPEC
  STRATEGY.json --with spin``, which reports mcsynth's own verdict and
  SPIN's.
* **The robot machines of every Table 1 row.**  ``mcsynth flow SCENARIO
  --certify spin`` (the robust contracts, the flow's default); SPIN's
  verdict per robot is read from ``validation.json`` (and checked to be in
  ``validation.md``), mcsynth's from ``mcsynth verify C_R.mcs robot.json``.

Then one transition of the strategy (on a row: of its first robot's
machine) is broken by :func:`break_machine`, and ``verify --with spin`` must
refuse the broken copy: that is the proof that the Promela export is not
vacuous.  A disagreement -- SPIN refuses a strategy mcsynth accepts, or
accepts a broken one -- is listed, and the command exits 3.
"""

from __future__ import annotations

import itertools
import json
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mcsynth.bench.harness import (
    machine_info, markdown_table, provenance_header, write_atomic, write_csv,
)
from mcsynth.bench.strategy_sizes import corpus_specs
from mcsynth.engines.base import InitSemantics
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["CertifyOptions", "Broken", "break_machine", "bench_certify", "write_results",
           "corpus_files",
           "table1_scenarios", "COLUMNS"]

_ROOT = Path(__file__).resolve().parents[2]
_CORPUS = _ROOT.parent / "shared" / "corpus"
_SCENARIOS = _ROOT / "encodings" / "scenarios"
# candidate output changes tried before falling back to a dropped transition
_OUTPUT_BUDGET = 400

COLUMNS = [("name", "spec / row"), ("states", "states"), ("spin", "SPIN verdict"),
           ("mcsynth", "mcsynth verdict"), ("broken", "broken-strategy verdict (SPIN)"),
           ("spin_seconds", "SPIN seconds"), ("total_seconds", "total seconds")]
_CSV_EXTRA = ["set", "spin_states", "broken_mcsynth", "broken_spin_seconds", "mutation",
              "agree", "note"]
_ROBOT_COLUMNS = [("row", "row"), ("robot", "robot"), ("contract", "contract"),
                  ("states", "states"), ("spin", "SPIN verdict"), ("spin_states", "SPIN states"),
                  ("mcsynth", "mcsynth verdict"), ("spin_seconds", "SPIN seconds")]


@dataclass(frozen=True)
class CertifyOptions:
    """What to run: ``specs`` (corpus file names) and ``rows`` (scenario stems), ``None`` all.

    ``timeout`` bounds each explicit synthesis, ``spin_timeout`` each SPIN
    check, ``flow_timeout`` each Table 1 row (flow and certification);
    ``jobs`` items run at once (each is its own processes).
    """

    out: Path = Path("results")
    corpus: Path = _CORPUS
    scenarios: Path = _SCENARIOS
    specs: tuple[str, ...] | None = None
    rows: tuple[str, ...] | None = None
    timeout: float = 60.0
    spin_timeout: float = 900.0
    flow_timeout: float = 900.0
    jobs: int = 1


def corpus_files(corpus: Path = _CORPUS) -> list[Path]:
    """The corpus's gr1c specs whose expected verdict is realizable (VERDICTS.tsv order)."""
    return [Path(loader[len("file:"):]) for _, loader in corpus_specs(corpus)
            if loader.startswith("file:")]


def table1_scenarios(folder: Path = _SCENARIOS) -> list[Path]:
    """``table1_*.toml`` of ``folder``, smallest row first (cells, robots, targets)."""
    def key(p: Path) -> tuple[int, ...]:
        return tuple(int(x) for x in p.stem.split("_")[1:])
    return sorted(folder.glob("table1_*.toml"), key=key)


# ---------------------------------------------------------------------------
# the deliberate break


@dataclass(frozen=True)
class Broken:
    """A broken copy of a machine: ``what`` was changed, after ``passed`` candidates
    that still satisfied the spec (each one also broke one transition)."""

    mealy: Mealy
    what: str
    passed: int


def _rebuild(m: Mealy, state: np.ndarray, mode: np.ndarray, succ: list[list[int]]) -> Mealy:
    ptr = np.zeros(len(succ) + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(s) for s in succ])
    to = np.array([j for s in succ for j in s], dtype=np.int64)
    return Mealy(m.inputs, m.outputs, state, mode, m.initial, ptr, to, None, dict(m.meta))


def _valuation(m: Mealy, cols: range, row: Any) -> str:
    variables = m.variables
    return ", ".join(f"{variables[c].name}={variables[c].domain.decode(int(row[c - cols.start]))}"
                     for c in cols)


def break_machine(m: Mealy, spec: GR1Spec,
                  init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT) -> Broken | None:
    """``m`` with one transition changed so that mcsynth's checker refuses it, or None.

    The candidates, in a fixed order, and the first one
    :func:`~mcsynth.strategy.verify.verify` refuses is returned:

    1. *another output*: for node u = 0, 1, ..., its transitions in stored
       order, and each output valuation other than the target's (in the
       order of the domains' codes), the transition goes to a new node, a
       copy of its target (same inputs, same successors) answering those
       outputs; up to :data:`_OUTPUT_BUDGET` candidates;
    2. *a dropped successor*: the same order, the transition removed, so
       that the move it answered is left without an answer.

    A permissive spec (no guarantee an output can break) is broken by (2).
    """
    from mcsynth.strategy.verify import verify
    k = len(m.inputs)
    width = len(m.variables)
    succ = [[int(j) for j in m.successors(u)] for u in range(m.n_nodes)]
    grids = [list(v.domain.codes()) for v in m.outputs]
    passed = 0
    for u in range(m.n_nodes):
        for pos, j in enumerate(succ[u]):
            have = [int(x) for x in m.state[j, k:]]
            for outs in itertools.product(*grids):
                if list(outs) == have:
                    continue
                if passed >= _OUTPUT_BUDGET:
                    break
                row = m.state[j].copy()
                row[k:] = outs
                s2 = [list(s) for s in succ] + [list(succ[j])]
                s2[u][pos] = m.n_nodes
                bad = _rebuild(m, np.vstack([m.state, row[None]]),
                               np.append(m.mode, m.mode[j]), s2)
                if not verify(bad, spec, init).ok:
                    what = (f"node {u}, move to node {j} ({_valuation(m, range(k), m.state[j, :k])})"
                            f": outputs {_valuation(m, range(k, width), have)} -> "
                            f"{_valuation(m, range(k, width), outs)}")
                    return Broken(bad, what, passed)
                passed += 1
    for u in range(m.n_nodes):
        for pos, j in enumerate(succ[u]):
            s2 = [list(s) for s in succ]
            del s2[u][pos]
            bad = _rebuild(m, m.state, m.mode, s2)
            if not verify(bad, spec, init).ok:
                what = (f"node {u}, move to node {j} ({_valuation(m, range(k), m.state[j, :k])})"
                        f" dropped: the move has no answer")
                return Broken(bad, what, passed)
            passed += 1
    return None


# ---------------------------------------------------------------------------
# one item


def _cli(args: list[str], timeout: float) -> tuple[int | None, str, str, float]:
    """``python -m mcsynth ARGS``: (exit code or None on time-out, stdout, stderr, seconds).

    In a process group of its own (:func:`mcsynth.bench.peers_native.run_process`): on a
    time-out the whole group goes (pan, gcc), not the command alone.
    """
    from mcsynth.bench.peers_native import run_process
    return run_process([sys.executable, "-m", "mcsynth", *args], timeout)


def _verify(spec: Path, strategy: Path, timeout: float,
            spin: bool = True) -> tuple[dict[str, Any] | None, str]:
    """``mcsynth verify SPEC STRATEGY --with spin --json``: its JSON, or None and why."""
    args = ["verify", str(spec), str(strategy), "--json"]
    if spin:
        args += ["--with", "spin", "--timeout", f"{timeout:g}"]
    rc, out, err, _ = _cli(args, timeout + 120)
    if rc is None:
        return None, f"verify did not finish within {timeout + 120:g} s"
    try:
        return json.loads(out), ""
    except ValueError:
        return None, (err.strip().splitlines() or ["no output"])[-1]


def _nodes(strategy: Path) -> int:
    """The number of nodes of a strategy file (gr1c JSON, or a robot's instance of the
    flow's shared machine, counted as the robot's own machine)."""
    from mcsynth.formats.strategy_json import read_strategy
    return read_strategy(strategy).n_nodes


def _spin_seconds(spin: dict[str, Any] | None) -> float | None:
    return sum(spin["seconds"].values()) if spin and spin.get("seconds") else None


def _word(ok: bool | None) -> str:
    return "–" if ok is None else ("holds" if ok else "fails")


def _break_and_check(spec_path: Path, strategy: Path, contract: str | None,
                     work: Path, opts: CertifyOptions, row: dict[str, Any]) -> None:
    """Break ``strategy`` (:func:`break_machine`) and record ``verify --with spin`` of it."""
    from mcsynth.formats.load import load_module, pick_contract
    from mcsynth.formats.strategy_json import read_strategy, write_strategy
    spec = pick_contract(load_module(str(spec_path)), contract).to_spec()
    broken = break_machine(read_strategy(strategy, spec.variables), spec)
    if broken is None:
        row.update(broken="no break found", agree=False)
        row["note"] += "; no transition change breaks the spec"
        return
    row["mutation"] = broken.what + (f" ({broken.passed} earlier candidate(s) still satisfied "
                                     "the spec)" if broken.passed else "")
    bad = work / "broken.json"
    write_strategy(broken.mealy, bad)
    data, why = _verify(spec_path, bad, opts.spin_timeout)
    if data is None:
        row.update(broken=f"error: {why}", agree=False)
        return
    spin = data.get("spin") or {}
    row.update(broken=spin.get("status", "–"), broken_mcsynth=_word(data["ok"]),
               broken_spin_seconds=_spin_seconds(spin))
    if spin.get("status") == "holds" or data["ok"]:
        row["agree"] = False
    elif spin.get("status") != "fails":
        row["unfinished"] = True


def _corpus_item(path: Path, opts: CertifyOptions) -> dict[str, Any]:
    t0 = time.perf_counter()
    row: dict[str, Any] = {"set": "gr1c corpus", "name": path.stem, "note": "", "agree": True}
    with tempfile.TemporaryDirectory(prefix="mcsynth-certify-") as tmp:
        work = Path(tmp)
        strat = work / "strategy.json"
        rc, _, err, secs = _cli(["synth", str(path), "--engine", "explicit", "--timeout",
                                 f"{opts.timeout:g}", "-o", str(strat)], opts.timeout + 60)
        if rc != 0 or not strat.is_file():
            why = (f"explicit synthesis did not finish within {opts.timeout:g} s" if rc in (None, 4)
                   else f"synth exit {rc}: " + (err.strip().splitlines() or [""])[-1])
            row.update(skipped=why, spin="skipped", note=why, agree=rc in (None, 4),
                       total_seconds=time.perf_counter() - t0)
            return row
        row["synth_seconds"] = secs
        data, why = _verify(path, strat, opts.spin_timeout)
        if data is None:
            row.update(spin=f"error: {why}", agree=False, total_seconds=time.perf_counter() - t0)
            return row
        spin = data.get("spin") or {}
        row.update(states=_nodes(strat), spin=spin.get("status", "–"),
                   spin_version=spin.get("version"), spin_states=spin.get("states"),
                   mcsynth=_word(data["ok"]), spin_seconds=_spin_seconds(spin))
        if spin.get("status") == "fails" or not data["ok"]:
            row["agree"] = False
        elif spin.get("status") != "holds":
            row["unfinished"] = True
            row["note"] = spin.get("message", "")
        _break_and_check(path, strat, None, work, opts, row)
    row["total_seconds"] = time.perf_counter() - t0
    return row


def _row_item(scenario: Path, opts: CertifyOptions) -> dict[str, Any]:
    t0 = time.perf_counter()
    row: dict[str, Any] = {"set": "Table 1", "name": scenario.stem, "note": "", "agree": True,
                           "robots": []}
    with tempfile.TemporaryDirectory(prefix="mcsynth-certify-") as tmp:
        work = Path(tmp)
        design = work / "design"
        rc, _, err, secs = _cli(["flow", str(scenario), "-o", str(design), "--no-ros", "-q",
                                 "--certify", "spin", "--timeout", f"{opts.flow_timeout:g}"],
                                opts.flow_timeout + 60)
        if rc != 0 or not (design / "validation.json").is_file():
            why = (f"the flow did not finish within {opts.flow_timeout:g} s" if rc in (None, 4)
                   else f"flow exit {rc}: " + (err.strip().splitlines() or [""])[-1])
            row.update(spin="unfinished" if rc in (None, 4) else "error", note=why,
                       unfinished=rc in (None, 4), agree=rc in (None, 4),
                       total_seconds=time.perf_counter() - t0)
            return row
        row["flow_seconds"] = secs
        certs = json.loads((design / "validation.json").read_text(encoding="utf-8"))
        certs = certs.get("certificates", {})
        md = (design / "validation.md").read_text(encoding="utf-8")
        if "## Certificates" not in md:
            row["agree"] = False
            row["note"] = "validation.md has no Certificates section"
        robots: list[dict[str, Any]] = []
        for robot in sorted(certs):
            c = certs[robot]
            strat = design / "strategies" / f"{robot}.json"
            contract = design / "contracts" / f"{c['contract']}.mcs"
            data, why = _verify(contract, strat, opts.spin_timeout, spin=False)
            r = {"row": scenario.stem, "robot": robot, "contract": c["contract"],
                 "states": _nodes(strat), "spin_version": c.get("version"),
                 "spin": c["status"], "spin_states": c.get("states"),
                 "mcsynth": _word(data["ok"]) if data else f"error: {why}",
                 "spin_seconds": c.get("total_seconds")}
            robots.append(r)
            if c["status"] == "fails" or not (data and data["ok"]):
                row["agree"] = False
            elif c["status"] != "holds":
                row["unfinished"] = True
        row["robots"] = robots
        n = len(robots)
        spins = [r["spin"] for r in robots]
        row.update(states=" / ".join(str(r["states"]) for r in robots),
                   spin=(f"holds ({n}/{n})" if spins.count("holds") == n else
                         ", ".join(f"{r['robot']}: {r['spin']}" for r in robots)),
                   mcsynth=(f"holds ({n}/{n})" if all(r["mcsynth"] == "holds" for r in robots)
                            else ", ".join(f"{r['robot']}: {r['mcsynth']}" for r in robots)),
                   spin_states=sum(r["spin_states"] or 0 for r in robots),
                   spin_seconds=sum(r["spin_seconds"] or 0.0 for r in robots))
        if robots:
            first = robots[0]
            _break_and_check(design / "contracts" / f"{first['contract']}.mcs",
                             design / "strategies" / f"{first['robot']}.json", None, work, opts,
                             row)
            row["mutation"] = f"{first['robot']}: " + row.get("mutation", "")
        else:
            row["agree"] = False
            row["note"] = "the flow wrote no robot certificates"
    row["total_seconds"] = time.perf_counter() - t0
    return row


# ---------------------------------------------------------------------------
# the whole benchmark


def _pick(found: list[Path], names: tuple[str, ...] | None, what: str) -> list[Path]:
    if names is None:
        return found
    by = {p.name: p for p in found} | {p.stem: p for p in found}
    missing = [n for n in names if n not in by]
    if missing:
        from mcsynth.errors import McsynthError
        raise McsynthError(f"no {what} named " + ", ".join(missing))
    return [by[n] for n in names]


def bench_certify(opts: CertifyOptions,
                  progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Run the benchmark (module docstring); write ``spin_certificates.md`` and ``.csv``.

    Returns the rows, the per-robot rows, ``disagree`` (names where SPIN and
    mcsynth disagree, or a broken strategy was accepted) and ``unfinished``
    (names where a SPIN check or a flow did not finish).
    """
    specs = _pick(corpus_files(opts.corpus), opts.specs, "realizable corpus spec")
    rows_in = _pick(table1_scenarios(opts.scenarios), opts.rows, "Table 1 scenario")
    items: list[tuple[Callable[[Path, CertifyOptions], dict[str, Any]], Path]] = (
        [(_corpus_item, p) for p in specs] + [(_row_item, p) for p in rows_in])
    done = 0
    t0 = time.perf_counter()
    if progress:
        progress(0, len(items), "start")

    lock = threading.Lock()
    finished: dict[int, dict[str, Any]] = {}
    opts.out.mkdir(parents=True, exist_ok=True)

    def run(i: int) -> dict[str, Any]:
        nonlocal done
        fn, path = items[i]
        r = fn(path, opts)
        with lock:
            done += 1
            finished[i] = r
            # the files so far, so that a run stopped early leaves what it measured
            if done < len(items):
                write_results([finished[j] for j in sorted(finished)], opts,
                              f"partial: {done} of {len(items)} done")
            if progress:
                progress(done, len(items), path.stem)
        return r

    # the largest rows start first, so that they do not run alone at the end
    order = list(range(len(specs), len(items)))[::-1] + list(range(len(specs)))
    with ThreadPoolExecutor(max_workers=max(opts.jobs, 1)) as pool:
        ran = dict(zip(order, pool.map(run, order)))
    result = write_results([ran[i] for i in range(len(items))], opts)
    result["seconds"] = time.perf_counter() - t0
    return result


def write_results(rows: list[dict[str, Any]], opts: CertifyOptions,
                  partial: str = "", note: str = "") -> dict[str, Any]:
    """Write ``spin_certificates.md`` and ``.csv`` of ``rows`` into ``opts.out``; the summary.

    Also used to join the rows of several runs (``mcsynth bench certify --join``),
    with ``note`` saying so under the provenance line.
    """
    robots = [r for row in rows for r in row.get("robots", [])]
    result = {"rows": rows, "robots": robots,
              "disagree": [r["name"] for r in rows if not r["agree"]],
              "unfinished": [r["name"] for r in rows if r.get("unfinished")],
              "skipped": [r["name"] for r in rows if r.get("skipped")]}
    text = _markdown(rows, robots, opts)
    if partial:
        text = text.replace("\n\n", f"\n\n**({partial}.)**\n\n", 1)
    if note:
        text = text.replace("\n\nWritten by", f"\n\n{note}\n\nWritten by", 1)
    write_atomic(opts.out / "spin_certificates.md", text)
    write_csv(opts.out / "spin_certificates.csv", rows, [k for k, _ in COLUMNS] + _CSV_EXTRA)
    return result


def _markdown(rows: list[dict[str, Any]], robots: list[dict[str, Any]],
              opts: CertifyOptions) -> str:
    info = machine_info()
    version = next((r["spin_version"] for r in rows + robots if r.get("spin_version")), None)
    corpus = [r for r in rows if r["set"] == "gr1c corpus"]
    table = [r for r in rows if r["set"] == "Table 1"]
    confirmed = [r for r in rows if r.get("spin", "").startswith("holds") and r["agree"]]
    refused = [r for r in rows if r.get("broken") == "fails"]
    skipped = [r for r in rows if r.get("skipped")]
    bad = [r for r in rows if not r["agree"]]
    unfinished = [r for r in rows if r.get("unfinished")]
    parts = [
        "# Strategies re-verified by SPIN\n\n", provenance_header(info),
        f"\nWritten by `mcsynth bench certify` ({version or 'SPIN from PATH'}). "
        "Each strategy is checked by `mcsynth verify SPEC STRATEGY.json --with spin`: mcsynth's "
        "own model checker, and SPIN on the strategy's closed loop exported as Promela with the "
        "spec's GR(1) implication as an `ltl` property (`pan -a`, exhaustive: `-DCOLLAPSE`, no "
        "bit-state hashing, so *holds* is a proof).\n\n",
        "- **gr1c corpus**: every spec of `corpus/gr1c/VERDICTS.tsv` expected realizable, "
        f"synthesized by `mcsynth synth --engine explicit` ({opts.timeout:g} s per spec; a spec "
        "not done in time is skipped and listed below).\n",
        "- **Table 1**: every row's `mcsynth flow SCENARIO --certify spin` (robust robot "
        f"contracts, the default; {opts.flow_timeout:g} s per row); SPIN's verdict per robot "
        "is read from the design's `validation.json` (it is also in `validation.md`), "
        "mcsynth's from `mcsynth verify C_R.mcs robot.json`. *states* lists each robot "
        "machine's nodes.\n",
        "- **Broken strategy**: one transition changed (on a row, of its first robot's "
        "machine), the first candidate in a fixed order that mcsynth's checker refuses: for "
        "node 0, 1, ... and each of its transitions, the transition goes to a copy of its "
        "target that answers other outputs (output valuations in code order); if no output "
        "change breaks the spec, the transition is dropped, leaving the move unanswered. The "
        "column is SPIN's verdict on it: *fails* is the expected answer.\n\n",
        f"**{len(confirmed)} of {len(rows) - len(skipped)} strategies confirmed by SPIN, "
        f"{len(refused)} broken copies refused; "
        f"{len(bad)} disagreement(s), {len(unfinished)} unfinished, {len(skipped)} skipped.**\n\n",
        "## gr1c corpus\n\n", markdown_table(corpus, COLUMNS),
        "\n## Table 1 (robot machines)\n\n", markdown_table(table, COLUMNS),
        "\n### Per robot\n\n", markdown_table(robots, _ROBOT_COLUMNS),
        "\n## Broken strategies\n\n",
        "".join(f"- `{r['name']}`: {r.get('mutation') or r.get('note') or '–'}\n"
                for r in rows if not r.get("skipped") and "mutation" in r),
    ]
    if skipped:
        parts += ["\n## Skipped\n\n"] + [f"- `{r['name']}`: {r['skipped']}\n" for r in skipped]
    if unfinished:
        parts += ["\n## Unfinished\n\n"] + [f"- `{r['name']}`: {r.get('note') or r.get('spin')}\n"
                                          for r in unfinished]
    if bad:
        parts += ["\n## Disagreements\n\n"] + [f"- `{r['name']}`: {r.get('note') or r}\n"
                                             for r in bad]
    return "".join(parts)
