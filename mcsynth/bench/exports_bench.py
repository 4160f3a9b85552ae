"""``mcsynth bench exports``: mcsynth's gr1c and slugs exports, read back by gr1c and slugs.

For every spec of the corpora (gr1c's, slugs' examples and generated
families, ``encodings/specs`` with its ``semantics/`` cases, the Spectra
specs) that mcsynth reads and decides within the time-out, the spec is
converted by mcsynth (the writers ``mcsynth convert`` uses) to gr1c
``.spc`` and to ``.slugsin``, and the real tools decide the exported
files: ``gr1c -r`` and ``slugs`` without options (realizability only).

Each peer is compared with mcsynth under the initial-state semantics that
peer has by default (``encodings/specs/semantics/README.md``):

* gr1c's default against ``mcsynth synth -r --init GR1C_DEFAULT``;
* slugs' default against ``mcsynth synth -r`` (``ALL_ENV_EXIST_SYS_INIT``).

mcsynth's default verdict is kept beside gr1c's too, so that the cases
where gr1c's default differs from mcsynth's default show.  A verdict that
differs is a disagreement: the caller exits 3.  A file the peer refuses
(an error exit) is listed with the peer's message, apart from
disagreements; so is a spec mcsynth cannot export.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from mcsynth.bench.harness import (
    machine_info, markdown_table, provenance_header, write_atomic, write_csv,
)

__all__ = ["ExportSpec", "ExportsOptions", "export_specs", "compare_one", "bench_exports",
           "COMPARISONS"]

_ROOT = Path(__file__).resolve().parents[2]
_CORPUS = _ROOT.parent / "shared" / "corpus"

# peer -> (mcsynth's --init the peer's default corresponds to, what the peer runs)
COMPARISONS: dict[str, tuple[str, str]] = {
    "gr1c": ("GR1C_DEFAULT", "gr1c -r"),
    "slugs": ("ALL_ENV_EXIST_SYS_INIT", "slugs FILE"),
}

_DECIDED = ("realizable", "unrealizable")


@dataclass(frozen=True)
class ExportSpec:
    corpus: str
    path: Path
    contract: str | None = None    # the contract of a file holding several


@dataclass(frozen=True)
class ExportsOptions:
    timeout: float = 30.0          # per mcsynth run and per peer run
    out: Path = Path("results")
    peer_dir: Path | None = None
    corpus: Path = _CORPUS
    only: tuple[str, ...] = ()     # corpus names to keep (empty: all)


def _manifest(table: Path, col: int) -> list[str]:
    """File names of a corpus table whose column ``col`` is a GR(1) verdict."""
    if not table.is_file():
        return []
    out = []
    for line in table.read_text(encoding="utf-8").splitlines():
        cols = line.split("\t")
        if not line.startswith("#") and len(cols) > col and cols[col] in _DECIDED:
            out.append(cols[0])
    return out


def export_specs(corpus: Path = _CORPUS, root: Path = _ROOT) -> list[ExportSpec]:
    """The specs of every corpus, in a fixed order; one per contract of a multi-contract file."""
    from mcsynth.errors import McsynthError
    from mcsynth.formats.load import load_module
    paths: list[tuple[str, Path]] = []
    paths += [("gr1c", corpus / "gr1c" / n) for n in _manifest(corpus / "gr1c" / "VERDICTS.tsv", 3)]
    paths += [("slugs", corpus / "slugs" / n) for n in _manifest(corpus / "slugs" / "MANIFEST.tsv", 1)]
    gen = corpus / "slugs-generated"
    paths += [("slugs-generated", gen / n) for n in _manifest(gen / "MANIFEST.tsv", 1)]
    specs = root / "encodings" / "specs"
    paths += [("encodings", p) for p in sorted(specs.glob("*.mcs"))]
    paths += [("encodings", p) for p in sorted((specs / "semantics").glob("*.mcs"))]
    spectra = corpus / "spectra"
    paths += [("spectra", spectra / n) for n in _manifest(spectra / "MANIFEST.tsv", 1)]
    out: list[ExportSpec] = []
    for name, p in paths:
        if not p.is_file():
            continue
        try:
            contracts = load_module(p).contracts
        except McsynthError:
            out.append(ExportSpec(name, p))   # reported as not read
            continue
        if len(contracts) > 1:
            out += [ExportSpec(name, p, c.name) for c in contracts]
        else:
            out.append(ExportSpec(name, p))
    return out


def _label(s: ExportSpec) -> str:
    return s.path.name + (f" : {s.contract}" if s.contract else "")


def _export(s: ExportSpec, peer: str, folder: Path) -> Path:
    """mcsynth's export of ``s`` for ``peer`` (``convert``'s writers), written into ``folder``."""
    from mcsynth.formats.load import load_module, pick_contract, save_module
    contract = pick_contract(load_module(s.path), s.contract)
    path = folder / ("export.spc" if peer == "gr1c" else "export.slugsin")
    save_module(contract, path)
    return path


def compare_one(s: ExportSpec, found: dict[str, Path | None], timeout: float
                ) -> dict[str, Any]:
    """One row: mcsynth's verdicts under each peer's mode, each peer's on the export."""
    from mcsynth.bench.peers_native import run_mcsynth, run_native
    from mcsynth.errors import McsynthError
    row: dict[str, Any] = {"corpus": s.corpus, "spec": _label(s), "notes": ""}
    notes: list[str] = []
    with tempfile.TemporaryDirectory(prefix="mcsynth-exports-") as tmp:
        folder = Path(tmp)
        src = s.path
        if s.contract:
            # synth takes one contract per run: a file of its own for this one
            from mcsynth.formats.load import load_module, pick_contract, save_module
            try:
                src = folder / "contract.mcs"
                save_module(pick_contract(load_module(s.path), s.contract), src)
            except McsynthError as e:
                row["status"] = "not read"
                row["notes"] = str(e)
                return row
        r = run_mcsynth(src, timeout)          # the default mode, ALL_ENV_EXIST_SYS_INIT
        row["mcsynth"] = r.verdict
        if r.verdict not in _DECIDED:
            row["status"] = "not solved" if r.verdict == "timeout" else "not read"
            row["notes"] = f"mcsynth: {r.verdict} {r.detail}".strip()
            return row
        ours = {"ALL_ENV_EXIST_SYS_INIT": r.verdict}
        row["mcsynth_gr1c_mode"] = "-"
        if found.get("gr1c") is not None:
            g = run_mcsynth(src, timeout, init="GR1C_DEFAULT")
            row["mcsynth_gr1c_mode"] = g.verdict
            if g.verdict in _DECIDED:
                ours["GR1C_DEFAULT"] = g.verdict
            else:
                notes.append(f"mcsynth --init GR1C_DEFAULT: {g.verdict} {g.detail}".strip())
        row["status"] = "compared"
        for peer, exe in found.items():
            mode = COMPARISONS[peer][0]
            if exe is None:
                row[peer] = "-"
                continue
            try:
                path = _export(s, peer, folder)
            except McsynthError as e:
                row[peer] = "export refused"
                notes.append(f"{peer} export: {e}")
                continue
            pr = run_native(peer, exe, path, timeout)
            row[peer] = pr.verdict
            if pr.verdict in _DECIDED:
                # without mcsynth's verdict in the peer's mode there is nothing to compare
                row[f"{peer}_agrees"] = "n/a" if mode not in ours else \
                    "yes" if pr.verdict == ours[mode] else "NO"
            elif pr.detail:
                notes.append(f"{peer}: {pr.detail}")
    row["notes"] = "; ".join(notes)
    return row


COLUMNS = (("corpus", "corpus"), ("spec", "spec"), ("mcsynth", "mcsynth (default)"),
           ("mcsynth_gr1c_mode", "mcsynth --init GR1C_DEFAULT"), ("gr1c", "gr1c -r"),
           ("gr1c_agrees", "gr1c agrees"), ("slugs", "slugs"), ("slugs_agrees", "slugs agrees"),
           ("status", "status"), ("notes", "notes"))


def _counts(rows: list[dict[str, Any]], peers: tuple[str, ...]) -> list[dict[str, Any]]:
    """Per corpus and peer: specs, compared, agree, disagree, peer errors/time-outs, refused."""
    out = []
    for corpus in dict.fromkeys(r["corpus"] for r in rows):
        mine = [r for r in rows if r["corpus"] == corpus]
        solved = [r for r in mine if r.get("status") == "compared"]
        for peer in peers:
            out.append({
                "corpus": corpus, "peer": peer, "specs": len(mine), "solved": len(solved),
                "agree": sum(1 for r in solved if r.get(f"{peer}_agrees") == "yes"),
                "disagree": sum(1 for r in solved if r.get(f"{peer}_agrees") == "NO"),
                "peer_error": sum(1 for r in solved if r.get(peer) == "error"),
                "peer_timeout": sum(1 for r in solved if r.get(peer) == "timeout"),
                "refused": sum(1 for r in solved if r.get(peer) == "export refused"),
                "no_mode": sum(1 for r in solved if r.get(f"{peer}_agrees") == "n/a"),
                "missing": sum(1 for r in solved if r.get(peer) == "-")})
    return out


def bench_exports(opts: ExportsOptions, progress: Callable[[int, int, str], None] | None = None
                  ) -> dict[str, Any]:
    """Run the comparison over every corpus; write ``exports_vs_peers.md`` and ``.csv``."""
    from mcsynth.bench.peers_native import find_peer, peer_version
    opts.out.mkdir(parents=True, exist_ok=True)
    found = {p: find_peer(p, opts.peer_dir) for p in COMPARISONS}
    specs = [s for s in export_specs(opts.corpus) if not opts.only or s.corpus in opts.only]
    rows: list[dict[str, Any]] = []
    for i, s in enumerate(specs):
        if progress:
            progress(i, len(specs), _label(s))
        rows.append(compare_one(s, found, opts.timeout))
    if progress:
        progress(len(specs), len(specs), "done")
    disagreements = [f"{r['corpus']} {r['spec']}: {p} {r[p]}, mcsynth --init "
                     f"{COMPARISONS[p][0]} "
                     f"{r['mcsynth_gr1c_mode'] if p == 'gr1c' else r['mcsynth']}"
                     for r in rows for p in COMPARISONS if r.get(f"{p}_agrees") == "NO"]
    gr1c_vs_default = [r for r in rows if r.get("gr1c") in _DECIDED
                       and r.get("gr1c") != r.get("mcsynth")]
    info = machine_info()
    for p, exe in found.items():
        info["versions"][p] = peer_version(p, exe) if exe is not None else "not found"
    missing = [p for p, exe in found.items() if exe is None]
    counts = _counts(rows, tuple(COMPARISONS))
    modes = "; ".join(f"`{cmd}` against `mcsynth synth -r --init {mode}`"
                      for mode, cmd in COMPARISONS.values())
    from mcsynth.bench.peers_bench import BUILD_NOTES
    text = ("# mcsynth's exports read back by gr1c and slugs\n\n" + provenance_header(info)
            + f"\nEvery spec of the corpora that mcsynth reads and decides within "
              f"{opts.timeout:.0f} s (whole process, default engine) is converted by mcsynth "
              f"(`mcsynth convert`'s writers) to gr1c `.spc` and to `.slugsin`, and the peer "
              f"decides the exported file ({opts.timeout:.0f} s time-out). Each peer is "
              f"compared under the initial-state semantics it has by default "
              f"(`encodings/specs/semantics/README.md`): {modes}. `mcsynth (default)` is "
              f"`--init ALL_ENV_EXIST_SYS_INIT`. A `NO` is a disagreement and makes "
              f"`mcsynth bench exports` exit 3; a peer's refusal of a file (`error`) is "
              f"listed with its message. " + BUILD_NOTES
            + " Written by `mcsynth bench exports`.\n"
            + ("".join(f"\n- {p}: not found in --peer-dir, $MCSYNTH_PEER_DIR or on PATH; its "
                       f"column is `-`." for p in missing) + "\n" if missing else "")
            + ("\n**DISAGREEMENTS** -- this run failed:\n\n"
               + "\n".join(f"- {d}" for d in disagreements) + "\n" if disagreements
               else "\nNo disagreement.\n")
            + "\n## Counts\n\n`solved`: decided by mcsynth within the time-out (the specs "
              "compared). `no mcsynth verdict in the mode`: the peer decided, but mcsynth "
              "gave no verdict under the peer's mode (`--init GR1C_DEFAULT` stops at its "
              "limit on the number of initial valuations it enumerates), so the row is "
              "not counted as agreeing (`n/a`).\n\n"
            + markdown_table(counts, [("corpus", "corpus"), ("peer", "peer"),
                                      ("specs", "specs"), ("solved", "solved"),
                                      ("agree", "agree"), ("disagree", "disagree"),
                                      ("peer_error", "peer error"),
                                      ("peer_timeout", "peer time-out"),
                                      ("refused", "export refused"),
                                      ("no_mode", "no mcsynth verdict in the mode"),
                                      ("missing", "peer missing")])
            + f"\n{len(gr1c_vs_default)} spec(s) where gr1c's default verdict differs from "
              f"mcsynth's default one (and agrees with `--init GR1C_DEFAULT`)"
            + (": " + ", ".join(r["spec"] for r in gr1c_vs_default) if gr1c_vs_default else "")
            + ".\n\n## Specs\n\n" + markdown_table(rows, COLUMNS))
    write_atomic(opts.out / "exports_vs_peers.md", text)
    write_csv(opts.out / "exports_vs_peers.csv", rows, [k for k, _ in COLUMNS])
    return {"rows": rows, "counts": counts, "disagreements": disagreements,
            "missing": missing, "info": info}
