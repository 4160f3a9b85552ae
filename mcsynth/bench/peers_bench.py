"""``mcsynth bench engines``: mcsynth's engines against peer tools, spec by spec.

Every spec of a family is solved by each of our engines (in its own
process, with a time-out) and by each peer (omega, gr1py; see
:mod:`mcsynth.bench.peers`) on the same spec exported to the peer's
format.  The ratio peer time / explicit time is measured within the same
run.  A peer whose verdict disagrees with ours marks the run as failed:
that is a bug somewhere and is shown loudly, never averaged away.

Families: the paper's robot contract C_R by grid size, the holistic C_S
of the smallest Table 1 rows, and the peers' own arbiter, lift and
gridworld specs and slugs' moving-obstacle family from the corpus beside
the checkout (when present).
"""

from __future__ import annotations

import gc
import math
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from mcsynth.bench.harness import (
    machine_info, markdown_table, provenance_header, run_isolated, write_atomic, write_csv,
)
from mcsynth.logic.spec import GR1Spec

__all__ = ["BenchSpec", "families", "peer_families", "spectra_specs", "bench_engines", "EnginesOptions", "spec_file", "timed_synthesis",
           "family_summary"]

_ROOT = Path(__file__).resolve().parents[2]
_CORPUS = _ROOT.parent / "shared" / "corpus"


@dataclass(frozen=True)
class BenchSpec:
    family: str
    name: str
    loader: str        # "robot:<N>", "holistic:<row>", "file:<path>"


def _grid_scenario_text(n: int) -> str:
    rows = [["."] * n for _ in range(n)]
    rows[0][0], rows[n - 1][n - 1] = "A", "1"
    return ('map = """\n' + "\n".join(" ".join(r) for r in rows) + '\n"""\n'
            '[robots]\nr1 = "A"\n[targets]\nT1 = "1"\n')


def load_bench_spec(loader: str) -> GR1Spec:
    """The spec a :class:`BenchSpec` names (runs in the measuring process)."""
    kind, _, arg = loader.partition(":")
    if kind == "robot":
        from mcsynth.robots.contracts import robot_contract
        from mcsynth.robots.scenario import parse_scenario
        s = parse_scenario(_grid_scenario_text(int(arg)), f"<grid {arg}x{arg}>")
        return robot_contract(s, s.robot_names[0]).to_spec()
    if kind == "holistic":
        from mcsynth.bench.paper import scenario_path
        from mcsynth.robots.contracts import system_contract
        from mcsynth.robots.scenario import load_scenario
        row = tuple(int(x) for x in arg.split("_"))
        return system_contract(load_scenario(scenario_path(row))).to_spec()  # type: ignore[arg-type]
    from mcsynth.formats.load import load_module
    return load_module(arg).contracts[0].to_spec()


def families(corpus: Path = _CORPUS) -> list[BenchSpec]:
    out = [BenchSpec("robot C_R", f"grid {n}x{n}", f"robot:{n}") for n in (3, 5, 8, 10, 15, 20)]
    out += [BenchSpec("holistic C_S", f"table1 {r}", f"holistic:{r}") for r in ("9_2_2", "16_1_2")]
    gr1c = corpus / "gr1c"
    for fam, pattern in (("arbiter", "gen_arbiter*.spc"), ("lift", "gen_lift*.spc"),
                         ("gridworld", "*gridworld*.spc")):
        for p in sorted(gr1c.glob(pattern)):
            if "dreach" not in p.name:  # a reachability game (gr1c rg), not GR(1)
                out.append(BenchSpec(fam, p.stem, f"file:{p}"))
    for p in sorted((corpus / "slugs-generated").glob("moving_obstacle_16x16*.structuredslugs")):
        out.append(BenchSpec("moving obstacle", p.stem, f"file:{p}"))
    return out + spectra_specs(corpus)


def _gr1c_verdicts(corpus: Path) -> dict[str, str]:
    """gr1c corpus file name to its expected verdict (VERDICTS.tsv), GR(1) specs only."""
    table = corpus / "gr1c" / "VERDICTS.tsv"
    out: dict[str, str] = {}
    if table.is_file():
        for line in table.read_text(encoding="utf-8").splitlines():
            cols = line.split("\t")
            if line.startswith("#") or len(cols) < 4:
                continue
            if cols[3] in ("realizable", "unrealizable"):
                out[cols[0]] = cols[3]
    return out


_SLUGS_FAMILIES = (("moving_obstacle_", "moving obstacle"), ("factory_assembly_", "factory assembly"),
                   ("cinderella_", "cinderella"))


def peer_families(corpus: Path = _CORPUS) -> list[BenchSpec]:
    """:func:`families`, then the rest of the gr1c corpus and of slugs' generated families.

    The gr1c corpus adds each GR(1) spec of VERDICTS.tsv not yet listed
    (family ``gr1c corpus``); ``slugs-generated`` adds each of its files,
    smallest grid first within a family.
    """
    gen = corpus / "slugs-generated"
    # slugs' families come last, each in size order (families() has two of them)
    out = [b for b in families(corpus) if not b.loader.startswith(f"file:{gen}")]
    have = {b.loader for b in out}
    for name in sorted(_gr1c_verdicts(corpus)):
        loader = f"file:{corpus / 'gr1c' / name}"
        if loader not in have and (corpus / "gr1c" / name).is_file():
            out.append(BenchSpec("gr1c corpus", Path(name).stem, loader))

    def size(p: Path) -> tuple[int, ...]:
        return tuple(int(x) for x in re.findall(r"\d+", p.stem))

    for prefix, fam in _SLUGS_FAMILIES:
        for p in sorted(gen.glob(prefix + "*.structuredslugs"), key=size):
            out.append(BenchSpec(fam, p.stem, f"file:{p}"))
    return out


def spectra_specs(corpus: Path = _CORPUS) -> list[BenchSpec]:
    """One row per Spectra corpus spec that mcsynth reads (refused ones have none)."""
    from mcsynth.errors import McsynthError
    from mcsynth.formats.spectra import read_spectra
    out = []
    for p in sorted((corpus / "spectra").glob("*.spectra")):
        try:
            read_spectra(p)
        except McsynthError:
            continue
        out.append(BenchSpec("spectra", p.stem, f"file:{p}"))
    return out


# a tiny spec the measuring process solves once before the timed run, so that lazy
# imports and one-time set-up (parser tables) are not charged to the first spec --
# the peers' scripts warm up the same way
_WARM_SPEC = """
contract Warm {
  input  a : bool;
  input  n : 0..3;
  output b : bool;
  output m : 0..3;
  assume { init !a && n = 0; infinitely often a; }
  guarantee { init m = 0; always b' <-> a'; always m' = n'; infinitely often b; }
}
"""


_WARM_SPECTRA = """module Warm
env boolean a; env Int(0..3) n; sys boolean b; sys Int(0..3) m;
asm ini !a & n = 0; asm GF a;
gar ini m = 0; gar G next(b) <-> next(a); gar G next(m) = next(n); gar GF b;
"""


# what the explicit engine may import on first use; the other engines' solvers (z3,
# CUDD) stay out, as they would in a user's process running the explicit engine
_LAZY_IMPORTS = ("mcsynth.synthesis.explicit", "mcsynth.engines.oneplayer", "mcsynth.engines.sat_encoder",
                 "mcsynth.engines.reduce", "mcsynth.strategy.minimize", "mcsynth.strategy.verify",
                 "mcsynth.synthesis.counter", "pysat.solvers",
                 # numpy imports its masked arrays (~20 ms) on the first plain np.unique
                 # or np.isin; the flow's path avoids both, other paths may not
                 "numpy.ma")


def spec_file(loader: str, folder: Path) -> Path:
    """The spec file a loader names; generated specs are written to ``folder`` as ``.mcs``."""
    kind, _, arg = loader.partition(":")
    if kind == "file":
        return Path(arg)
    from mcsynth.formats.load import save_module
    path = folder / "spec.mcs"
    save_module(load_bench_spec(loader), path)
    return path


def timed_synthesis(path: Path, engine: str, warm: Path | None = None) -> dict[str, Any]:
    """Parse ``path`` and decide realizability, timed in this process.

    The span is the one the peers' scripts time: spec file read and parsed
    to the verdict (``strategy=False``), after the imports and a warm-up run
    on ``warm`` (whose objects are then frozen out of the garbage
    collector's scans, :func:`gc.freeze`), in CPU seconds of this process (``time.process_time``), so
    that other load on a shared machine does not count.  ``parse_seconds``
    is the reading part of it.
    """
    import importlib

    from mcsynth.synthesis.registry import get_engine
    from mcsynth.formats.load import load_module
    # modules the engines import on first use (the lasso search's SAT solver, the
    # strategy tools) are imports too, whatever path the warm-up spec takes
    for mod in _LAZY_IMPORTS:
        try:
            importlib.import_module(mod)
        except ImportError:
            pass
    eng = get_engine(engine)
    if warm is not None:
        eng.synthesize(load_module(warm).contracts[0].to_spec(), strategy=False)
    # the objects the imports and the warm-up left are not the timed span's: frozen,
    # the collector does not rescan them (the peers' scripts do the same)
    gc.collect()
    gc.freeze()
    before = set(sys.modules)
    t0 = time.process_time()
    spec = load_module(path).contracts[0].to_spec()
    t1 = time.process_time()
    res = eng.synthesize(spec, strategy=False)
    t2 = time.process_time()
    # an import inside the span would be timed as work (see _LAZY_IMPORTS)
    imported = sorted(set(sys.modules) - before)
    return {"verdict": res.status.value, "seconds": t2 - t0, "parse_seconds": t1 - t0,
            "imported": imported}


def _ours(loader: str, engine: str) -> dict[str, Any]:
    import tempfile
    from mcsynth.formats.load import format_of, save_module
    from mcsynth.logic.parser import parse_text
    with tempfile.TemporaryDirectory(prefix="mcsynth-bench-") as tmp:
        path = spec_file(loader, Path(tmp))
        # the warm-up spec in the timed spec's own format, so its reader is warm too
        warm = Path(tmp) / ("warm" + path.suffix)
        if format_of(path) == "spectra":  # read, not written, by mcsynth
            warm.write_text(_WARM_SPECTRA, encoding="utf-8")
        else:
            save_module(parse_text(_WARM_SPEC, "<warm>").contracts[0], warm, format_of(path))
        return timed_synthesis(path, engine, warm)


def _peer(loader: str, peer: str, timeout: float) -> dict[str, Any]:
    from mcsynth.bench.peers import run_peer
    r = run_peer(peer, load_bench_spec(loader), timeout=timeout)
    return {"verdict": r.verdict, "seconds": r.seconds, "detail": r.detail,
            "parse_seconds": r.parse_seconds}


@dataclass(frozen=True)
class EnginesOptions:
    engines: tuple[str, ...] = ("explicit",)
    peers: tuple[str, ...] = ("omega", "gr1py")
    timeout: float = 120.0
    out: Path = Path("results")
    only: tuple[str, ...] = ()     # family names to keep (empty: all)
    repeat: int = 3                # runs (each its own process) of a cell under 2 s; the least counts
    peer_dir: Path | None = None   # where gr1c and slugs are looked for first (then PATH)
    corpus: Path = _CORPUS         # the peers' corpus (gr1c, slugs-generated, spectra)


# a cell whose first run took longer than this is not repeated: its noise is small
_REPEAT_BELOW = 2.0


def _best(fn: Callable[..., Any], args: tuple[Any, ...], timeout: float, repeat: int
          ) -> tuple[str, dict[str, Any] | None]:
    """The fastest of up to ``repeat`` isolated runs: ``(status, value)``."""
    best: dict[str, Any] | None = None
    status = "error"
    for i in range(max(repeat, 1)):
        # a new interpreter per cell, as each peer gets (see run_isolated)
        m = run_isolated(fn, *args, timeout=timeout, fresh=True)
        if m.status != "ok":
            return (m.status, None) if best is None else ("ok", best)
        if m.value["verdict"] not in ("realizable", "unrealizable"):
            return ("ok", m.value) if best is None else ("ok", best)
        if best is None or m.value["seconds"] < best["seconds"]:
            best = m.value
        status = "ok"
        if best["seconds"] > _REPEAT_BELOW:
            break
    return status, best


def _ratio(num: Any, den: Any) -> float | None:
    if isinstance(num, float) and isinstance(den, float) and den > 0:
        return num / den
    return None


def family_summary(rows: Sequence[dict[str, Any]], peer: str, engine: str = "explicit"
                   ) -> list[dict[str, Any]]:
    """Per family, ``peer``'s time over ``engine``'s on the specs both decided.

    ``min`` is the smallest ratio of the family, ``geomean`` the geometric mean
    of its ratios and ``total`` the ratio of the summed times (dominated by
    the family's largest specs); the ``no parse`` ratios where both sides
    report them.  A family where ``engine`` or ``peer`` decided nothing is
    left out.
    """
    out: list[dict[str, Any]] = []
    for fam in dict.fromkeys(r["family"] for r in rows):
        both = [r for r in rows if r["family"] == fam
                and _ratio(r.get(f"{peer}_s"), r.get(f"{engine}_s")) is not None]
        if not both:
            continue
        ratios = [r[f"{peer}_s"] / r[f"{engine}_s"] for r in both]
        row: dict[str, Any] = {
            "family": fam, "specs": len(both),
            "of": sum(1 for r in rows if r["family"] == fam),
            "min": min(ratios), "geomean": math.exp(sum(map(math.log, ratios)) / len(ratios)),
            "total": sum(r[f"{peer}_s"] for r in both) / sum(r[f"{engine}_s"] for r in both)}
        np_ratios = [x for x in (_ratio(r.get(f"{peer}_synth_s"), r.get(f"{engine}_synth_s"))
                                 for r in both) if x is not None]
        if np_ratios:
            row["min_synth"] = min(np_ratios)
            row["geomean_synth"] = math.exp(sum(map(math.log, np_ratios)) / len(np_ratios))
        out.append(row)
    return out


def _native_cells(bs: BenchSpec, opts: EnginesOptions, found: dict[str, Path | None],
                  row: dict[str, Any], verdicts: dict[str, str], notes: list[str]) -> None:
    """The whole-process columns of one spec: mcsynth, then each native peer found."""
    import tempfile

    from mcsynth.bench.peers_native import best_of, native_input, run_mcsynth, run_native, \
        slugs_compiler
    from mcsynth.errors import McsynthError
    from mcsynth.formats.gr1c_writer import write_gr1c
    from mcsynth.formats.slugs import write_slugsin
    kind, _, arg = bs.loader.partition(":")
    source = Path(arg) if kind == "file" else None
    writers = {"gr1c": write_gr1c, "slugs": write_slugsin}
    with tempfile.TemporaryDirectory(prefix="mcsynth-peers-") as tmp:
        folder = Path(tmp)
        path = spec_file(bs.loader, folder)
        r = best_of(lambda: run_mcsynth(path, opts.timeout), opts.repeat, _REPEAT_BELOW)
        row["mcsynth_s"] = r.seconds if r.verdict in ("realizable", "unrealizable") else r.verdict
        if r.verdict in ("realizable", "unrealizable"):
            verdicts["mcsynth"] = r.verdict
        elif r.detail:
            notes.append(f"{bs.family} {bs.name}: mcsynth {r.detail}")
        for peer, exe in found.items():
            if exe is None:
                row[f"{peer}_s"] = "-"
                continue
            try:
                inp = native_input(peer, source, lambda: writers[peer](load_bench_spec(bs.loader)),
                                   folder, slugs_compiler(exe) if peer == "slugs" else None)
            except McsynthError as e:
                row[f"{peer}_s"] = "no input"
                notes.append(f"{bs.family} {bs.name}: {peer}: {e}")
                continue
            pr = best_of(lambda: run_native(peer, exe, inp, opts.timeout), opts.repeat,
                         _REPEAT_BELOW)
            if pr.verdict in ("realizable", "unrealizable"):
                row[f"{peer}_s"] = pr.seconds
                verdicts[peer] = pr.verdict
            else:
                row[f"{peer}_s"] = pr.verdict
                if pr.detail:
                    notes.append(f"{bs.family} {bs.name}: {peer} {pr.detail}")
            ratio = _ratio(row.get(f"{peer}_s"), row.get("mcsynth_s"))
            if ratio is not None:
                row[f"{peer}_vs_mcsynth"] = ratio


# how the native peers of the committed results were built (the README has the same steps)
BUILD_NOTES = (
    "gr1c and slugs are built from their public sources outside the repository: "
    "gr1c 0.13 (tulip-control/gr1c) against CUDD 3.0.0 (the copy slugs ships in "
    "`lib/cudd-3.0.0`, placed in gr1c's `extern/src/` and built by gr1c's `build-deps.sh`), "
    "then `make` (bison and flex from Debian); slugs (VerifiableRobotics/slugs) by "
    "`make` in `src/`. Both binaries go in one folder, given as `--peer-dir` (or "
    "`$MCSYNTH_PEER_DIR`, or on `PATH`), with slugs' `tools/StructuredSlugsParser` beside them.")


def bench_engines(opts: EnginesOptions, progress: Callable[[int, int, str], None] | None = None
                  ) -> dict[str, Any]:
    """Run every spec of :func:`peer_families` on our engines and the peers; write the table."""
    from mcsynth.bench.peers_native import NATIVE_PEERS, find_peer, peer_version
    opts.out.mkdir(parents=True, exist_ok=True)
    specs = [s for s in peer_families(opts.corpus) if not opts.only or s.family in opts.only]
    inproc = tuple(p for p in opts.peers if p not in NATIVE_PEERS)
    native = tuple(p for p in opts.peers if p in NATIVE_PEERS)
    found = {p: find_peer(p, opts.peer_dir) for p in native}
    notes: list[str] = []
    for p, exe in found.items():
        if exe is None:
            notes.append(f"{p}: not found in --peer-dir, $MCSYNTH_PEER_DIR or on PATH; its "
                         f"column is `-`")
    rows: list[dict[str, Any]] = []
    disagreements: list[str] = []
    for i, bs in enumerate(specs):
        if progress:
            progress(i, len(specs), f"{bs.family}: {bs.name}")
        row: dict[str, Any] = {"family": bs.family, "spec": bs.name}
        verdicts: dict[str, str] = {}
        for eng in opts.engines:
            st, val = _best(_ours, (bs.loader, eng), opts.timeout, opts.repeat)
            if st == "ok" and val is not None:
                row[f"{eng}_s"] = val["seconds"]
                row[f"{eng}_synth_s"] = val["seconds"] - val["parse_seconds"]
                verdicts[eng] = val["verdict"]
            else:
                row[f"{eng}_s"] = st
        for peer in inproc:
            st, val = _best(_peer, (bs.loader, peer, opts.timeout), opts.timeout + 60,
                            opts.repeat)
            if st == "ok" and val is not None and val["verdict"] in ("realizable",
                                                                     "unrealizable"):
                row[f"{peer}_s"] = val["seconds"]
                if val.get("parse_seconds") is not None:
                    row[f"{peer}_synth_s"] = val["seconds"] - val["parse_seconds"]
                verdicts[peer] = val["verdict"]
            else:
                row[f"{peer}_s"] = val["verdict"] if st == "ok" and val is not None else st
        if native:
            _native_cells(bs, opts, found, row, verdicts, notes)
        distinct = set(verdicts.values())
        row["verdict"] = "/".join(sorted(distinct)) or "–"
        if len(distinct) > 1:
            disagreements.append(f"{bs.family} {bs.name}: {verdicts}")
            row["verdict"] = "DISAGREE " + ", ".join(f"{k}={v}" for k, v in verdicts.items())
        for peer in inproc:
            r = _ratio(row.get(f"{peer}_s"), row.get("explicit_s"))
            if r is not None:
                row[f"{peer}_ratio"] = r
            r = _ratio(row.get(f"{peer}_synth_s"), row.get("explicit_synth_s"))
            if r is not None:
                row[f"{peer}_synth_ratio"] = r
        rows.append(row)
    if progress:
        progress(len(specs), len(specs), "done")
    info = machine_info()
    for p, exe in found.items():
        info["versions"][p] = peer_version(p, exe) if exe is not None else "not found"
    return write_engines_report(rows, opts, info, notes, disagreements)


def write_engines_report(rows: list[dict[str, Any]], opts: EnginesOptions, info: dict[str, Any],
                         notes: list[str], disagreements: list[str], remark: str = ""
                         ) -> dict[str, Any]:
    """``engines_vs_peers.md`` and ``.csv`` under ``opts.out`` from the rows of a run.

    ``remark`` is a sentence added to the header (how runs were combined, say).
    """
    from mcsynth.bench.peers_native import NATIVE_PEERS
    inproc = tuple(p for p in opts.peers if p not in NATIVE_PEERS)
    native = tuple(p for p in opts.peers if p in NATIVE_PEERS)
    cols: list[tuple[str, str]] = [("family", "family"), ("spec", "spec")]
    cols += [(f"{e}_s", f"{e} (s)") for e in opts.engines]
    cols += [(f"{p}_s", f"{p} (s)") for p in inproc]
    cols += [(f"{p}_ratio", f"{p} / explicit") for p in inproc]
    if "explicit" in opts.engines:
        cols += [("explicit_synth_s", "explicit, no parse (s)")]
        cols += [(f"{p}_synth_s", f"{p}, no parse (s)") for p in inproc if p == "omega"]
        cols += [(f"{p}_synth_ratio", f"{p} / explicit, no parse") for p in inproc
                 if p == "omega"]
    if native:
        cols += [("mcsynth_s", "mcsynth process (s)")]
        cols += [(f"{p}_s", f"{p} process (s)") for p in native]
        cols += [(f"{p}_vs_mcsynth", f"{p} / mcsynth") for p in native]
    cols += [("verdict", "verdict")]
    summary = ""
    pairs = [(p, "explicit") for p in inproc if "explicit" in opts.engines]
    pairs += [(p, "mcsynth") for p in native]
    for peer, base in pairs:
        fam_rows = family_summary(rows, peer, base)
        if fam_rows:
            summary += (f"\n## {peer} / {base} per family\n\nOver the specs both decided "
                        f"(`specs` of `of`): the smallest ratio, the geometric mean of the "
                        f"ratios, and the ratio of the summed times"
                        + ("; then the first two without parsing" if base == "explicit" else "")
                        + ".\n\n" + markdown_table(fam_rows, [
                            ("family", "family"), ("specs", "specs"), ("of", "of"),
                            ("min", "min"), ("geomean", "geomean"), ("total", "total"),
                            ("min_synth", "min, no parse"),
                            ("geomean_synth", "geomean, no parse")][:6 if base == "mcsynth"
                                                                   else 8]))
    loud = ("\n**VERDICTS DISAGREE** -- this run failed:\n\n" +
            "\n".join(f"- {d}" for d in disagreements) + "\n\n") if disagreements else ""
    whole = (f"\nThe `process` columns are whole processes timed by the wall clock, "
             f"start-up included, best of {opts.repeat} under {_REPEAT_BELOW:.0f} s, "
             f"{opts.timeout:.0f} s time-out: `python -m mcsynth synth -r FILE` (default "
             f"engine, default `--init`, reading the spec's own file; generated specs as "
             f"`.mcs`), `gr1c -r` on the gr1c `.spc` (the corpus file itself, otherwise "
             f"mcsynth's export) and `slugs FILE` (no option: realizability only) on `.slugsin` (slugs' own "
             f"files; a `.structuredslugs` file compiled by slugs' `compiler.py` first, "
             f"untimed; otherwise mcsynth's export). `peer / mcsynth` > 1: the peer is "
             f"slower. " + BUILD_NOTES + "\n") if native else ""
    note_text = ("\n## Notes\n\n" + "\n".join(f"- {n}" for n in notes) + "\n") if notes else ""
    text = ("# Engines against peers\n\n" + provenance_header(info) +
            f"\nWhat is timed in the in-process columns, on both sides alike: CPU seconds "
            f"(`time.process_time`) inside "
            f"the solving process, from reading the spec file to the realizability verdict "
            f"-- parsing the file, building the game, solving it; no strategy is asked for. "
            f"Interpreter start-up and imports are outside the span, and so is one warm-up "
            f"run on a tiny spec before it (lazy imports, parser tables); the objects these "
            f"left are then frozen out of the garbage collector's scans (`gc.freeze`). "
            f"mcsynth reads the "
            f"spec file itself (gr1c `.spc` from the corpus; generated specs as `.mcs`); "
            + ("omega reads the same spec exported to TLA+ formulas (parsed by omega's own "
               "parser) in a JSON file. " if "omega" in inproc else "")
            + ("gr1py reads the gr1c `.spc` export. " if "gr1py" in inproc else "")
            + f"Each cell is its own new interpreter (mcsynth's too: not a fork of the "
            f"benchmark's process, whose heap a fork shares copy-on-write) with a "
            f"{opts.timeout:.0f} s time-out; a cell under {_REPEAT_BELOW:.0f} s is run "
            f"{opts.repeat} times and the fastest counts. The `no parse` columns leave text "
            f"parsing out on both sides: mcsynth's time without its reader (synthesis from "
            f"the parsed spec), omega's without its TLA+ parser (timed on its own on the "
            f"same formulas after the run, and subtracted). Ratios > 1: the peer is slower. "
            f"Written by `mcsynth bench engines`.\n" + whole
            + (f"\n{remark}\n" if remark else "") + loud + "\n"
            + markdown_table(rows, cols) + summary + note_text)
    write_atomic(opts.out / "engines_vs_peers.md", text)
    write_csv(opts.out / "engines_vs_peers.csv", rows, [k for k, _ in cols])
    return {"rows": rows, "disagreements": disagreements, "info": info, "notes": notes,
            "families": {p: family_summary(rows, p, b) for p, b in pairs}}
