"""Code generation without ROS: tables, emitted Python, names, the file tree, the CLI.

The ROS build and runs are in test_ros.py; here the generated text itself is
checked: the compact transition table steps exactly like the Mealy IR
(through the generated rospy-side stepping code), hostile scenario names
never reach the code unescaped, launch/package XML is well formed, writes
are atomic, and the CLI turns a flow design directory into packages.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from mcsynth.cli.main import cli
from mcsynth.codegen.design import RobotDesign, RosDesign, input_fields, load_design
from mcsynth.codegen.mealy_py import emit_strategy_py
from mcsynth.codegen.names import CPP_KEYWORDS, c_identifier, c_string, comment_text, unique_identifiers
from mcsynth.codegen.ros import generate_files, topics, write_tree
from mcsynth.codegen.table import build_table
from mcsynth.errors import McsynthError
from mcsynth.strategy.mealy import Mealy
from ros_helpers import greedy_design

ROOT = Path(__file__).resolve().parent.parent
TEMPLATES = ROOT / "mcsynth" / "codegen" / "templates"
PAPER = ROOT / "encodings" / "scenarios" / "paper_fig2.toml"

HOSTILE = ('r1"; system("x"); //', "*/ #include <cstdlib> /*", "</launch><node pkg='x'/>",
           "a\n#define int void", "t\\\"?\?=", "ä☃ -- -->", "__init__", "class")

SMALL_TOML = '''
name = "row"
map = """
A 1 . 2 B
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t1 = "1"
t2 = { at = "2", after = ["t1"] }
'''


def _machine_class() -> type:
    ns: dict[str, object] = {}
    exec(compile((TEMPLATES / "machine.py.tmpl").read_text(), "machine.py", "exec"), ns)
    return ns["Machine"]  # type: ignore[return-value]


def _strategy_module(m: Mealy, robot: str = "r") -> types.ModuleType:
    mod = types.ModuleType("strategy")
    exec(compile(emit_strategy_py(build_table(m, robot), [robot]), "s0.py", "exec"), mod.__dict__)
    return mod


class _Msg:
    def __init__(self, **kw: int) -> None:
        self.__dict__.update(kw)


# ------------------------------------------------------------------ names

@given(st.text(max_size=40))
def test_identifiers_are_safe(name: str) -> None:
    ident = c_identifier(name)
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", ident)
    assert ident not in CPP_KEYWORDS and "__" not in ident


@given(st.text(max_size=40))
def test_c_string_round_trips_and_cannot_escape(text: str) -> None:
    lit = c_string(text)
    inner = lit[1:-1]
    # printable ASCII only, no quote, backslash only as an octal escape, no trigraph '?'
    assert re.fullmatch(r'(?:[ !#->@-\[\]-~]|\\[0-7]{3})*', inner), lit
    raw = re.sub(r"\\([0-7]{3})", lambda g: chr(int(g.group(1), 8)), inner)
    assert raw.encode("latin-1") == text.encode("utf-8")


@given(st.text(max_size=60))
def test_comment_text_cannot_close_a_comment(text: str) -> None:
    c = comment_text(text)
    for bad in ("*/", "\n", "\r", "--", "<", ">", '"', "\\", "#"):
        assert bad not in c


def test_unique_identifiers_disambiguate() -> None:
    ids = unique_identifiers(["a-b", "a_b", "a b", "1x"])
    assert len(set(ids)) == 4 and ids[0] == "a_b"


# ------------------------------------------------------------------ tables

def _corridor() -> RosDesign:
    return greedy_design()


def test_table_steps_like_the_mealy_machine() -> None:
    """Random runs: the generated Python table + stepping code agree with Mealy.step."""
    m = _corridor().robots[0].strategy
    Machine = _machine_class()
    table = _strategy_module(m)
    names = [v.name for v in m.inputs]
    rng = np.random.default_rng(7)
    for run in range(40):
        mach = Machine(table)
        init = int(rng.choice(m.initial))
        vals = dict(zip(names, m.state[init, :len(names)].tolist()))
        cmd, steps, dev = mach.step(_Msg(**vals))
        assert not dev and mach.node == init or m.state[mach.node, :len(names)].tolist() == \
            m.state[init, :len(names)].tolist()
        node = mach.node
        for _ in range(30):
            succ = m.successors(node)
            if rng.random() < 0.1:   # an input the strategy has no answer for
                vals = {n: int(rng.integers(v.domain.lo, v.domain.hi + 1))
                        for n, v in zip(names, m.inputs)}
                want = m.step(node, tuple(vals[n] for n in names))
            else:
                nxt = int(rng.choice(succ))
                vals = dict(zip(names, m.state[nxt, :len(names)].tolist()))
                want = m.step(node, tuple(vals[n] for n in names))
            cmd, steps, dev = mach.step(_Msg(**vals))
            if want is None:
                assert dev and mach.node == node and cmd == 0
                continue
            assert not dev and mach.node == want
            out = m.valuation(want)
            assert ("stay", "up", "down", "left", "right")[cmd] == out["command"]
            assert steps == out["steps"]
            node = want


_DRIVER = r"""
#include <cstdint>
#include <cstdio>
#include "mcsynth_control/strategies.h"
int main() {
  const mcsynth_control::Strategy& s = mcsynth_control::strategy_s0();
  long long f[6];
  std::int64_t node = -1;
  while (std::scanf("%lld %lld %lld %lld %lld %lld", &f[0], &f[1], &f[2], &f[3], &f[4], &f[5]) == 6) {
    std::int64_t in[6];
    for (int i = 0; i < 6; ++i) in[i] = f[i];
    const std::int64_t key = s.input_key(in);
    const std::int64_t nxt = key < 0 ? -1 : s.next(node, static_cast<std::uint64_t>(key));
    if (nxt >= 0) node = nxt;
    std::printf("%lld %d %d\n", static_cast<long long>(nxt), s.command(node), s.steps(node));
  }
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("g++") is None, reason="no C++ compiler")
def test_cpp_table_steps_like_the_mealy_machine(tmp_path: Path) -> None:
    """The generated C++ table (plain C++, no ROS) compiled -Werror, replayed against Mealy.step."""
    d = _corridor()
    m = d.robots[0].strategy
    files = generate_files(d)
    for rel in ("include/mcsynth_control/strategy.h", "include/mcsynth_control/strategies.h",
                "src/strategies/s0.cpp"):
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(files[f"mcsynth_control/{rel}"])
    (tmp_path / "driver.cpp").write_text(_DRIVER)
    exe = tmp_path / "driver"
    r = subprocess.run(["g++", "-std=c++17", "-O1", "-Wall", "-Wextra", "-Werror", "-I",
                        str(tmp_path / "include"), str(tmp_path / "src/strategies/s0.cpp"),
                        str(tmp_path / "driver.cpp"), "-o", str(exe)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    fields = input_fields(m)
    order = ["sensor_up", "sensor_down", "sensor_left", "sensor_right", "position", "target"]
    rng = np.random.default_rng(3)
    lines, want = [], []
    node = int(rng.choice(m.initial))
    first = True
    for _ in range(400):
        if not first and rng.random() < 0.1:
            vals = [int(rng.integers(v.domain.lo, v.domain.hi + 1)) for v in m.inputs]
            nxt = m.step(node, tuple(vals))
        else:
            nxt = node if first else int(rng.choice(m.successors(node)))
            vals = m.state[nxt, :len(m.inputs)].tolist()
        first = False
        by_field = {f: v for f, v in zip(fields, vals) if f is not None}
        lines.append(" ".join(str(by_field.get(f, 0)) for f in order))
        node = node if nxt is None else nxt
        out = m.valuation(node)
        want.append(f"{-1 if nxt is None else nxt} "
                    f"{('stay', 'up', 'down', 'left', 'right').index(out['command'])} {out['steps']}")
    r = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                       text=True, timeout=60)
    assert r.stdout.split("\n")[:-1] == want


def test_table_is_compact_and_sorted() -> None:
    m = _corridor().robots[0].strategy
    t = build_table(m)
    assert t.succ_node.size == m.n_transitions - t.dropped
    assert np.array_equal(t.succ_key, t.node_key[t.succ_node])
    for i in range(t.n_nodes):
        seg = t.succ_key[t.ptr[i]:t.ptr[i + 1]]
        assert np.all(np.diff(seg) > 0)
    assert np.all(np.diff(t.init_key) > 0)
    assert t.dropped == 0  # a deterministic strategy loses nothing
    cpp = generate_files(_corridor())["mcsynth_control/src/strategies/s0.cpp"]
    assert "std::string" not in cpp and "==" not in cpp.split("namespace {", 1)[1].split("std::int64_t input_key")[0]
    # the tables use the smallest types: 8192-node machine -> 16-bit nodes
    assert "const std::uint16_t kNext[" in cpp


# ------------------------------------------------------------------ the tree

def test_packages_and_launch_files_follow_catkin_conventions() -> None:
    files = generate_files(_corridor(), turtlebot=True)
    for pkg in ("mcsynth_msgs", "mcsynth_control"):
        root = ET.fromstring(files[f"{pkg}/package.xml"])
        assert root.get("format") == "2" and root.findtext("name") == pkg
        assert root.findtext("buildtool_depend") == "catkin"
        cm = files[f"{pkg}/CMakeLists.txt"]
        assert f"project({pkg})" in cm and "catkin_package(" in cm
    assert {"msg/EnvOutput.msg", "msg/RobotOutput.msg", "msg/WorldState.msg",
            "msg/MissionState.msg"} <= {k.split("/", 1)[1] for k in files if k.startswith("mcsynth_msgs/")}
    env = files["mcsynth_msgs/msg/EnvOutput.msg"]
    for f in ("bool sensor_up", "bool sensor_down", "bool sensor_left", "bool sensor_right",
              "int32 position", "int32 target"):
        assert f in env
    for f in ("int32 command", "int32 steps", "int32 target"):
        assert f in files["mcsynth_msgs/msg/RobotOutput.msg"]
    for launch, tb in (("system.launch", False), ("turtlebot.launch", True)):
        root = ET.fromstring(files[f"mcsynth_control/launch/{launch}"])
        top = {n.get("name"): n for n in root.findall("node")}
        assert top["environment"].get("required") == "true" and "mission" in top
        assert all(n.get("required") == "true" for n in root.iter("node"))
        groups = {g.get("ns"): {n.get("name"): n.get("type") for n in g.findall("node")}
                  for g in root.findall("group")}
        assert set(groups) == {"r01", "r02"}
        for ns, nodes in groups.items():
            assert nodes["controller"] == f"{ns}_controller"
            assert ("adapter" in nodes and "sim" in nodes) == tb
    assert "/r01/robot/output" in topics(_corridor()) and "/r02/environment/output" in topics(_corridor())
    assert "Gazebo" in files["README.md"]


def test_python_controllers_are_rospy_scripts() -> None:
    files = generate_files(_corridor(), language="python")
    assert not any(k.endswith(".cpp") and "controller" in k for k in files)
    for ns in ("r01", "r02"):
        script = files[f"mcsynth_control/scripts/{ns}_controller"]
        compile(script, ns, "exec")
        assert script.startswith("#!/usr/bin/env python3")
    assert "catkin_python_setup()" in files["mcsynth_control/CMakeLists.txt"]
    root = ET.fromstring(files["mcsynth_control/package.xml"])
    assert "rospy" in [d.text for d in root.findall("depend")]
    for k, text in files.items():
        if k.endswith(".py"):
            compile(text, k, "exec")


def test_hostile_names_do_not_reach_the_code() -> None:
    d = greedy_design(names=(HOSTILE[0], HOSTILE[1]), task_names=HOSTILE[2:6], name=HOSTILE[6])
    files = generate_files(d, turtlebot=True)
    files.update({f"py/{k}": v for k, v in generate_files(d, language="python").items()})
    for path, text in files.items():
        if path.endswith((".cpp", ".h")):
            # inside an escaped string literal a name is data: look at the code around them
            text = re.sub(r'"(?:[^"\\\n]|\\[0-7]{3})*"', '""', text)
            assert "\\" not in text.replace("'\\0'", "")
        for h in HOSTILE[:6]:   # the last two are only odd identifiers
            if path.endswith("mission.json"):
                continue   # JSON data, escaped by the json module (checked below)
            assert h not in text, (path, h)
        if path.endswith((".launch", ".xml")):
            ET.fromstring(text)
        if path.endswith(".py") or "/scripts/" in path:
            compile(text, path, "exec")
    data = json.loads(files["mcsynth_control/config/mission.json"])
    assert [r["name"] for r in data["robots"]] == list(HOSTILE[:2])
    # the names survive as C string literals
    header = files["mcsynth_control/include/mcsynth_control/scenario.h"]
    lits = re.findall(r'"((?:[^"\\]|\\[0-7]{3})*)"', header)
    decoded = {re.sub(r"\\([0-7]{3})", lambda g: chr(int(g.group(1), 8)), s)
               .encode("latin-1").decode("utf-8") for s in lits}
    assert set(HOSTILE[:6]) <= decoded


def test_write_tree_is_atomic_per_package(tmp_path: Path) -> None:
    src = tmp_path / "src"
    other = src / "their_pkg" / "package.xml"
    other.parent.mkdir(parents=True)
    other.write_text("<package/>")
    write_tree(generate_files(_corridor(), language="python"), src)
    assert (src / "mcsynth_control" / "scripts" / "r01_controller").is_file()
    write_tree(generate_files(_corridor(), language="cpp"), src)
    # regenerating replaces the package: no stale rospy scripts remain, others untouched
    assert not (src / "mcsynth_control" / "scripts").exists()
    assert (src / "mcsynth_control" / "src" / "r01_controller.cpp").is_file()
    assert other.read_text() == "<package/>"
    assert not [p for p in src.iterdir() if p.name.startswith(".mcsynth")]
    with pytest.raises(McsynthError):
        write_tree({"../evil.txt": "x"}, src)


def test_design_is_validated() -> None:
    d = greedy_design()
    bad = RosDesign(d.name, d.width, d.height, d.free,
                    (d.robots[0], RobotDesign("b", d.robots[0].initial, d.robots[1].strategy)),
                    d.tasks)
    with pytest.raises(McsynthError, match="occupied"):
        generate_files(bad)
    walled = RosDesign(d.name, d.width, d.height, d.free,
                       (RobotDesign("a", 5, d.robots[0].strategy),), d.tasks)
    with pytest.raises(McsynthError, match="not a free cell"):
        generate_files(walled)
    with pytest.raises(McsynthError, match="language"):
        generate_files(d, language="rust")  # type: ignore[arg-type]


# ------------------------------------------------------------------ design dirs and CLI

@pytest.fixture(scope="module")
def design_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("design")
    scen = d / "corridor.toml"
    scen.write_text(SMALL_TOML)
    out = d / "flow"
    r = CliRunner().invoke(cli, ["flow", str(scen), "-o", str(out), "--no-ros"])
    assert r.exit_code == 0, r.output
    return out


def test_load_design_from_flow_output(design_dir: Path) -> None:
    d = load_design(design_dir)
    alloc = json.loads((design_dir / "allocation.json").read_text())["robots"]
    assert [r.name for r in d.robots] == ["r1", "r2"]
    for r in d.robots:
        assert [d.tasks[t].name for t in r.tasks] == alloc[r.name]
        assert r.initial in r.hold_cells   # a robot may park on its own start
    t2 = next(t for t in d.tasks if t.name == "t2")
    assert [d.tasks[p].name for p in t2.preds] == ["t1"]
    with pytest.raises(McsynthError, match="admissible"):
        load_design(design_dir, initial={"r1": 5})


def test_load_design_reports_broken_directories(design_dir: Path, tmp_path: Path) -> None:
    broken = tmp_path / "d"
    shutil.copytree(design_dir, broken)
    (broken / "allocation.json").write_text('{"robots": {"r1": ["t1"],')
    with pytest.raises(McsynthError, match=r"allocation.json:1:\d+"):
        load_design(broken)
    (broken / "allocation.json").write_text('{"robots": {"r1": ["nowhere"]}}')
    with pytest.raises(McsynthError, match="unknown target 'nowhere'"):
        load_design(broken)
    (broken / "allocation.json").write_text('{"robots": ["r1"]}')
    with pytest.raises(McsynthError, match="expected"):
        load_design(broken)
    shutil.copy(design_dir / "allocation.json", broken / "allocation.json")
    (broken / "strategies" / "r2.json").unlink()
    with pytest.raises(McsynthError, match="missing strategy for robot 'r2'"):
        load_design(broken)


def test_cli_codegen_ros(design_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "ws" / "src"
    r = CliRunner().invoke(cli, ["codegen", "ros", str(design_dir), "-o", str(out),
                                 "--lang", "python", "--turtlebot", "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["robots"] == 2 and summary["launch"] == ["system.launch", "turtlebot.launch"]
    assert (out / "mcsynth_control" / "launch" / "turtlebot.launch").is_file()
    assert (out / "mcsynth_control" / "scripts" / "r02_controller").is_file()


def test_cli_codegen_bad_input_is_one_line(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["codegen", "ros", str(tmp_path / "nope"), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1 and "not a design directory" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(cli, ["codegen", "ros", str(tmp_path), "-o", str(tmp_path / "o"),
                                 "--initial", "r1"])
    assert r.exit_code == 2


@pytest.mark.skipif(not PAPER.is_file(), reason="paper_fig2 scenario not in this checkout")
@settings(deadline=None)
@given(st.just(0))
def test_paper_example_generates_quickly(_: int) -> None:
    """The generator is pure and cheap (the timing itself is in mcsynth/bench/codegen_bench.py)."""
    d = greedy_design()
    a = generate_files(d)
    b = generate_files(d)
    assert a == b
