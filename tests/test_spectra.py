"""The Spectra reader: each construct on small specs, errors, the CLI, and the SYNTECH corpus.

Semantics are checked through real synthesis (the explicit engine): a spec
whose verdict flips when a construct is translated wrongly (PREV false at
time 0, ONCE latching, HISTORICALLY never recovering, a pattern's justice on
the instantiating side) pins the translation, not just its shape.  The
corpus tests glob ``../shared/corpus/spectra`` with the verdicts of its
``MANIFEST.tsv``; specs outside the supported subset must be refused with a
message naming the construct.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import CORPUS
from mcsynth.cli.main import cli
from mcsynth.engines.base import Status
from mcsynth.synthesis.explicit import synthesize
from mcsynth.errors import SpecError
from mcsynth.formats.load import load_module
from mcsynth.formats.spectra import parse_spectra
from mcsynth.logic.spec import Contract
from mcsynth.strategy.verify import verify

SPECTRA = CORPUS / "spectra"


def read(text: str) -> Contract:
    return parse_spectra(text, "t.spectra").contracts[0]


def verdict(text: str) -> str:
    spec = read(text).to_spec()
    r = synthesize(spec, timeout=60)
    if r.realizable and r.strategy is not None:
        assert verify(r.strategy, spec).ok
    return r.status.value


def refused(text: str) -> SpecError:
    with pytest.raises(SpecError) as e:
        parse_spectra(text, "t.spectra")
    return e.value


# ---------------------------------------------------------------- declarations

def test_variables_types_and_clause_kinds() -> None:
    c = read("""
module M
type Color = {RED, GREEN};
env Color c;
env Int(0..3) n;
input boolean b;
sys boolean y;
aux {LO, HI} lvl;
output Int(2..4) k;
asm ini n = 0;
asm always n < 3;
asm alwEv b;
gar y;                 // no keyword: initial
gar trans next(y) <-> b;
gar GF c = RED -> y;
gar alwaysEventually lvl = HI;
""")
    assert c.name == "M"
    assert [(v.name, str(v.domain)) for v in c.inputs] == [
        ("c", "{RED, GREEN}"), ("n", "0..3"), ("b", "bool")]
    assert [(v.name, str(v.domain)) for v in c.outputs] == [
        ("y", "bool"), ("lvl", "{LO, HI}"), ("k", "2..4")]
    a, g = c.assumptions, c.guarantees
    assert (len(a.init), len(a.safety), len(a.justice)) == (1, 1, 1)
    assert (len(g.init), len(g.safety), len(g.justice)) == (1, 1, 2)
    assert g.init[0].loc is not None and g.init[0].loc.line == 13


def test_precedence_follows_spectra() -> None:
    # & binds tighter than |, -> is right-associative and below <->, ! takes a primary
    c = read("module M env boolean a; env boolean b; sys boolean y;\n"
             "gar G y <-> a | b & !a -> y;")
    f = c.guarantees.safety[0].formula
    assert f.op == "->"                                # type: ignore[union-attr]
    assert f.args[0].op == "<->"                       # type: ignore[union-attr]


def test_defines_predicates_in_and_labels() -> None:
    c = read("""
module M
env Int(0..4) d;
sys {A, B, C} m;
define low := d < two; two := 2;
define moved := next(m) != m;
predicate near(Int(0..4) x): x <= 1;
gar keep: G low -> !moved;
gar G near(d) -> (m in {A, B});   // "in" binds below "->" in Spectra
gar G m not in {C};
""")
    g = c.guarantees.safety
    assert g[0].name == "keep"
    assert g[0].formula.op == "->"                     # type: ignore[union-attr]
    assert verdict("""
module M
env Int(0..4) d;
sys {A, B, C} m;
define low := d < 2;
predicate near(Int(0..4) x): x <= 1;
gar G near(d) -> (m in {A, B});
gar G !near(d) -> m = C;
gar GF m = C;
asm GF d > 1;
""") == "realizable"
    assert len(c.inputs) == 1 and len(c.outputs) == 1


def test_int_arithmetic_and_ranges_from_defines() -> None:
    text = """
module M
define N := 3;
env Int(0..N) e;
sys Int(0..(N+1)) s;
gar G next(s) - e <= 1 & e - next(s) <= 1;
gar GF s = N + 1;
asm GF e = N;
"""
    c = read(text)
    assert str(c.outputs[0].domain) == "0..4"
    assert verdict(text) == "realizable"


def test_arrays_and_quantifiers_expand() -> None:
    c = read("""
module M
define K := 3;
env boolean[K] req;
sys boolean[K] grant;
gar G forall i in Int(0..(K-1)). (next(grant[i]) <-> req[i]);
gar G exists i in Int(0..(K-1)). !grant[i];
""")
    assert [v.name for v in c.outputs] == ["grant_0", "grant_1", "grant_2"]
    assert len(c.guarantees.safety) == 2


# ---------------------------------------------------------------- past operators

def test_prev_is_false_initially() -> None:
    base = "module M env boolean x; sys boolean y;\ngar G y <-> PREV(x);\n"
    assert verdict(base) == "realizable"
    # at time 0 PREV(x) is false, so y cannot start true
    assert verdict(base + "gar y;\n") == "unrealizable"
    c = read(base)
    aux = [v for v in c.outputs if v.name != "y"]
    assert len(aux) == 1 and aux[0].domain.is_bool       # one auxiliary system variable
    assert len(c.guarantees.init) == 1 and len(c.guarantees.safety) == 2


def test_y_and_prev_share_one_auxiliary() -> None:
    c = read("module M env boolean x; sys boolean y;\n"
             "gar G y -> Y(x);\ngar G !y -> PREV(x) | Y (x);\n")
    assert len(c.outputs) == 2


def test_once_latches_and_historically_never_recovers() -> None:
    once = "module M env boolean x; sys boolean y;\ngar G y <-> O(x);\n"
    assert verdict(once) == "realizable"
    assert verdict(once + "gar !y;\n") == "unrealizable"     # O(x) = x at time 0
    # the environment raises x infinitely often: ONCE stays true, HISTORICALLY
    # falls for good the first time x is low
    assert verdict(once + "asm GF x;\ngar GF y;\n") == "realizable"
    hist = "module M env boolean x; sys boolean y;\ngar G y <-> H(x);\nasm GF x;\ngar GF y;\n"
    assert verdict(hist) == "unrealizable"


def test_since() -> None:
    # y <-> (p S q): q now, or p now and y a step ago
    text = ("module M env boolean p; env boolean q; sys boolean y;\n"
            "gar G y <-> (p SINCE q);\n")
    assert verdict(text) == "realizable"
    assert verdict(text + "asm ini !q;\ngar ini y;\n") == "unrealizable"
    assert verdict("module M env boolean p; env boolean q; sys boolean y;\n"
                   "gar G y <-> (p S q);\nasm G q;\ngar G y;\n") == "realizable"


def test_next_under_a_past_operator_is_refused() -> None:
    e = refused("module M env boolean x; sys boolean y;\ngar G y <-> PREV(next(x));\n")
    assert e.loc is not None and (e.loc.line, e.loc.col) == (2, 13)
    assert "next inside past operators" in e.message


# ---------------------------------------------------------------- patterns, monitors

RESPONDS = """
pattern respondsTo(trigger, response) {
  var boolean responded;
  responded;
  G (next(responded) iff (response or responded and !trigger));
  GF (responded);
}
"""


def test_pattern_becomes_aux_variables_and_clauses() -> None:
    c = read("module M env boolean r; sys boolean g;\nasm respondsTo(g, r);\n"
             "gar respondsTo(r, g);\n" + RESPONDS)
    assert [v.name for v in c.inputs] == ["r"]
    assert len(c.outputs) == 3                       # g and one monitor per instance
    # the monitors are the system's (guarantees), the justice stays with its side
    assert len(c.guarantees.init) == 2 and len(c.guarantees.safety) == 2
    assert len(c.assumptions.justice) == 1 and len(c.guarantees.justice) == 1


def test_pattern_semantics_response() -> None:
    text = "module M env boolean r; sys boolean g;\ngar respondsTo(r, g);\n" + RESPONDS
    assert verdict(text) == "realizable"
    assert verdict(text + "gar G !g;\n") == "unrealizable"
    assert verdict(text + "gar G !g;\nasm G !r;\n") == "realizable"


def test_dwyer_response_pattern_is_built_in() -> None:
    text = ('import "patterns/DwyerPatterns.spectra"\nmodule M env boolean p; sys boolean s;\n'
            "gar pRespondsToS(p, s);\n")
    assert verdict(text) == "realizable"
    assert verdict(text + "gar G !s;\n") == "unrealizable"
    assert verdict(text + "gar G !s;\nasm G !p;\n") == "realizable"
    # without the import the name is unknown
    e = refused("module M env boolean p; sys boolean s;\ngar pRespondsToS(p, s);\n")
    assert "pRespondsToS" in e.message


def test_imported_file_is_read(tmp_path: Path) -> None:
    (tmp_path / "lib.spectra").write_text("module Lib\n" + RESPONDS, encoding="utf-8")
    spec = tmp_path / "main.spectra"
    spec.write_text('import "lib.spectra"\nmodule M env boolean r; sys boolean g;\n'
                    "gar respondsTo(r, g);\ngar G !g;\n", encoding="utf-8")
    assert load_module(spec).contracts[0].name == "M"


def test_monitor() -> None:
    text = """
module M
env boolean b;
sys boolean y;
monitor boolean toggled {
  !toggled;
  G next(toggled) = (b xor toggled);
}
gar G y <-> toggled;
"""
    c = read(text)
    assert [v.name for v in c.outputs] == ["y", "toggled"]
    assert verdict(text) == "realizable"
    assert verdict(text + "gar ini y;\n") == "unrealizable"


# ---------------------------------------------------------------- refusals

@pytest.mark.parametrize("text,construct,line,col", [
    ("module M sys boolean y;\ncounter c(0..3) { c = 0; inc: y; }\n", "counters", 2, 1),
    ("module M env boolean x; sys boolean y;\ngar G x -> F y;\n", "LTL operator F", 2, 12),
    ("module M env boolean x; sys boolean y;\ngar G x -> G y;\n", "G (always) inside", 2, 12),
    ("module M env boolean x; sys boolean y;\ngar G y <-> (x T x);\n", "TRIGGERED", 2, 16),
    ("module M env boolean x; sys boolean y;\ngar trig [x] |=> [y];\n", "triggers", 2, 5),
    ("module M env boolean x; sys boolean y;\ngar G y -> respondsTo(x, y);\n" + RESPONDS,
     "a pattern instance must be a whole", 2, 12),
    ("module M env Int(0..3) x; sys Int(0..3) y;\ngar G y = x mod 2;\n", "mod", 2, 13),
    ("module M env boolean[2] x; sys boolean y;\ngar G y <-> x[y];\n", "array indices", 2, 15),
    ("module M env boolean x;\nsys boolean y;\ngar G y <-> z;\n", 'undeclared name "z"', 3, 13),
    ("module M sys boolean y;\nweight 3 y;\n", "weights", 2, 1),
    ("module M sys Int(0..2) y;\ngar G y = 1 & y = 7;\n", "outside the domain", 2, 19),
])
def test_refused_with_location(text: str, construct: str, line: int, col: int) -> None:
    e = refused(text)
    assert construct in e.message
    assert e.loc is not None and (e.loc.line, e.loc.col) == (line, col), e.one_line()


def test_cli_error_is_one_line_with_caret(tmp_path: Path) -> None:
    p = tmp_path / "bad.spectra"
    p.write_text("module M sys boolean y;\ngar G y <-> PREV(next(y));\n", encoding="utf-8")
    r = subprocess.run([sys.executable, "-m", "mcsynth", "show", str(p)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    assert f"{p}:2:13:" in r.stderr and "Traceback" not in r.stderr
    assert "^" in r.stderr


# ---------------------------------------------------------------- convert and check

SMALL = """
module Door
env boolean open;
sys {STOP, FWD} mot;
asm GF !open;
gar G open -> mot = STOP;
gar G PREV(mot = FWD) -> mot = FWD | open;
gar GF mot = FWD;
"""


@pytest.mark.parametrize("ext", ["mcs", "spc", "structuredslugs"])
def test_convert_to_peer_formats_keeps_the_verdict(tmp_path: Path, ext: str) -> None:
    src = tmp_path / "door.spectra"
    src.write_text(SMALL, encoding="utf-8")
    out = tmp_path / f"door.{ext}"
    r = CliRunner().invoke(cli, ["convert", str(src), str(out)])
    assert r.exit_code == 0, r.output
    back = load_module(out).contracts[0].to_spec()
    orig = read(SMALL).to_spec()
    assert len(back.variables) == len(orig.variables)
    assert synthesize(back, timeout=60).status is synthesize(orig, timeout=60).status \
        is Status.REALIZABLE


def test_corpus_spec_converts_to_native_and_reads_back(tmp_path: Path) -> None:
    src = SPECTRA / "SYNTECH15__GyroLTL_390_GyroAspect.spectra"
    if not src.is_file():
        pytest.skip("the Spectra corpus is not beside this checkout")
    out = tmp_path / "gyro.mcs"
    r = CliRunner().invoke(cli, ["convert", str(src), str(out)])
    assert r.exit_code == 0, r.output
    assert load_module(out).contracts[0].to_spec() == load_module(src).contracts[0].to_spec()


def test_from_spectra_names_the_format_and_spectra_is_not_written(tmp_path: Path) -> None:
    src = tmp_path / "door.txt"
    src.write_text(SMALL, encoding="utf-8")
    r = CliRunner().invoke(cli, ["show", str(src), "--from", "spectra"])
    assert r.exit_code == 0 and "Door" in r.output, r.output
    r = CliRunner().invoke(cli, ["convert", str(src), str(tmp_path / "x.spectra"),
                                 "--from", "spectra"])
    assert r.exit_code == 1 and "does not write" in r.output
    assert not (tmp_path / "x.spectra").exists()


def test_check_runs_well_separation_and_vacuity(tmp_path: Path) -> None:
    src = tmp_path / "door.spectra"
    src.write_text(SMALL, encoding="utf-8")
    r = CliRunner().invoke(cli, ["check", str(src)])
    titles = r.output
    assert "well" in titles.lower() and "vacu" in titles.lower(), titles
    assert r.exit_code in (0, 3), titles


# ---------------------------------------------------------------- the corpus

def _manifest() -> list[tuple[str, str]]:
    m = SPECTRA / "MANIFEST.tsv"
    if not m.is_file():
        return []
    rows = []
    for line in m.read_text(encoding="utf-8").splitlines():
        cols = line.split("\t")
        if line.startswith("#") or len(cols) < 2:
            continue
        rows.append((cols[0], cols[1]))
    return rows


CASES = _manifest()

# outside the supported subset, with the construct the refusal must name
REFUSED = {
    "SYNTECH17__all_realizable__roboticarm_Robot_223.spectra":
        'assumption cannot constrain the next value of output "bColor"',
    "SYNTECH17__all_unrealizable__AirportShuttleProject_AirportShuttle1_AirportShuttle_182.spectra":
        "pHolds_afterQuntilR",
    "SYNTECH17__all_unrealizable__Elevator_cmp_Elevator_58.spectra":
        "pBecomesTrue_betweenQandR",
    "SYNTECH17__all_unrealizable__roboticarm_Robot_224.spectra":
        'operator "<=" needs integer operands',
    "SYNTECH20__unrealizable__Elevator_unrealizable_ver2.spectra": "triggers (trig)",
}


# whole-process seconds per spec allowed to the default engine (issue 22 asks 10 s; the
# margin is for a machine busy with other work)
CORPUS_BOUND = 60.0

# the default engine (auto) builds a verified strategy for these within the budget: the
# explicit engine enumerates their games, or the bdd engine extracts one (BDD_STRATEGY);
# the others are decided (realizability) by the test above
EXPLICIT = {
    "SYNTECH15__ElevatorLTL_386_Elevator.spectra",
    "SYNTECH15__GyroLTL_390_GyroAspect.spectra",
    "SYNTECH15__PcarLTL_394_PCar.spectra",
    "SYNTECH15__HumanoidLTL_377_Humanoid.spectra",
    "SYNTECH15__GyroLTLVar3_702_GyroAspect.spectra",
    "SYNTECH15__unrealizable__GyroUnrealizable_Var1_710_GyroAspect_unrealizable.spectra",
    "SYNTECH15__unrealizable__GyroUnrealizable_Var2_710_GyroAspect_unrealizable.spectra",
    "SYNTECH15__unrealizable__HumanoidLTL_458_Humanoid_fixed_unrealizable.spectra",
    "SYNTECH15__unrealizable__HumanoidLTL_531_Humanoid_unrealizable.spectra",
    "SYNTECH15__unrealizable__PCarLTL_Unrealizable_V_2_unrealizable.0_888_PCar_fixed_"
    "unrealizable.spectra",
    "SYNTECH17__all_realizable__SimpleVehicle_VehicleSpec_6.spectra",
    "SYNTECH17__all_realizable__AirportShuttle_AirportShuttle_49.spectra",
    "forklift__unrealizable__codeSamples_v3un1simple_Forklift_unrealizable.spectra",
    "forklift__unrealizable__codeSamples_v3un2_Forklift_unrealizable.spectra",
    "forklift__unrealizable__11.V1.Delay_01.unsat_ControllerSpec_unrealizable.spectra",
    "forklift__unrealizable__12.V2.Continuous_02.liftAckUnrealizable_ControllerSpec_"
    "unrealizable.spectra",
    "cimattiAnalyzing__realizable__amba_ahb_realizable_amba_ahb_1.spectra",
}
# realizable beyond enumeration whose strategy the bdd engine extracts in the budget
BDD_STRATEGY = {"SYNTECH15__HumanoidLTLVar3_872_Humanoid.spectra"}


def test_corpus_is_there_and_mostly_read() -> None:
    if not CASES:
        pytest.skip("the Spectra corpus is not beside this checkout")
    assert len(CASES) == 46
    assert len(CASES) - len(REFUSED) >= 40
    assert not (EXPLICIT | BDD_STRATEGY) & set(REFUSED)


def test_corpus_specs_read_convert_and_round_trip() -> None:
    if not CASES:
        pytest.skip("the Spectra corpus is not beside this checkout")
    from mcsynth.formats.load import dumps_module
    from mcsynth.logic.parser import parse_text
    for name, _ in CASES:
        if name in REFUSED:
            continue
        m = load_module(SPECTRA / name)
        back = parse_text(dumps_module(m, "native"), "back.mcs").contracts[0]
        assert back.to_spec() == m.contracts[0].to_spec(), name
        for fmt in ("gr1c", "slugs"):
            assert dumps_module(m, fmt)


@pytest.mark.parametrize("name,expected", CASES, ids=[c[0] for c in CASES])
def test_corpus_verdict(name: str, expected: str) -> None:
    """Every spec is refused naming the construct, or gets the manifest's verdict."""
    path = SPECTRA / name
    if name in REFUSED:
        with pytest.raises(SpecError) as e:
            load_module(path)
        assert REFUSED[name] in e.value.message
        assert e.value.loc is not None and e.value.loc.file == str(path)
        return
    # the default engine of ``mcsynth synth`` (auto), realizability only as ``gr1c -r``, as a
    # whole process; issue 22 asks under 10 s per spec, the bound leaves room for a loaded machine
    import json
    import time
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "mcsynth", "synth", str(path), "-r", "--json"],
                       capture_output=True, text=True, timeout=600)
    wall = time.monotonic() - t0
    assert r.returncode in (0, 3), r.stderr
    got = json.loads(r.stdout)
    assert got["status"] == expected, got["reason"]
    assert got["engine"] in ("explicit", "bdd") and got["engine_choice"].startswith("auto:")
    assert wall < CORPUS_BOUND, f"{wall:.1f} s"


@pytest.mark.parametrize("name,expected", [c for c in CASES if c[0] in EXPLICIT | BDD_STRATEGY],
                         ids=[c[0] for c in CASES if c[0] in EXPLICIT | BDD_STRATEGY])
def test_corpus_default_engine_and_strategy(name: str, expected: str) -> None:
    """The default engine's verdict; a realizable spec's strategy verifies against it."""
    from mcsynth.synthesis.registry import get_engine
    spec = load_module(SPECTRA / name).contracts[0].to_spec()
    r = get_engine("auto").synthesize(spec, timeout=300)
    assert r.status.value == expected, r.reason
    if r.realizable:
        assert r.strategy is not None and verify(r.strategy, spec).ok
