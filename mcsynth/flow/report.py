"""The design directory written by ``mcsynth flow``: contracts, strategies, tables, reports.

``mcsynth flow`` writes the folder whole: into a temp sibling
``.DIR.tmp-XXXX`` that is renamed over ``DIR`` at the end, under the lock
``.DIR.lock`` (:class:`mcsynth.atomic.FolderWrite`), so ``DIR`` is the
previous design or the new one and never a mix; ``flow.json`` is its last
file.  Layout::

    DIR/scenario.toml              copy of the input
    DIR/contracts/C_*.mcs          each contract in the native language
    DIR/contracts/C_*.spc          ... and as gr1c input
    DIR/contracts/system.mcs       every contract plus the relations to check
    DIR/strategies/<robot>.json    the robot's Mealy machine (gr1c automaton layout), or,
                                   when it is an instance of the robots' shared machine,
                                   the instance (renaming, start cells, targets) of
    DIR/strategies/<shared>.json   that machine, written once
    DIR/strategies/<robot>.dot
    DIR/travel_times.csv / .json   the (I, D, T) triples of C_M
    DIR/allocation.json            {"method", "robots", "cost", "makespan", ...}
    DIR/validation.md / .json      verdict, counts, the failing run and its blame
    DIR/paths.png / .svg           the map with each robot's path
    DIR/trace.json                 that run, step by step (``mcsynth replay DIR`` draws it)
    DIR/replay.html                with ``--replay``: that run in a browser
    DIR/ros/src/                   the ROS packages (step 8), when validated
    DIR/flow.json                  summary: verdict, allocation, seconds per step

:func:`summary` is the data of ``flow.json`` (and of ``mcsynth flow --json``).
"""

from __future__ import annotations

import json
import queue
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from mcsynth.atomic import write_bytes
from mcsynth.flow.pipeline import STEPS, FlowResult
from mcsynth.flow.simulate import Trace
from mcsynth.flow.validate import trace_rows
from mcsynth.logic.spec import Clause
from mcsynth.strategy.mealy import Mealy
from mcsynth.text import comment_line, markdown_text
from mcsynth.robots.scenario import Scenario

__all__ = ["write_design", "DesignFiles", "DESIGN_ENTRIES", "summary", "validation_markdown",
           "paths_png", "prepare_pictures", "atomic_write_bytes",
           "json_rows", "clause_location", "generate_ros", "write_summary"]


def atomic_write_bytes(path: Path, data: bytes | bytearray) -> None:
    """Write through a temp file in the same folder and a rename (:func:`mcsynth.atomic.write_bytes`)."""
    write_bytes(path, data)


# the top-level entries of a design folder (a folder holding others is not replaced)
DESIGN_ENTRIES = frozenset({
    "scenario.toml", "contracts", "strategies", "travel_times.csv", "travel_times.json",
    "allocation.json", "validation.md", "validation.json", "paths.png", "paths.svg",
    "trace.json", "replay.html", "flow.json", "ros"})


class _Writer:
    """Writes files in a thread while the caller makes the next ones.

    The design directory is ~25 MB on a 25-cell map with 5 robots; copying
    it into the page cache (and, when a previous run's files are replaced,
    freeing theirs) is kernel time that runs without the GIL, so it can go
    on beside the formatting.  :meth:`close` waits for the last file and
    raises the first error a write met; :meth:`abort` (an error or a signal
    in the caller) drops the files not yet written and waits for the one
    being written, so that nothing writes into the folder afterwards.
    """

    def __init__(self) -> None:
        self.todo: "queue.SimpleQueue[tuple[Path, bytes | bytearray] | None]" = queue.SimpleQueue()
        self.error: BaseException | None = None
        self.stopped = False
        self.thread = threading.Thread(target=self._run, name="mcsynth-writer", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while (item := self.todo.get()) is not None:
            if self.error is None and not self.stopped:
                try:
                    atomic_write_bytes(*item)
                except BaseException as e:  # re-raised by close, in the caller's thread
                    self.error = e

    def put(self, path: Path, data: bytes | bytearray) -> None:
        self.todo.put((path, data))

    def close(self) -> None:
        self.todo.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error

    def abort(self) -> None:
        self.stopped = True
        self.todo.put(None)
        self.thread.join()


def _write(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def json_rows(rows: Sequence[Any]) -> str:
    """A JSON list with one element per line (like the CSV beside it).

    Each element is printed by json's C encoder; ``indent`` would put every
    key on its own line through the pure-Python one (on a 10x10 map with 10
    robots: a megabyte and the slowest file of the design directory).
    """
    if not rows:
        return "[]\n"
    return "[\n " + ",\n ".join(json.dumps(r) for r in rows) + "\n]\n"


def _json(path: Path, data: Any) -> None:
    _write(path, json.dumps(data, indent=1, sort_keys=False) + "\n")


def clause_location(text: str, filename: str, clause: Clause | None) -> str | None:
    """``file:line:col`` of a labelled clause in a written ``.mcs`` file."""
    if clause is None or not clause.name:
        return None
    want = f"{clause.name}:"
    for i, line in enumerate(text.splitlines(), 1):
        col = line.find(want)
        if col >= 0 and (col == 0 or not (line[col - 1].isalnum() or line[col - 1] == "_")):
            return f"{filename}:{i}:{col + 1}"
    return None


def summary(result: FlowResult, files: Sequence[str] = (), cs_where: str | None = None) -> dict[str, Any]:
    """The ``flow.json`` data (see the module docstring)."""
    s = result.scenario
    v = result.validation
    seconds = {k: round(result.seconds.get(k, 0.0), 6) for k in STEPS + ("write", "codegen")
               if k in result.seconds}
    seconds["total"] = round(sum(result.seconds.values()), 6)
    out: dict[str, Any] = {
        "scenario": s.name,
        "verdict": result.verdict,
        "robots": list(s.robot_names),
        "targets": list(s.target_names),
        "robust": result.options.robust,
        "engine": result.options.engine,
        # the allocator of the allocation reported (Z3's after Algorithm 1's failed), and the
        # one asked for
        "allocator": result.allocation.method if result.allocation else result.options.allocator,
        "allocator_asked": result.options.allocator,
        "allocation": result.allocation.to_json() if result.allocation else None,
        "initial_conditions_validated": v.initial_conditions if v else 0,
        "initial_conditions_expected": result.expected_initial_conditions,
        "initial_conditions_per_second": round(v.rate, 1) if v and v.seconds > 0 else None,
        "validation_counts": dict(v.counts) if v else {},
        "traffic": v.scheme if v else None,
        "allocations_tried": [{"robots": {r: list(q) for r, q in a.robots.items()},
                               "method": a.method, "makespan": a.makespan, "passed": val.passed,
                               "counts": dict(val.counts),
                               "failure": val.failure.kind if val.failure else None,
                               "why": val.failure.message if val.failure else None}
                              for a, val in result.tried],
        "seconds": seconds,
        "synthesis": result.synthesis,
        "files": list(files),
        "notes": list(result.notes),
    }
    if v and v.failure:
        f = v.failure
        out["failure"] = {"kind": f.kind, "step": f.step, "message": f.message,
                          "violated_clause": f.violated.name if f.violated else None,
                          "violated_where": cs_where,
                          "blame": f.blame.to_json()}
    if result.conflict:
        out["deadline_conflict"] = {"core": list(result.conflict.core),
                                    "message": result.conflict.message}
    return out


def _sensor_cell(row: dict[str, Any]) -> str:
    return f"{row['cell']} {row['sensors']} ->{row['target']} {row['command']}"


def validation_markdown(result: FlowResult, cs_where: str | None = None, max_rows: int = 80) -> str:
    s = result.scenario
    v = result.validation
    lines = [f"# Validation of {markdown_text(s.name)}", ""]
    lines.append(f"**Verdict: {result.verdict}**")
    lines.append("")
    if result.conflict is not None:
        lines += ["## Mission timing (C_M)", "", result.conflict.message, "",
                  "Unsat core: " + ", ".join(f"`{c}`" for c in result.conflict.core), ""]
    if v is not None:
        lines += [f"- initial conditions simulated: {v.initial_conditions} "
                  f"(closed form: {result.expected_initial_conditions})",
                  f"- outcomes: " + ", ".join(f"{k} {n}" for k, n in v.counts.items()),
                  f"- traffic: {v.scheme}",
                  f"- {v.seconds:.4f} s, {v.rate:,.0f} initial conditions per second", ""]
    a = result.allocation
    if a is not None:
        lines += ["## Allocation", "", f"method `{a.method}`, total cost {a.cost} steps, "
                  f"estimated makespan {a.makespan}", "",
                  "| robot | tasks (in order) |", "|---|---|"]
        for r, seq in a.robots.items():
            lines.append(f"| {r} | {', '.join(seq) or '-'} |")
        lines += ["", "| task | cell | released | reached (estimate) | deadline |", "|---|---|---|---|---|"]
        for t in s.target_names:
            dl = s.target(t).deadline
            lines.append(f"| {t} | {s.target(t).cell} | {a.release.get(t, '-')} | "
                         f"{a.finish.get(t, '-')} | {dl if dl is not None else '-'} |")
        lines.append("")
    if len(result.tried) > 1 or (result.tried and not result.tried[-1][1].passed):
        lines += ["## Allocations tried", "", "| # | method | allocation | verdict | why |",
                  "|---|---|---|---|---|"]
        for i, (al, val) in enumerate(result.tried, 1):
            desc = "; ".join(f"{r}: {', '.join(q) or '-'}" for r, q in al.robots.items())
            verdict = "passes" if val.passed else (val.failure.kind if val.failure else "fails")
            why = val.failure.message.replace("|", "\\|") if val.failure else ""
            lines.append(f"| {i} | {al.method} | {desc} | {verdict} | {why} |")
        lines.append("")
        if not any(val.passed for _, val in result.tried):
            lines += [f"None of the {len(result.tried)} allocations tried passes.", ""]
    for n in result.notes:
        lines += [f"Note: {n}", ""]
    if result.certificates:
        lines += ["## Certificates", "", "Each robot machine re-checked against its C_R by a model "
                  "checker from outside mcsynth.", "",
                  "| robot | contract | checker | verdict | states | seconds |", "|---|---|---|---|---|---|"]
        for r, c in result.certificates.items():
            lines.append(f"| {r} | {c['contract']} | {c['checker']} | {c['status']}: {c['message']} "
                         f"| {c['states'] if c['states'] is not None else '-'} | {c['total_seconds']:.2f} |")
        lines.append("")
    if v is not None and v.failure is not None:
        f = v.failure
        lines += ["## Counterexample (shortest failing run)", "",
                  f"- kind: **{f.kind}** at step {f.step}",
                  f"- initial cells: " + ", ".join(f"{r} {c}" for r, c in zip(s.robot_names, f.initial)),
                  f"- failing runs: {f.failing_runs} of {v.initial_conditions}",
                  f"- {f.message}", ""]
        if f.violated is not None:
            lines += [f"Violated clause of C_S: `{f.violated.name}`"
                      + (f" ({cs_where})" if cs_where else ""), "",
                      "```", _clip(f.violated_text), "```", ""]
        b = f.blame
        lines += [f"Blame: **{b.contract}** ({b.side}): {b.message}", ""]
        if b.robot is not None:
            lines += [f"Blamed robot {b.robot}"
                      + (f", cell {b.cell}" if b.cell is not None else "")
                      + (f", in the way: {b.other}" if b.other is not None else "")
                      + (f", step {b.step}" if b.step is not None else ""), ""]
        if b.clause is not None:
            lines += [f"Broken clause `{b.clause.name}`:", "", "```", _clip(b.clause_text), "```", ""]
        rows = trace_rows(f.trace, s.robot_names, s.target_names)
        lines += ["Each robot: `cell sensors ->target command` (sensors U D L R, `-` = blocked)."
                  + (f" The loop starts at step {f.trace.loop_start}." if f.trace.loop_start >= 0 else ""),
                  "", "| step | " + " | ".join(s.robot_names) + " | reached |",
                  "|---|" + "---|" * len(s.robot_names) + "---|"]
        for row in rows[:max_rows]:
            mark = " (loop)" if f.trace.loop_start >= 0 and row["step"] == f.trace.loop_start else ""
            lines.append(f"| {row['step']}{mark} | " + " | ".join(_sensor_cell(row[r]) for r in s.robot_names)
                         + f" | {', '.join(row['reached']) or '-'} |")
        if len(rows) > max_rows:
            lines.append(f"| ... {len(rows) - max_rows} more steps | " + " | " * len(s.robot_names))
        lines.append("")
    return "\n".join(lines)


def _clip(text: str, n: int = 600) -> str:
    return text if len(text) <= n else text[:n] + " ..."


def _run_shown(result: FlowResult) -> Trace | None:
    """The run the pictures and the replay show: the failing one, else the passing example."""
    v = result.validation
    if v is None:
        return None
    return v.failure.trace if v.failure is not None else v.example


def paths_png(result: FlowResult, trace: Trace | None, svg: bool = False,
              background: bool = False) -> Any:
    """The map with each robot's path in ``trace`` (a failing run's blocked robot marked),
    drawn by :func:`mcsynth.robots.draw.draw`: (PNG, SVG or None) bytes, or with
    ``background`` a :class:`~mcsynth.robots.draw.PictureJob` whose ``result()`` they are."""
    from mcsynth.robots.draw import PictureJob, blame_marks, draw

    s = result.scenario
    v = result.validation
    title = s.name
    if trace is not None:
        title = (f"{s.name}: {v.failure.kind} at step {v.failure.step}"
                 if v is not None and v.failure is not None
                 else f"{s.name}: validated (one run shown)")
    cells = trace.cells if trace is not None else None
    # the red marks come from the validator's blame (the robot that could not progress)
    marks = blame_marks(s, trace, v.failure if v is not None else None)
    if background:
        global _PICTURES
        job, _PICTURES = _PICTURES or PictureJob(), None
        return job.submit(s, cells, title=title, trace=trace, svg=svg, marks=marks)
    return draw(s, cells, title=title, trace=trace, svg=svg, marks=marks)


_PICTURES: Any = None     # a PictureJob started ahead by prepare_pictures


def prepare_pictures(scenario: Scenario | None = None) -> None:
    """Start the child that draws ``paths.png`` now (it imports matplotlib and, given
    ``scenario``, draws its map once to warm its caches meanwhile); the next
    :func:`write_design` uses it.  ``mcsynth flow`` calls this before the flow."""
    global _PICTURES
    from mcsynth.robots.draw import PictureJob
    if _PICTURES is None:
        _PICTURES = PictureJob(warm=scenario)


class DesignFiles(list[str]):
    """The files :func:`write_design` wrote, and where C_S's violated clause is
    (``file:line:col``, or None), which ``flow.json`` reports."""

    cs_where: str | None = None


def write_design(result: FlowResult, out_dir: str | Path, scenario_text: str, *,
                 flow_json: bool = True) -> DesignFiles:
    """Write the design directory (see module docstring); returns the files written.

    ``out_dir`` is written in place: ``mcsynth flow`` passes the temp folder
    of a :class:`mcsynth.atomic.FolderWrite`, which becomes the design
    folder whole.  ``flow_json=False`` leaves ``flow.json`` (listed in the
    returned files) to the caller's :func:`write_summary`, the last file.
    ``result.seconds["write"]`` times the writing; the writers' modules are
    imported before its clock starts (without bytecode caches, an import is
    a compile of the module).
    """
    from mcsynth.formats.dot import mealy_to_dot
    from mcsynth.formats.gr1c_writer import write_gr1c
    from mcsynth.formats.strategy_json import encode_strategy
    from mcsynth.logic.printer import format_contract
    from mcsynth.flow import replay  # noqa: F401  (trace.json)
    from mcsynth.robots import draw  # noqa: F401  (paths.png: matplotlib is imported by its child)
    from mcsynth.robots.system import system_text

    t0 = time.perf_counter()
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    files = DesignFiles()
    writer = _Writer()

    def put(rel: str, text: str | bytes | bytearray) -> None:
        writer.put(d / rel, text.encode("utf-8") if isinstance(text, str) else text)
        files.append(rel)

    try:
        cs_where = _write_files(result, scenario_text, put)
        writer.close()
    except BaseException:
        writer.abort()   # the error (or signal) that stopped the writing comes first
        raise
    result.seconds["write"] = time.perf_counter() - t0
    files.append("flow.json")
    files.cs_where = cs_where
    if flow_json:
        write_summary(result, d, files, cs_where)
    return files


def _write_files(result: FlowResult, scenario_text: str,
                 put: Callable[[str, str | bytes | bytearray], None]) -> str | None:
    """Every file of the design directory but ``flow.json``; returns where C_S's violated
    clause is (``file:line:col``), if validation failed on one."""
    from mcsynth.formats.dot import mealy_to_dot
    from mcsynth.formats.gr1c_writer import write_gr1c
    from mcsynth.formats.strategy_json import encode_instance, encode_strategy
    from mcsynth.logic.printer import format_contract
    from mcsynth.robots.system import gr1c_text, system_text

    s = result.scenario
    # the pictures (matplotlib) are drawn in a child process while the other files are written
    trace = _run_shown(result)
    pictures = paths_png(result, trace, svg=True, background=True)
    put("scenario.toml", scenario_text)
    cs_text = ""
    texts: dict[str, str] = {}
    for name, c in result.contracts.items():
        text = texts[name] = format_contract(c)
        if name == "C_S":
            cs_text = text
        put(f"contracts/{name}.mcs", text)
        put(f"contracts/{name}.spc", gr1c_text(c))
    put("contracts/system.mcs", system_text(s, result.contracts, robust=result.options.robust,
                                            texts=texts))
    written: set[str] = set()
    for r, m in result.machines.items():
        inst = m.meta.get("instance")
        tname = inst.get("template") if isinstance(inst, dict) else None
        if isinstance(tname, str) and tname in result.templates:
            # the shared machine once, each robot as its instance (strategy_json.read_strategy)
            if tname not in written:
                written.add(tname)
                put(f"strategies/{tname}.json", encode_strategy(
                    result.templates[tname],
                    extra=f"mcsynth flow: the machine every robot of {s.name} is an instance of"))
            put(f"strategies/{r}.json", encode_instance(
                m, extra=f"mcsynth flow: robot {r} of {s.name}, an instance of {tname}.json"))
        else:
            put(f"strategies/{r}.json",
                encode_strategy(m, extra=f"mcsynth flow: robot {r} of {s.name}"))
        put(f"strategies/{r}.dot", mealy_to_dot(m, name=r, max_nodes=2000))
    put("travel_times.csv", result.travel.to_csv())
    put("travel_times.json", json_rows(result.travel.to_json()))
    alloc = result.allocation.to_json() if result.allocation else {
        "method": result.options.allocator, "robots": {}, "cost": None, "makespan": None}
    put("allocation.json", json.dumps(alloc, indent=1) + "\n")
    v = result.validation
    cs_where = None
    if v is not None and v.failure is not None:
        cs_where = clause_location(cs_text, "contracts/C_S.mcs", v.failure.violated)
    put("validation.md", validation_markdown(result, cs_where))
    vj: dict[str, Any] = {"verdict": result.verdict}
    if v is not None:
        vj.update(v.to_json(s.robot_names, s.target_names))
        if v.failure is not None:
            vj["failure"]["violated_where"] = cs_where or vj["failure"]["violated_where"]
    if result.conflict is not None:
        vj["deadline_conflict"] = {"core": list(result.conflict.core),
                                   "earliest": [list(e) for e in result.conflict.earliest],
                                   "message": result.conflict.message}
    vj["allocations_tried"] = [{"robots": {r: list(q) for r, q in a.robots.items()},
                                "method": a.method, "passed": val.passed,
                                "failure": val.failure.kind if val.failure else None,
                                "why": val.failure.message if val.failure else None}
                               for a, val in result.tried]
    if result.certificates:
        vj["certificates"] = result.certificates
    put("validation.json", json.dumps(vj, indent=1) + "\n")
    png, svg = pictures.result()
    put("paths.png", png)
    if svg is not None:
        put("paths.svg", svg)
    if trace is not None:
        from mcsynth.flow.replay import replay_data
        put("trace.json", json.dumps(replay_data(s, trace, v.failure if v is not None else None),
                                     indent=1) + "\n")
    return cs_where


def write_summary(result: FlowResult, out_dir: str | Path, files: Sequence[str],
                  cs_where: str | None = None, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """(Re)write ``DIR/flow.json``; returns its data."""
    data = summary(result, files, cs_where)
    if extra:
        data.update(extra)
    _json(Path(out_dir) / "flow.json", data)
    return data


def _code_machines(machines: Mapping[str, Mealy], templates: Mapping[str, Mealy]
                   ) -> dict[str, Mealy]:
    """The machines code is generated from: an instance of a shared template is the
    template renamed (:func:`mcsynth.strategy.instance.shared_view`), so every robot's
    controller uses one table instead of a table per robot."""
    from mcsynth.strategy.instance import shared_view
    out: dict[str, Mealy] = {}
    for r, m in machines.items():
        rec = m.meta.get("instance")
        t = rec.get("template") if isinstance(rec, dict) else None
        out[r] = shared_view(templates[t], rec) if isinstance(rec, dict) and isinstance(t, str) \
            and t in templates else m
    return out


def _templates_in(d: Path, machines: Mapping[str, Mealy]) -> dict[str, Mealy]:
    """The shared templates the instances among ``machines`` name, read from the design
    folder ``d`` (``strategies/<template>.json``), so that code generated from a folder
    shares one table between robots as code generated from the flow's memory does."""
    from mcsynth.formats.strategy_json import read_strategy
    out: dict[str, Mealy] = {}
    for m in machines.values():
        rec = m.meta.get("instance")
        t = rec.get("template") if isinstance(rec, dict) else None
        f = d / "strategies" / f"{t}.json"
        if isinstance(t, str) and t not in out and f.is_file():
            out[t] = read_strategy(f)
    return out


def generate_ros(design_dir: str | Path, machines: Mapping[str, Mealy] | None = None,
                 result: FlowResult | None = None) -> dict[str, Any]:
    """Step 8: ROS packages under ``DIR/ros/src`` via :mod:`mcsynth.codegen.ros`, when present.

    ``machines``: the flow's strategies, so the generator need not read back
    the JSON files :func:`write_design` has just written from them;
    ``result``: the flow's result, whose scenario and allocation then need
    not be read back from ``scenario.toml`` and ``allocation.json`` either.
    The generator's modules are imported before the step's clock starts, as
    :func:`write_design` imports its writers.
    """
    import importlib
    try:
        ros = importlib.import_module("mcsynth.codegen.ros")
    except ImportError as e:
        return {"status": "skipped", "reason": f"no ROS code generator in this build ({e})"}
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.errors import McsynthError
    t0 = time.perf_counter()
    d = Path(design_dir)
    try:
        design = None
        if result is not None:
            machines = _code_machines(machines or result.machines, result.templates)
        elif machines is not None:
            machines = _code_machines(machines, _templates_in(d, machines))
        if result is not None and machines is not None and result.allocation is not None:
            design = design_from_scenario(
                result.scenario, machines,
                {r: list(q) for r, q in result.allocation.robots.items()})
        files = ros.generate(d, d / "ros" / "src", machines=machines, design=design)
    except (McsynthError, TypeError, ValueError, KeyError, AttributeError) as e:
        # the generator is another component: report its failure, keep the design
        return {"status": "failed", "reason": str(e), "seconds": time.perf_counter() - t0}
    return {"status": "generated", "files": len(files), "seconds": time.perf_counter() - t0}
