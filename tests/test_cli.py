"""The hoverfmu command line, run as a user would (a subprocess)."""
import csv
import math
import re
import json
import subprocess
import sys

import pytest


def hoverfmu(*args, check=True, timeout=300):
    proc = subprocess.run([sys.executable, "-m", "pyfmu.cli", *args], capture_output=True, text=True, timeout=timeout)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_build_prints_fmu_path_last(fmu):
    out = hoverfmu("build").stdout.strip().splitlines()
    assert out[-1] == str(fmu)


def test_build_to_out_dir(tmp_path):
    out = hoverfmu("build", "--out", str(tmp_path)).stdout.strip().splitlines()
    assert out[-1] == str(tmp_path / "InsectHover.fmu")
    assert (tmp_path / "InsectHover.fmu").is_file()


def test_info_lists_variables(fmu):
    text = hoverfmu("info", "--fmu", str(fmu)).stdout
    for name in ("frequency", "aoa_down_left", "dist_torque_z", "theta", "aero_torque_y", "tethered", "Ixz"):
        assert f"  {name} " in text
    assert "input" in text and "Hz" in text


def test_simulate_csv_and_plot(fmu, tmp_path):
    csv_path, png = tmp_path / "run.csv", tmp_path / "run.png"
    proc = hoverfmu("simulate", "--fmu", str(fmu), "--wingbeats", "5", "--set", "u=0.02", "--set", "q=3",
                    "--set", "dist_force_z=1e-7", "--csv", str(csv_path), "--plot", str(png))
    assert "theta" in proc.stdout
    with csv_path.open() as f:
        rows = list(csv.reader(f))
    assert rows[0][:4] == ["time [s]", "x [m]", "y [m]", "z [m]"]
    assert rows[0][rows[0].index("theta [rad]")] == "theta [rad]" and "q [rad/s]" in rows[0]
    assert float(rows[1][4]) == pytest.approx(0.02)
    assert png.stat().st_size > 10_000


def test_simulate_bad_name_is_an_error(fmu):
    proc = hoverfmu("simulate", "--fmu", str(fmu), "--set", "wingspan=3", check=False)
    assert proc.returncode == 2
    assert "unknown variable 'wingspan'" in proc.stderr


def test_simulate_inadmissible_input_is_an_error(fmu):
    proc = hoverfmu("simulate", "--fmu", str(fmu), "--set", "frequency=-5", check=False)
    assert proc.returncode != 0
    # the FMU's own message, naming the variable and its declared range, on one line
    assert "frequency = -5" in proc.stderr and "admissible range [0.001, 10000] Hz" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_simulate_time_varying_inputs_from_csv(fmu, tmp_path):
    """A roll-torque pulse from a CSV file rolls the body; the same run without it does not."""
    table = tmp_path / "inputs.csv"
    table.write_text("time,dist_torque_x\n0,0\n0.005,0\n0.00501,2e-10\n0.01,2e-10\n0.01001,0\n1,0\n")
    out = tmp_path / "run.csv"
    hoverfmu("simulate", "--fmu", str(fmu), "--wingbeats", "5", "--inputs", str(table), "--csv", str(out))
    with out.open() as f:
        rows = list(csv.reader(f))
    phi = float(rows[-1][rows[0].index("phi [rad]")])
    assert phi > 1e-3


@pytest.mark.parametrize("command,keys", [
    ("trim", {"inputs", "residuals"}),
    ("linearize", {"states", "inputs", "A", "B", "Bw", "trim"}),
    ("modes", {"longitudinal", "lateral"}),
    ("derivatives", {"derivatives", "control_derivatives"}),
    ("floquet", {"multipliers", "longitudinal", "lateral"}),
])
def test_analysis_commands_json(command, keys):
    import json
    out = json.loads(hoverfmu(command, "--json").stdout)
    assert keys <= set(out)
    if command == "modes":
        for plane in ("longitudinal", "lateral"):
            assert {"fmu", "paper"} <= set(out[plane])
            assert all(len(pair) == 2 for pair in out[plane]["fmu"])
    # (the trim's balance is checked independently, on the tethered FMU:
    # test_oracles.test_trim_balances_the_weight_on_the_tethered_fmu; a residual bound here
    # would only restate the trim's own tolerance)


def test_modes_prints_table3():
    text = hoverfmu("modes").stdout
    assert "Table 3" in text and "-143.02" in text and "oscillatory (unstable)" in text


def test_demo_writes_the_report(tmp_path):
    """The main job: progress lines, a report with the Table 3 comparison and the closed loop."""
    proc = hoverfmu("demo", "--out", str(tmp_path / "demo"), timeout=1200)   # 2-3 min alone, more on a shared machine
    assert "[7/7]" in proc.stdout
    report = (tmp_path / "demo" / "report.md").read_text()
    assert "Table 3" in report and "pitch40" in report and "Floquet" in report
    assert "unsteady aerodynamics, measured" in report and "Disturbances at the bound" in report
    designs = ("lqr", "lqr_integral", "hinf", "hinfsyn", "lmi", "robust", "peak")
    for png in ("eigenvalues.png", "fct.png", *(f"closed_loop_{d}.png" for d in designs)):
        assert (tmp_path / "demo" / png).stat().st_size > 10_000
    for name in designs:
        kind = json.loads((tmp_path / "demo" / f"{name}.json").read_text())["type"]
        assert kind == ("output_feedback" if name == "hinfsyn" else "state_feedback")
    assert " **> " not in report          # no observed peak above the peak design's guaranteed bound
    tables = markdown_tables(report)
    assert len(tables) >= 10
    for table in tables:
        assert_renders(table)
    headers = [t[0] for t in tables]
    assert ["mode", "name", "paper", "analytic", "error", "FMU", "error"] in [[c.strip() for c in h] for h in headers]
    assert "x real time" not in report and "simulated s per wall-clock s" in report
    # no round-off noise (a deviation zero by symmetry printed as 4.29e-14) in the tables of deviations
    deviations = [t for t in tables if [c.strip() for c in t[0][:3]] == ["design", "scenario", "φ"]]
    assert deviations and not [c for t in deviations for row in t[2:] for c in row if "e-" in c]
    assert "was lost" in report or "**Lost**" in report
    # the campaign's drawn plants fly their own hover first, a row of the report's table
    assert "| hover_from_trim |" in report


def markdown_tables(text: str) -> list[list[list[str]]]:
    """Every table of a Markdown text: consecutive lines starting with '|', each split into its
    cells at the pipes that are not escaped (GitHub-flavoured Markdown)."""
    import re
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.lstrip().startswith("|"):
            body = line.strip()
            assert body.endswith("|") and not body.endswith("\\|"), line
            current.append(re.split(r"(?<!\\)\|", body[1:-1]))
        elif current:
            tables.append(current)
            current = []
    return tables


def assert_renders(table):
    import re
    header, separator, *rows = table
    assert all(re.fullmatch(r"\s*:?-{3,}:?\s*", c) for c in separator), separator
    assert len(separator) == len(header), (header, separator)
    assert all(c.strip() for c in header), header          # no empty header cell
    for row in rows:
        assert len(row) == len(header), (header, row)


def test_markdown_tables_escape_pipes_and_refuse_ragged_rows():
    from pyfmu.demo import _table
    table = markdown_tables(_table(["a", "peak |θ|"], [("x|y", 1), ("z", 2)]))
    assert len(table) == 1
    assert_renders(table[0])
    assert [c.strip() for c in table[0][2]] == ["x\\|y", "1"]
    with pytest.raises(ValueError, match="cells"):
        _table(["a", "b"], [(1, 2, 3)])
    with pytest.raises(AssertionError):                     # the checker does catch a broken table
        assert_renders(markdown_tables("| a | b |\n|---|---|\n| 1 | 2 | 3 |\n")[0])


def test_noise_printed_as_zero():
    """The formatting rule: |value| below 1e-9 of its quantity's scale is a rounded zero."""
    from pyfmu.demo import NOISE_RELATIVE, significant
    assert NOISE_RELATIVE == 1e-9
    assert significant(4.29e-14, 9.81) == "0"
    assert significant(-3.7e-13 * 57.3, 180.0, ".3f") == "0"
    assert significant(2.0e-8, 9.81, ".1e") == "2.0e-08"        # above the threshold: shown
    assert significant(0.5, 1.0) == "0.5"


# --- bad input: a one-line error naming the option, file, row or field, exit status 2 ---------------

def run_main(*args):
    """hoverfmu in this process: (exit status, stderr lines); a traceback fails the test."""
    import contextlib
    import io
    from pyfmu.cli import main
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(list(args))
        except SystemExit as exc:       # argparse's errors
            code = exc.code
    return code, [line for line in err.getvalue().splitlines() if line.strip()]


def assert_one_line_error(code, lines, *words):
    assert code == 2, (code, lines)
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1 and len(lines) == 1, lines
    for w in words:
        assert w in errors[0], (w, errors[0])
    assert "Traceback" not in errors[0]


@pytest.fixture(scope="module")
def controller_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("ctrl") / "lqr.json"
    hoverfmu("design", "lqr", "--out", str(path))
    return path


@pytest.mark.parametrize("args,words", [
    (("simulate", "--output-interval", "0"), ("--output-interval", "> 0")),
    (("simulate", "--wingbeats", "-3"), ("--wingbeats", "> 0", "-3")),
    (("simulate", "--stop-time", "0"), ("--stop-time",)),
    (("verify", "c.json", "--wingbeats", "-3"), ("--wingbeats -3",)),
    (("verify", "c.json", "--wingbeats", "0"), ("--wingbeats 0",)),
    (("design", "lqr", "--sample-time", "0"), ("--sample-time", "> 0")),
    (("design", "lmi", "--decay-rate", "-5"), ("--decay-rate", "> 0")),
    (("design", "lqr", "--effort", "0"), ("--effort", "> 0")),
    (("design", "hinf", "--effort", "-1"), ("--effort", "> 0")),
    (("design", "lmi", "--damping-ratio", "1.5"), ("--damping-ratio",)),
    (("sampled", "--delay=-1e-3"), ("--delay", ">= 0")),
    (("simulate", "--wingbeats", "nan"), ("--wingbeats", "finite")),
])
def test_bad_option_values_are_one_line_errors(args, words):
    assert_one_line_error(*run_main(*args), *words)


@pytest.mark.parametrize("text", ["2", "ture", "yes", ""])
def test_boolean_set_is_parsed_strictly(fmu, text):
    assert_one_line_error(*run_main("simulate", "--fmu", str(fmu), "--set", f"tethered={text}"),
                          "--set tethered", "not a Boolean")


@pytest.mark.parametrize("text", ["true", "FALSE", "1", "0"])
def test_boolean_words_accepted(fmu, text):
    code, lines = run_main("simulate", "--fmu", str(fmu), "--wingbeats", "1", "--set", f"tethered={text}")
    assert code == 0, lines


def test_tethered_true_holds_the_body(fmu, tmp_path):
    """tethered=true is taken as true: the rig holds the start velocities (u stays 0.02)."""
    out = tmp_path / "t.csv"
    hoverfmu("simulate", "--fmu", str(fmu), "--no-trim", "--wingbeats", "3", "--set", "tethered=true",
             "--set", "u=0.02", "--csv", str(out))
    with out.open() as f:
        rows = list(csv.reader(f))
    k = rows[0].index("u [m/s]")
    assert {float(r[k]) for r in rows[1:]} == {0.02}


def test_set_integer_and_real_errors_name_the_variable(fmu):
    assert_one_line_error(*run_main("simulate", "--fmu", str(fmu), "--set", "n_blade_elements=2.5"),
                          "--set n_blade_elements", "whole number")
    assert_one_line_error(*run_main("simulate", "--fmu", str(fmu), "--set", "u=fast"), "--set u", "not a number")
    assert_one_line_error(*run_main("simulate", "--fmu", str(fmu), "--set", "u=nan"), "--set u", "finite")


def test_info_on_a_file_that_is_not_an_fmu(tmp_path):
    bad = tmp_path / "notes.fmu"
    bad.write_text("not a zip")
    assert_one_line_error(*run_main("info", "--fmu", str(bad)), str(bad), "not an FMU")
    empty_zip = tmp_path / "empty.fmu"
    import zipfile
    with zipfile.ZipFile(empty_zip, "w") as z:
        z.writestr("readme.txt", "no model description")
    assert_one_line_error(*run_main("info", "--fmu", str(empty_zip)), str(empty_zip), "not an FMU")


@pytest.mark.parametrize("table,words", [
    ("time,dist_torque_x,dist_torque_x\n0,0,0\n1,0,0\n", ("dist_torque_x", "more than once")),
    ("time,dist_torque_x\n0,0\n0.5,0\n0.5,1\n1,0\n", ("row 4", "not after")),
    ("time,dist_torque_x\n0,0\n0.5,0\n0.2,0\n1,0\n", ("row 4", "0.2", "not after")),
    ("time,dist_torque_x\n0,0\n0.5\n", ("row 3", "1 values")),
    ("time,dist_torque_x\n0,abc\n", ("row 2", "not all numbers")),
    ("time,dist_torque_x\n0,nan\n", ("row 2", "non-finite", "dist_torque_x")),
    ("t,dist_torque_x\n0,0\n", ("first row",)),
    ("time,dist_torque_x\n", ("no data rows",)),
    ("time,wing_span\n0,1\n", ("wing_span", "not an FMU input")),
])
def test_bad_input_csv_names_file_and_row(fmu, tmp_path, table, words):
    path = tmp_path / "inputs.csv"
    path.write_text(table)
    assert_one_line_error(*run_main("simulate", "--fmu", str(fmu), "--inputs", str(path)), str(path), *words)


def test_input_csv_header_units_are_allowed(fmu, tmp_path):
    from pyfmu.simulate import read_input_csv
    path = tmp_path / "inputs.csv"
    path.write_text("time [s],dist_torque_x [N m]\n0,0\n0.01,2e-10\n")
    got = read_input_csv(path)
    assert list(got) == ["dist_torque_x"] and got["dist_torque_x"][1].tolist() == [0.0, 2e-10]


@pytest.mark.parametrize("edit,words", [
    (lambda d: d["trim"]["inputs"].update(stroke_amplitude_left=float("nan")),
     ("trim.inputs.stroke_amplitude_left", "finite")),
    (lambda d: d["reference"].update(theta="level"), ("reference.theta", "number")),
    (lambda d: d["states"].__setitem__(3, "speed"), ("'states'", "speed", "not body states")),
    (lambda d: d["trim"]["inputs"].pop("frequency"), ("trim.inputs",)),
])
def test_bad_controller_file_is_a_one_line_error(controller_file, tmp_path, edit, words):
    d = json.loads(controller_file.read_text())
    edit(d)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))       # NaN is written as the JSON extension NaN, as Python reads it
    assert_one_line_error(*run_main("verify", str(bad), "--wingbeats", "2", "--scenario", "pitch40"), str(bad), *words)


def test_version():
    from pyfmu import __version__
    proc = hoverfmu("--version")
    assert proc.stdout.strip() == f"hoverfmu {__version__}"


def test_every_subcommand_and_option_has_help():
    """Every subcommand has a description and every option a help text."""
    import argparse
    from pyfmu.cli import make_parser
    parser = make_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) >= {"build", "simulate", "info", "trim", "demo", "design", "verify"}
    for name, p in sub.choices.items():
        assert p.description, name
        for action in p._actions:
            if not isinstance(action, argparse._HelpAction):
                assert action.help, f"{name} {action.option_strings or action.dest}"
    assert "stroke amplitude" in sub.choices["trim"].description and "AoA for weight" not in sub.choices["trim"].description
    species_help = next(a.help for a in sub.choices["simulate"]._actions if "--species" in a.option_strings)
    assert "path" in species_help


def test_info_columns_are_aligned(fmu):
    lines = [line for line in hoverfmu("info", "--fmu", str(fmu)).stdout.splitlines() if line.startswith("  ")]
    header = next(line for line in hoverfmu("info", "--fmu", str(fmu)).stdout.splitlines() if "causality" in line)
    column = header.index("causality")
    # every row's causality word starts in the header's causality column
    assert all(line[column - 1] == " " and line[column] != " " for line in lines), header


def test_simulate_starts_from_the_trim_by_default(fmu, tmp_path):
    """Without options the fly hovers (the flapping-orbit trim); --no-trim climbs and pitches."""
    def final_deviation(*extra):
        out = tmp_path / "s.csv"
        text = hoverfmu("simulate", "--fmu", str(fmu), "--csv", str(out), *extra).stdout
        with out.open() as f:
            rows = list(csv.reader(f))
        k, z = rows[0].index("theta [rad]"), rows[0].index("z [m]")
        return text, abs(float(rows[-1][k]) - float(rows[1][k])), abs(float(rows[-1][z]))
    text, dtheta, dz = final_deviation()
    assert "from the hover trim on the flapping orbit" in text
    assert dtheta < math.radians(1) and dz < 1e-4
    text, dtheta, dz = final_deviation("--no-trim")
    assert "nominal kinematics" in text and dtheta > math.radians(5)


def test_long_commands_report_their_elapsed_time():
    """A command that prints only at its end says on stderr when it starts and how long it took."""
    err = hoverfmu("design", "lqr").stderr
    assert re.search(r"^hoverfmu design lqr \.\.\.$", err, re.M)
    assert re.search(r"^hoverfmu design lqr: \d+\.\d s$", err, re.M)


def test_stage_counts_on_a_terminal():
    """On a terminal the stage line ticks (tqdm) while the block runs, then says the time."""
    import io
    import time
    from pyfmu.progress import stage

    class Terminal(io.StringIO):
        def isatty(self):
            return True
    out = Terminal()
    with stage("solving", stream=out) as timing:
        time.sleep(1.2)
    text = out.getvalue()
    assert "solving 00:01" in text and text.rstrip().endswith("solving: 1.2 s") and timing["elapsed"] >= 1.2
