"""Designs and output files are written whole (issue 17, item 4), tested on real processes.

* a real ``mcsynth flow`` signalled (SIGINT, SIGTERM) at several moments,
  during its write step and before it, leaves its folder exactly the old
  design or exactly the new one, no temp folder or file, and exits 130/143
  with one line on stderr;
* a second flow into a folder leaves none of the first's files;
* a second concurrent flow into the same folder stops with a clear error;
* files and folders follow the umask;
* ``synth -o/--dot`` and ``scenario contracts -o`` signalled leave no temp
  file and exit 130/143.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "encodings" / "scenarios"
SPECS = ROOT / "encodings" / "specs"
OLD = SCEN / "table1_25_4_12.toml"     # the design already in the folder
NEW = SCEN / "table1_25_5_15.toml"     # the design being written over it (one robot more)

pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(),
                                reason="reads signal dispositions from /proc")


def _spawn(args: list[str], cwd: Path, umask: int | None = None) -> subprocess.Popen[bytes]:
    def pre() -> None:
        if umask is not None:
            os.umask(umask)
    return subprocess.Popen([sys.executable, "-m", "mcsynth", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=pre)


def _run(args: list[str], cwd: Path, umask: int | None = None) -> subprocess.CompletedProcess[bytes]:
    p = _spawn(args, cwd, umask)
    out, err = p.communicate(timeout=300)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has installed a SIGTERM handler (Python's default has none)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    for line in text.splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def _wait_until(p: subprocess.Popen[bytes], ready: Callable[[], bool], limit: float) -> None:
    """Poll ``ready`` until it holds, the process ends or ``limit`` seconds pass."""
    end = time.monotonic() + limit
    while p.poll() is None and not ready() and time.monotonic() < end:
        time.sleep(0.002)


def _tree(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _hidden(d: Path) -> list[str]:
    """Dot-files anywhere under ``d`` (temp files, temp folders, lock files)."""
    return [str(p) for p in d.rglob(".*")]


def _interrupted(p: subprocess.Popen[bytes], sig: int, err: bytes) -> bool:
    """True if the run was stopped by ``sig`` as promised; False if it finished first."""
    text = err.decode()
    assert "Traceback" not in text, text
    if p.returncode in (0, 3):
        return False
    assert p.returncode == 128 + sig, (p.returncode, text)
    assert text.strip().splitlines() == [f"mcsynth: interrupted by {signal.Signals(sig).name}"], text
    return True


def test_flow_interrupted_leaves_the_old_design_or_the_new(tmp_path: Path) -> None:
    ref = tmp_path / "ref"
    ref.mkdir()
    assert _run(["flow", str(NEW), "-o", "d", "--robust", "-q"], ref).returncode == 0
    new_files = set(_tree(ref / "d"))
    work = tmp_path / "work"
    work.mkdir()
    d = work / "d"
    assert _run(["flow", str(OLD), "-o", "d", "--robust", "-q"], work).returncode == 0
    pristine = tmp_path / "pristine"
    shutil.copytree(d, pristine)
    old = _tree(pristine)
    assert set(old) != new_files
    # (signal, moment): "write+s" is s seconds after the write step starts (a temp folder
    # beside d, or the old code's first rewritten file); "start+s" after the handlers exist
    moments = [(signal.SIGTERM, "write", 0.0), (signal.SIGINT, "write", 0.03),
               (signal.SIGTERM, "write", 0.08), (signal.SIGINT, "write", 0.15),
               (signal.SIGTERM, "write", 0.3), (signal.SIGTERM, "write", 0.6),
               (signal.SIGINT, "write", 1.2), (signal.SIGTERM, "write", 2.5),
               (signal.SIGTERM, "start", 0.2), (signal.SIGINT, "start", 0.8)]
    stopped = 0
    for sig, anchor, delay in moments:
        if _tree(d) != old:
            shutil.rmtree(d)
            shutil.copytree(pristine, d)
        mtime = (d / "scenario.toml").stat().st_mtime_ns
        p = _spawn(["flow", str(NEW), "-o", "d", "--robust", "-q"], work)

        def writing() -> bool:
            if any(e not in ("d", ".d.lock") for e in os.listdir(work)):
                return True
            try:
                return (d / "scenario.toml").stat().st_mtime_ns != mtime
            except OSError:
                return True
        _wait_until(p, writing if anchor == "write" else (lambda: _catches_sigterm(p.pid)), 120)
        time.sleep(delay)
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        moment = f"{signal.Signals(sig).name} at {anchor}+{delay}"
        stopped += _interrupted(p, sig, err)
        assert os.listdir(work) == ["d"], moment       # no temp sibling, no lock file
        assert not _hidden(d), moment
        got = _tree(d)
        print(moment, p.returncode, "old" if got == old else "new")  # shown by pytest -s
        if got != old:                                  # then the new design, whole
            assert set(got) == new_files, (moment, set(got) ^ new_files)
            assert got["scenario.toml"] == NEW.read_bytes()
            assert json.loads(got["flow.json"])["verdict"] == "validated"
        elif p.returncode == 0:
            pytest.fail(f"{moment}: exit 0 but the old design is still there")
    assert stopped >= 3, "the signals came too late to test anything"


def test_a_killed_flow_is_cleaned_up_by_the_next(tmp_path: Path) -> None:
    # SIGKILL runs no handler: the temp folder and the lock file stay, the old design too;
    # the next writer of d removes them (it holds the lock, so no one else is writing)
    assert _run(["flow", str(OLD), "-o", "d", "--robust", "-q"], tmp_path).returncode == 0
    old = _tree(tmp_path / "d")
    p = _spawn(["flow", str(NEW), "-o", "d", "--robust", "-q"], tmp_path)
    _wait_until(p, lambda: any(e.startswith(".d.tmp-") for e in os.listdir(tmp_path)), 120)
    time.sleep(0.05)
    p.kill()
    p.communicate(timeout=60)
    assert _tree(tmp_path / "d") == old
    left = sorted(e for e in os.listdir(tmp_path) if e != "d")
    assert left and all(e.startswith((".d.tmp-", ".d.lock")) for e in left), left
    assert _run(["flow", str(NEW), "-o", "d", "--robust", "-q"], tmp_path).returncode == 0
    assert sorted(os.listdir(tmp_path)) == ["d"]
    assert _tree(tmp_path / "d")["scenario.toml"] == NEW.read_bytes()


def test_a_design_moved_away_by_a_killed_swap_is_put_back(tmp_path: Path) -> None:
    # a kill between the swap's two renames leaves no d, the old design as .d.old-*
    # and the new one as .d.tmp-*: the next writer puts the old one back first
    assert _run(["flow", str(OLD), "-o", "d", "--robust", "-q"], tmp_path).returncode == 0
    old = _tree(tmp_path / "d")
    os.rename(tmp_path / "d", tmp_path / ".d.old-x1")
    (tmp_path / ".d.tmp-x2").mkdir()
    (tmp_path / ".d.tmp-x2" / "flow.json").write_text("{}")
    # a run that stops at once (time-out) still takes the lock first, and recovers
    r = _run(["flow", str(NEW), "-o", "d", "-q", "--timeout", "0.001"], tmp_path)
    assert r.returncode == 4, r.stderr
    assert _tree(tmp_path / "d") == old
    assert sorted(os.listdir(tmp_path)) == ["d"]


def test_second_flow_leaves_no_stale_file(tmp_path: Path) -> None:
    # a validated --robust run (ros/, C_Rrobust_*) and then a failing run of another scenario
    fails = SCEN / "flow_corridor_swap.toml"
    ref = _run(["flow", str(fails), "-o", "ref", "-q", "--max-allocations", "1"], tmp_path)
    assert ref.returncode == 3, ref.stderr
    want = set(_tree(tmp_path / "ref"))
    assert _run(["flow", str(NEW), "-o", "d", "--robust", "-q"], tmp_path).returncode == 0
    d = tmp_path / "d"
    assert (d / "ros").is_dir() and list((d / "contracts").glob("C_Rrobust_*"))
    r = _run(["flow", str(fails), "-o", "d", "-q", "--max-allocations", "1"], tmp_path)
    assert r.returncode == 3, r.stderr
    assert set(_tree(d)) == want, set(_tree(d)) ^ want
    assert not (d / "ros").exists()
    assert json.loads((d / "flow.json").read_text())["verdict"] == "fails"
    # the failing run's design names its files, and only those are there
    listed = set(json.loads((d / "flow.json").read_text())["files"])
    assert listed == want
    assert sorted(os.listdir(tmp_path)) == ["d", "ref"]


def test_flow_refuses_a_folder_holding_other_files(tmp_path: Path) -> None:
    d = tmp_path / "d"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    r = _run(["flow", str(SCEN / "table1_9_2_2.toml"), "-o", "d", "-q"], tmp_path)
    assert r.returncode == 1
    assert r.stderr.decode().strip().splitlines() == [
        "mcsynth: refusing to replace d: it holds notes.txt, which mcsynth does not write "
        "there (use a new or empty folder)"]
    assert os.listdir(d) == ["notes.txt"] and sorted(os.listdir(tmp_path)) == ["d"]


def test_concurrent_flows_one_stops_clearly(tmp_path: Path) -> None:
    ref = _run(["flow", str(NEW), "-o", "ref", "--robust", "-q"], tmp_path)
    assert ref.returncode == 0
    want = set(_tree(tmp_path / "ref"))
    args = ["flow", str(NEW), "-o", "d", "--robust", "-q"]
    first = _spawn(args, tmp_path)
    # the lock is taken before the flow's first step; the old code takes none (it then
    # ends first, and the test fails)
    _wait_until(first, lambda: (tmp_path / ".d.lock").exists(), 60)
    assert first.poll() is None, "the first flow ended too early to test the lock"
    second = _run(args, tmp_path)
    _, err1 = first.communicate(timeout=300)
    assert first.returncode == 0, err1.decode()
    assert second.returncode == 1, second.stderr.decode()
    message = second.stderr.decode().strip().splitlines()
    assert message == [f"mcsynth: cannot write d: another mcsynth process (pid {first.pid}) "
                       "is writing it"], message
    d = tmp_path / "d"
    assert set(_tree(d)) == want and not _hidden(d)
    assert sorted(os.listdir(tmp_path)) == ["d", "ref"]


@pytest.mark.parametrize("umask, file_mode, dir_mode", [(0o022, 0o644, 0o755),
                                                         (0o077, 0o600, 0o700)])
def test_files_follow_the_umask(tmp_path: Path, umask: int, file_mode: int, dir_mode: int) -> None:
    scen = SCEN / "table1_9_2_2.toml"
    assert _run(["flow", str(scen), "-o", "d", "-q"], tmp_path, umask).returncode == 0
    assert (tmp_path / "d" / "ros" / "src").is_dir()
    assert _run(["scenario", "contracts", str(scen), "-o", "c"], tmp_path, umask).returncode == 0
    assert _run(["synth", str(SPECS / "door.mcs"), "-o", "s.json", "--dot", "s.dot"],
                tmp_path, umask).returncode == 0
    modes = {str(p.relative_to(tmp_path)): p.stat().st_mode & 0o777
             for p in [tmp_path / "d", tmp_path / "c", *tmp_path.rglob("*")]}
    wrong = {p: oct(m) for p, m in modes.items()
             if m != (dir_mode if (tmp_path / p).is_dir() else file_mode)}
    assert not wrong, wrong
    assert len(modes) > 40


def _signal_writer(tmp_path: Path, args: list[str], whole: Callable[[], None]) -> None:
    """Signal ``mcsynth ARGS`` at several moments after its handlers exist: each run
    leaves no temp file, and ``whole`` (its outputs absent, old or new, never partial)."""
    stopped = 0
    for sig, delay in [(signal.SIGTERM, 0.0), (signal.SIGINT, 0.0), (signal.SIGHUP, 0.05),
                       (signal.SIGTERM, 0.1), (signal.SIGINT, 0.3), (signal.SIGTERM, 0.6)]:
        p = _spawn(args, tmp_path)
        # (the handlers exist after ~0.3 s on a loaded machine; the old code has none:
        # signalled at 3 s, it is killed or has finished, and the test fails either way)
        _wait_until(p, lambda: _catches_sigterm(p.pid), 3.0)
        time.sleep(delay)
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
        moment = f"{signal.Signals(sig).name} at +{delay}"
        stopped += _interrupted(p, sig, err)
        assert not _hidden(tmp_path), (moment, _hidden(tmp_path))
        whole()
    assert stopped >= 2, "the signals came too late to test anything"


def test_synth_interrupted_leaves_no_temp_file(tmp_path: Path) -> None:
    def whole() -> None:
        js, dot = tmp_path / "s.json", tmp_path / "s.dot"
        if js.exists():
            assert json.loads(js.read_text())["nodes"]
        if dot.exists():
            assert dot.read_text().rstrip().endswith("}")
    _signal_writer(tmp_path, ["synth", str(SPECS / "arbiter3.mcs"), "-o", "s.json",
                              "--dot", "s.dot"], whole)
    assert set(os.listdir(tmp_path)) <= {"s.json", "s.dot"}


def test_scenario_contracts_interrupted_leaves_old_or_new(tmp_path: Path) -> None:
    assert _run(["scenario", "contracts", str(OLD), "-o", "c", "--robust"], tmp_path).returncode == 0
    old = _tree(tmp_path / "c")
    ref = _run(["scenario", "contracts", str(NEW), "-o", "ref", "--robust"], tmp_path)
    assert ref.returncode == 0
    new = _tree(tmp_path / "ref")
    shutil.rmtree(tmp_path / "ref")
    assert set(old) < set(new)

    def whole() -> None:
        got = _tree(tmp_path / "c")
        assert got == old or got == new, "a mix of the two scenarios' contracts"
        assert sorted(os.listdir(tmp_path)) == ["c"]
    _signal_writer(tmp_path, ["scenario", "contracts", str(NEW), "-o", "c", "--robust"], whole)


def test_codegen_interrupted_leaves_the_old_packages_or_the_new(tmp_path: Path) -> None:
    assert _run(["flow", str(NEW), "-o", "d", "--robust", "-q", "--no-ros"], tmp_path).returncode == 0
    their = tmp_path / "ws" / "src" / "their_pkg" / "package.xml"
    their.parent.mkdir(parents=True)
    their.write_text("<package/>")
    for lang, out in [("cpp", "ref/src"), ("python", "ws/src")]:
        assert _run(["codegen", "ros", "d", "-o", out, "--lang", lang], tmp_path).returncode == 0
    pkgs = ("mcsynth_control", "mcsynth_msgs")
    src = tmp_path / "ws" / "src"
    old = {k: _tree(src / k) for k in pkgs}
    new = {k: _tree(tmp_path / "ref" / "src" / k) for k in pkgs}
    shutil.rmtree(tmp_path / "ref")
    assert old != new

    def whole() -> None:
        got = {k: _tree(src / k) for k in pkgs}
        assert got in (old, new), "a mix of the two generations"
        assert their.read_text() == "<package/>"
        assert sorted(os.listdir(tmp_path)) == ["d", "ws"]
    _signal_writer(tmp_path, ["codegen", "ros", "d", "-o", "ws/src", "--lang", "cpp"], whole)
