"""The input contract of ``python -m assembly.run``: every hostile scenario file or argument
exits with status 2, prints ONE line (argparse's usage block for argument errors) naming
the key, and no traceback; nothing runs. Defaults of a minimal scenario are exactly the
documented table, and the README's table is the one generated from the declarations.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from assembly import mission as mission_mod
from assembly import run as run_mod
from assembly.scenario import (
    MAX_DURATION_S,
    SCENARIO_DIR,
    SECTIONS,
    ScenarioError,
    load_scenario,
    scenario_key_table,
)
from simbase.schema import file_key, section_fields

REPO = Path(__file__).resolve().parents[1]
PAPER = (SCENARIO_DIR / "paper.toml").read_text()


def edit(old: str, new: str) -> str:
    assert old in PAPER, old
    return PAPER.replace(old, new, 1)


def add(section: str, line: str) -> str:
    """The paper scenario with ``line`` added at the top of ``[section]`` (or a new section)."""
    head = f"[{section}]"
    if head + " " in PAPER or head + "\n" in PAPER:
        i = PAPER.index(head)
        j = PAPER.index("\n", i) + 1
        return PAPER[:j] + line + "\n" + PAPER[j:]
    return PAPER + f"\n{head}\n{line}\n"


FAULT = "\n[[faults]]\naircraft = {a}\nt_s = {t}\n"  # one [[faults]] table appended to the paper scenario

# (id, scenario text or bytes, extra arguments, text the message must contain)
SCENARIO_CASES = [
    ("g1-not-a-list", edit("g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3], [3, 1]]", "g1_edges = 5"), [],
     "g1_edges"),
    ("apf-not-a-table", PAPER.replace("[apf]", "[apf_old]").replace("[scenario]", "apf = 5\n[scenario]"), [],
     "[apf]"),
    ("inner-loop-a-list", "inner_loop = [1]\n" + PAPER.replace("[inner_loop]", "[inner_loop_x]"), [],
     "[inner_loop]"),
    ("climb-0", edit("max_climb_angle_deg = 5.0", "max_climb_angle_deg = 0"), [], "max_climb_angle_deg"),
    ("climb-95", edit("max_climb_angle_deg = 5.0", "max_climb_angle_deg = 95"), [], "max_climb_angle_deg"),
    ("duration-1e12", edit("duration_s = 450.0", "duration_s = 1e12"), [], "duration_s"),
    ("duration-0", edit("duration_s = 450.0", "duration_s = 0"), [], "duration_s"),
    ("altitude-0-jsbsim", edit("[-9000.0, -500.0, 3000.0]", "[-9000.0, -500.0, 0.0]"), ["--fdm", "jsbsim"],
     "position_m[0][2]"),
    ("altitude-below-0", edit("[-9000.0, -500.0, 3000.0]", "[-9000.0, -500.0, -100.0]"), [],
     "position_m[0][2]"),
    ("altitude-too-high", edit("[7000.0, 6000.0, 3000.0]", "[7000.0, 6000.0, 9000.0]"), [],
     "position_m[3][2]"),
    ("aero-k-bool", edit("aero_k = 1.5", "aero_k = true"), [], "aero_k"),
    ("aero-k-string", edit("aero_k = 1.5", 'aero_k = "x"'), [], "aero_k"),
    ("aero-k-axis", edit("aero_k = 1.5", "aero_k = { drag = 1.2, lift = \"a\" }"), [], "aero_k.lift"),
    ("aero-k-unknown-axis", edit("aero_k = 1.5", "aero_k = { thrust = 1.2 }"), [], "aero_k.thrust"),
    ("w1-on-string", edit("w1_on = true", 'w1_on = "yes"'), [], "w1_on"),
    ("fixed-bool", edit("fixed = { 2 = 2, 3 = 3 }", "fixed = { 2 = true }"), [], "fixed"),
    ("fixed-out-of-range", edit("fixed = { 2 = 2, 3 = 3 }", "fixed = { 7 = 2 }"), [], "fixed.7"),
    ("fixed-same-point", edit("fixed = { 2 = 2, 3 = 3 }", "fixed = { 2 = 2, 3 = 2 }"), [], "fixed"),
    ("bank-95", edit("bank_limit_deg = 40.0", "bank_limit_deg = 95"), [], "bank_limit_deg"),
    ("k-psi-phi-duplicate", add("inner_loop", "k_psi_phi = 6.0"), [], "K_psi_phi"),
    ("model-f16", edit('model = "a4"', 'model = "f16"'), [], "model"),
    ("heading-vs-track", edit("heading_deg = 0.0", "heading_deg = 90.0"), [], "heading_deg"),
    ("zmax-above-spacing", edit("z_max_m = 900.0", "z_max_m = 950.0"), [], "z_max_m"),
    ("zmax-above-rc", edit("comm_radius_m = 1800.0", "comm_radius_m = 850.0"), [], "z_max_m"),
    ("zmin-above-zmax", edit("z_min_m = 150.0", "z_min_m = 950.0"), [], "z_max_m"),
    ("vmin-above-vmax", edit("V_min_mps = 130.0", "V_min_mps = 180.0"), [], "V_max_mps"),
    ("vmax-outside-envelope", edit("V_max_mps = 170.0", "V_max_mps = 300.0"), [], "V_max_mps"),
    ("track-b-equals-a", edit("track_point_b_m = [95000.0, 0.0, 3000.0]",
                              "track_point_b_m = [5000.0, 0.0, 3000.0]"), [], "track_point_b_m"),
    ("unknown-section", PAPER + "\n[bogus]\nx = 1\n", [], "[bogus]"),
    # aircraft 3 500 m east of aircraft 1, head-on: they would pass within z_min 1.7 s after the start
    ("start-in-conflict", edit("[-10000.0, -1000.0, 3000.0]", "[-9000.0, 0.0, 3000.0]").replace(
        "yaw_deg = [100.0, 45.0, -45.0, 150.0, -150.0]", "yaw_deg = [90.0, 45.0, -90.0, 150.0, -150.0]"), [],
     "yaw_deg[2]"),
    ("unknown-key", add("apf", "bee = 3.0"), [], "bee"),
    ("yaw-wrong-length", edit("yaw_deg = [100.0, 45.0, -45.0, 150.0, -150.0]", "yaw_deg = [100.0, 45.0]"), [],
     "yaw_deg"),
    ("speed-bool-entry", edit("speed_mps = [150.0, 150.0, 150.0, 150.0, 150.0]",
                              "speed_mps = [150.0, 150.0, true, 150.0, 150.0]"), [], "speed_mps[2]"),
    ("position-string", edit("[-9000.0, -500.0, 3000.0]", '[-9000.0, "a", 3000.0]'), [], "position_m[0][1]"),
    ("position-nan", edit("[-9000.0, -500.0, 3000.0]", "[-9000.0, nan, 3000.0]"), [], "position_m[0][1]"),
    ("position-2-columns", edit("[-9000.0, -500.0, 3000.0]", "[-9000.0, -500.0]"), [], "position_m"),
    ("start-too-close", edit("[-10000.0, -1000.0, 3000.0]", "[-10000.0, 1050.0, 3000.0]"), [],
     "position_m[2]"),
    ("speed-outside-vmin-vmax", edit("speed_mps = [150.0, 150.0, 150.0, 150.0, 150.0]",
                                     "speed_mps = [150.0, 150.0, 150.0, 150.0, 175.0]"), [], "speed_mps[4]"),
    ("control-not-divisor", edit("control_hz = 40", "control_hz = 50"), [], "control_hz"),
    ("fdm-hz-float", edit("fdm_hz = 120", "fdm_hz = 120.5"), [], "fdm_hz"),
    ("g1-not-connected", edit("g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3], [3, 1]]",
                              "g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3]]"), [], "g1_edges"),
    ("g1-out-of-range", edit("g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3], [3, 1]]",
                             "g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3], [3, 9]]"), [], "g1_edges[4]"),
    ("g1-unknown-generator", edit("g1_edges = [[1, 2], [2, 4], [4, 5], [5, 3], [3, 1]]", 'g1_edges = "star"'),
     [], "g1_edges"),
    ("allocation-method", edit('method = "paper"            # "paper"',
                               'method = "greedy"            # "paper"'), [], "method"),
    ("seed-negative", edit("seed = 1", "seed = -1"), [], "seed"),
    ("seed-float", edit("seed = 1", "seed = 1.5"), [], "seed"),
    ("name-number", edit('name = "paper"', "name = 5"), [], "name"),
    ("loss-probability-1", edit("loss_probability = 0.2", "loss_probability = 1.0"), [], "loss_probability"),
    ("comm-radius-negative", edit("comm_radius_m = 1800.0", "comm_radius_m = -1.0"), [], "comm_radius_m"),
    ("K1-short", add("inner_loop", "K1 = [1.0, 2.0]"), [], "K1"),
    ("eso-mu-above-1", add("inner_loop", "eso_mu = [0.5, 0.5, 0.25, 2.0]"), [], "eso_mu[3]"),
    ("duplicate-offsets", edit("[-3000.0, 3000.0, 0.0],\n]", "[-3000.0, -3000.0, 0.0],\n]"), [],
     "loose_offsets_m[4]"),
    ("tight-offsets-4-rows", edit("  [-1300.0, 1300.0, 100.0],\n]", "]"), [], "tight_offsets_m"),
    ("heading-string", edit("heading_deg = 0.0", 'heading_deg = "north"'), [], "heading_deg"),
    ("gains-negative", edit("K_V = 0.2", "K_V = -0.2"), [], "K_V"),
    ("deg-and-rad-both", add("dubins", "bank_limit_rad = 0.5"), [], "bank_limit"),
    # [[faults]] (losing an aircraft): aircraft in 1..N, a time inside the run, one fault per
    # aircraft, at least two survivors, declared keys only, and [loss] against the rates
    ("fault-aircraft-0", PAPER + FAULT.format(a=0, t=100.0), [], "[[faults]][0] aircraft"),
    ("fault-aircraft-6", PAPER + FAULT.format(a=6, t=100.0), [], "[[faults]][0] aircraft"),
    ("fault-aircraft-float", PAPER + FAULT.format(a=2.5, t=100.0), [], "[[faults]][0] aircraft"),
    ("fault-t-0", PAPER + FAULT.format(a=2, t=0.0), [], "[[faults]][0] t_s"),
    ("fault-t-after-run", PAPER + FAULT.format(a=2, t=450.0), [], "[[faults]][0] t_s"),
    ("fault-t-string", PAPER + FAULT.format(a=2, t='"soon"'), [], "[[faults]][0] t_s"),
    ("fault-kind-unknown", PAPER + FAULT.format(a=2, t=100.0) + 'kind = "fire"\n', [], "[[faults]][0] kind"),
    ("fault-unknown-key", PAPER + FAULT.format(a=2, t=100.0) + "when = 3\n", [], "[[faults]][0] when"),
    ("fault-t-missing", PAPER + "\n[[faults]]\naircraft = 2\n", [], "[[faults]][0] t_s"),
    ("fault-twice-same-aircraft", PAPER + FAULT.format(a=2, t=100.0) + FAULT.format(a=2, t=200.0), [],
     "[[faults]][1] aircraft"),
    ("faults-one-survivor", PAPER + "".join(FAULT.format(a=a, t=100.0) for a in (1, 2, 3, 4)), [],
     "[[faults]][3] aircraft"),
    ("faults-not-tables", "faults = [1, 2]\n" + PAPER, [], "[[faults]][0]"),
    ("faults-a-table", "faults = { aircraft = 2 }\n" + PAPER, [], "[[faults]]"),
    ("fault-after-duration-arg", PAPER + FAULT.format(a=2, t=300.0), ["--duration", "200"],
     "[[faults]][0] t_s"),
    ("loss-timeout-too-short", PAPER + FAULT.format(a=2, t=100.0) + "\n[loss]\nheartbeat_timeout_s = 0.5\n",
     [], "heartbeat_timeout_s"),
    ("loss-period-not-steps", PAPER + FAULT.format(a=2, t=100.0) + "\n[loss]\nheartbeat_period_s = 0.25\n",
     [], "heartbeat_period_s"),
    ("loss-slot-rule", add("loss", 'slot_rule = "shuffle"'), [], "slot_rule"),
    ("no-aircraft", "[scenario]\nduration_s = 10.0\n", [], "[aircraft]"),
    ("empty-file", "", [], "[aircraft]"),
    ("not-toml", '{"scenario": {"duration_s": 10}}', [], "not valid TOML"),
    ("binary", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", [], "not a text file"),
]

ARG_CASES = [  # (id, arguments, text the message must contain)
    ("duration-inf", ["--duration", "inf"], "--duration"),
    ("duration-nan", ["--duration", "nan"], "--duration"),
    ("duration-negative", ["--duration", "-5"], "--duration"),
    ("duration-too-long", ["--duration", str(2 * MAX_DURATION_S)], "--duration"),
    ("duration-word", ["--duration", "long"], "--duration"),
    ("seed-negative", ["--seed", "-1"], "--seed"),
    ("fdm-unknown", ["--fdm", "xplane"], "--fdm"),
    ("topology-unknown", ["--topology", "ring"], "--topology"),
    ("scenario-missing", ["--scenario", "no-such-scenario"], "no-such-scenario"),
    ("scenario-folder", ["--scenario", str(SCENARIO_DIR)], "folder"),
]


@pytest.fixture
def no_run(monkeypatch):
    """Any case that got past the checks would fly: make that an immediate failure."""
    def fail(*a, **k):
        raise AssertionError("a hostile input got through to the run")

    monkeypatch.setattr(mission_mod.Mission, "run", fail)


def _assert_one_line_error(err: str, key: str):
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if lines and lines[0].startswith("usage:"):  # argparse: the usage block, then one error line
        assert lines[-1].startswith("python -m assembly.run: error:"), err
        assert key in lines[-1], err
    else:
        assert len(lines) == 1, err
        assert lines[0].startswith("error: ") and key in lines[0], err


@pytest.mark.parametrize("case", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_hostile_scenario_files_exit_2_with_one_line_naming_the_key(case, tmp_path, capsys, no_run):
    name, content, args, key = case
    path = tmp_path / f"{name}.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    code = run_mod.main(["--fdm", "analytic", "--scenario", str(path), "--out", str(tmp_path / "out"),
                         "--quiet", *args])
    err = capsys.readouterr().err
    assert code == 2, err
    _assert_one_line_error(err, key)
    assert str(path) in err  # the file is named


@pytest.mark.parametrize("case", ARG_CASES, ids=[c[0] for c in ARG_CASES])
def test_hostile_arguments_exit_2_before_anything_runs(case, tmp_path, capsys, no_run):
    name, args, key = case
    try:
        code = run_mod.main(["--fdm", "analytic", "--out", str(tmp_path / "out"), "--quiet", *args])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    _assert_one_line_error(err, key)


def test_out_naming_an_existing_file_is_rejected_before_the_run(tmp_path, capsys, no_run):
    f = tmp_path / "results.txt"
    f.write_text("keep me")
    assert run_mod.main(["--fdm", "analytic", "--out", str(f), "--quiet"]) == 2
    _assert_one_line_error(capsys.readouterr().err, "--out")
    assert f.read_text() == "keep me"


@pytest.mark.parametrize("content, key", [
    (b"\x00\x01\x02binary\xff", "not a text file"),
    (b"", "[aircraft]"),
    (b"this is not toml at all = = =", "not valid TOML"),
])
def test_hostile_files_through_the_real_process_have_no_traceback(tmp_path, content, key):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    proc = subprocess.run([sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--scenario", str(path),
                           "--out", str(tmp_path / "o"), "--quiet"],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 2
    _assert_one_line_error(proc.stderr, key)


def test_duration_inf_through_the_real_process(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "assembly.run", "--fdm", "analytic", "--duration", "inf",
                           "--out", str(tmp_path / "o"), "--quiet"],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 2
    _assert_one_line_error(proc.stderr, "--duration")


def test_the_hostile_set_covers_at_least_forty_inputs():
    assert len(SCENARIO_CASES) + len(ARG_CASES) + 1 >= 40


# ---------------------------------------------------------------------------- defaults
def _table_rows(text: str) -> dict:
    """{(section, key): default cell} of the README's scenario table."""
    start, end = "<!-- scenario-keys:start -->", "<!-- scenario-keys:end -->"
    block = text[text.index(start) + len(start): text.index(end)]
    rows = {}
    for line in block.splitlines():
        if not line.startswith("| `["):
            continue
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        rows[(cells[0].strip("`[]"), cells[1].strip("`"))] = cells[5]
    return rows


def test_readme_scenario_table_is_the_generated_one():
    text = (REPO / "README.md").read_text()
    start, end = "<!-- scenario-keys:start -->", "<!-- scenario-keys:end -->"
    assert text[text.index(start) + len(start): text.index(end)] == "\n" + scenario_key_table()


def test_a_minimal_scenario_gets_exactly_the_documented_defaults(tmp_path):
    """Only [aircraft]: every other value must be the README table's default."""
    p = tmp_path / "minimal.toml"
    p.write_text(
        "[aircraft]\nposition_m = [[0.0, 0.0, 3000.0], [-1500.0, 0.0, 3000.0], [-3000.0, 0.0, 3000.0],"
        " [-4500.0, 0.0, 3000.0], [-6000.0, 0.0, 3000.0]]\nyaw_deg = [0.0, 0.0, 0.0, 0.0, 0.0]\n"
        "speed_mps = [150.0, 150.0, 150.0, 150.0, 150.0]\n")
    sc = load_scenario(p)
    rows = _table_rows((REPO / "README.md").read_text())
    checked = 0
    for section, cls in SECTIONS.items():
        obj = sc.run if section == "scenario" else getattr(sc, section)
        for f in section_fields(cls):
            key = file_key(f)
            if (section, key) not in rows:
                assert section == "inner_loop" and key == "k_psi_phi"  # documented under [gains]
                continue
            cell = rows[(section, key)]
            if not cell.startswith("`"):
                continue  # a derived default, checked below
            want = tomllib.loads(f"v = {cell.strip('`')}")["v"]
            got = getattr(obj, f.name)
            if f.metadata.get("file_unit") == "deg":
                got = np.degrees(got)
            if isinstance(want, (bool, str)) or want == {}:
                assert got == want, (section, key)
            else:
                np.testing.assert_allclose(np.asarray(got, dtype=float), np.asarray(want, dtype=float),
                                           rtol=1e-6, err_msg=f"[{section}] {key}")
            checked += 1
    assert checked > 100
    # the derived defaults, by their documented rules
    assert sc.name == "minimal"
    f = sc.formation
    assert f.track_point_a_m == f.reference_point_m
    np.testing.assert_allclose(f.track_point_b_m, np.add(f.reference_point_m, (f.track_length_m, 0.0, 0.0)))
    paper = load_scenario("paper").formation
    # the generated V: the paper's
    np.testing.assert_allclose(f.loose_offsets_m, paper.loose_offsets_m, atol=1e-9)
    np.testing.assert_allclose(f.tight_offsets_m, paper.tight_offsets_m, atol=1e-9)
    assert sc.g1_edges == ((1, 2), (2, 4), (4, 5), (5, 3), (3, 1))
    assert sc.inner_loop_gains().k_psi_phi == sc.gains.K_psi_phi


def test_code_defaults_are_the_documented_choices():
    """The values the README's interpretation section states for the project's choices."""
    sc = load_scenario("paper")
    from assembly.apf import ApfParams
    from assembly.scenario import Gains

    assert ((ApfParams().b, ApfParams().c_m, ApfParams().z_min_m, ApfParams().z_max_m)
            == (1e5, 300.0, 150.0, 900.0))
    assert (Gains().K_psi, Gains().K_x) == (1.0, 0.05)
    assert sc.apf == ApfParams() and sc.gains == Gains()


def test_overrides_and_errors_name_the_dotted_key(tmp_path):
    sc = load_scenario("paper", {"apf.b": 2e5, "aircraft.position_m[0][0]": -9100.0,
                                 "disturbance.aero_k": {"drag": 1.2}})
    assert sc.apf.b == 2e5 and sc.aircraft.position_m[0, 0] == -9100.0
    assert sc.disturbance.aero_scale == {"drag": 1.2, "side": 1.0, "lift": 1.0, "roll": 1.0, "pitch": 1.0,
                                         "yaw": 1.0}
    with pytest.raises(ScenarioError, match=r"\[bogus\]"):
        load_scenario("paper", {"bogus.x": 1})
    with pytest.raises(ScenarioError, match="index 9"):
        load_scenario("paper", {"aircraft.position_m[9][0]": 1.0})
    with pytest.raises(ScenarioError, match=r"\[apf\] b = -1: expected"):
        load_scenario("paper", {"apf.b": -1.0})
    assert math.isfinite(sc.duration_s)


def test_a_bad_override_is_named_as_the_override_not_the_file():
    """A ``--set`` mistake names the override; a mistake in the file still names the file alone."""
    for over, key in (({"comms.latency": 1.0}, r"\[comms\] latency: unknown key"),
                      ({"comms.latency_s": -1.0}, r"\[comms\] latency_s = -1: expected"),
                      ({"aircraft.position_m[0][0]": float("nan")}, r"\[aircraft\] position_m")):
        with pytest.raises(ScenarioError) as exc:
            load_scenario("paper", over)
        msg = str(exc.value)
        name = next(iter(over))
        assert msg.startswith(f"override {name} = ") and "(on " in msg and re.search(key, msg), msg
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper", {"bogus.x": 1})
    assert str(exc.value).startswith("override (on ")
    with pytest.raises(ScenarioError) as exc:  # another key's mistake is not blamed on the override
        load_scenario("paper", {"apf.b": 2e5, "comms.latency_s": -1.0})
    assert str(exc.value).startswith("override comms.latency_s = ")
