"""Hostile and broken input at the command line: every refusal is one line naming the file,
field or path, with exit status 2 (1 for an internal error, 130 for Ctrl-C, 143 for SIGTERM);
nothing is left behind, nothing hangs, nothing outside a campaign folder is read.

Facts from outside the code: the CLI contract of README.md and ``hydrodesign.cli`` (one line
``hydrodesign: error: ...``, the exit statuses a POSIX shell reports for SIGINT and SIGTERM,
128 + 2 and 128 + 15), and DATA_FORMAT.md's campaign layout (run files inside the folder).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_fuzz_cli import campaign_text

from hydrodesign.cli import main
from hydrodesign.commands import info as info_command

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "hydrodesign" / "data" / "default.toml"
PILOT = ROOT / "models" / "pilot_valve.toml"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # main returns its status; a SystemExit would be a bug too
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str, *needles: str) -> str:
    """The one stderr line ``hydrodesign: error: ...``, holding every needle."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hydrodesign: error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def files_under(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*")}


def refused(capsys, tmp_path: Path, *argv: str, needles: tuple[str, ...] = (),
            status: int = 2) -> str:
    """Run ``argv`` in ``tmp_path``: exit ``status``, one line with ``needles``, no new file."""
    before = files_under(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == status, err
    line = one_line(err, *needles)
    assert files_under(tmp_path) == before, files_under(tmp_path) - before
    return line


@pytest.fixture
def here(tmp_path: Path, monkeypatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def model_with(tmp_path: Path, old: str, new: str, source: Path = DEFAULT) -> Path:
    text = source.read_text(encoding="utf-8")
    assert old in text, old
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


# ---- output paths ----------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ("trim", PILOT, "--json", "out/x.json"),
    ("simulate", "--duration", "1 ms", "--csv", "out/x.json"),
    ("bode", "--input", "valve.u", "--output", "x", "--csv", "out/x.json"),
    ("sidf", ROOT.parent / "shared" / "data" / "example_c", "--csv", "out/x.json"),
    ("model", "from-campaign", ROOT.parent / "shared" / "data" / "example_c", "--out",
     "out/x.json"),
])
def test_output_path_that_is_a_folder_is_refused_before_any_work(capsys, here, argv):
    (here / "out" / "x.json").mkdir(parents=True)
    t0 = time.perf_counter()
    refused(capsys, here, *argv, needles=("out/x.json", "is a folder"))
    assert time.perf_counter() - t0 < 5.0  # before loading, trimming or simulating


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux /sys")
def test_unwritable_output_is_refused(capsys, here):
    refused(capsys, here, "trim", PILOT, "--json", "/sys/t.json",
            needles=("--json /sys/t.json", "cannot write in /sys"))


def test_os_error_at_write_time_is_one_line_naming_the_target(capsys, here, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("tempfile.mkstemp", full)
    refused(capsys, here, "trim", PILOT, "--json", "x.json",
            needles=("x.json: No space left on device",))


# ---- unit strings ----------------------------------------------------------------------------
@pytest.mark.parametrize("value, needle", [
    ("1000 kg**99999999999", "exponent must be a whole number from -6 to 6"),
    ("1000 kg*m/m*9**9**9", "a number (9) inside the unit"),
    ("1000 kg^2^2", "a power of a power"),
    ("1000 __import__", "unknown unit '__import__'"),
    ("1000 " + "k" * 200, "characters long"),
])
def test_unit_arithmetic_in_a_model_file_is_refused_fast(capsys, here, value, needle):
    model = model_with(here, 'M = { value = "1000 kg"', f'M = {{ value = "{value}"')
    t0 = time.perf_counter()
    refused(capsys, here, "info", model, needles=("broken.toml", "actuator", "M", needle))
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("value", ["x=1 km**99999999999", "x=1000 kg*m/m*9**9**9",
                                   "x=1e999 m", "x=1e300 Gm"])
def test_unit_overflow_at_the_command_line_is_refused(capsys, here, value):
    refused(capsys, here, "trim", "--at", value, needles=("--at x",))


def test_deep_nesting_is_refused_naming_the_file(capsys, here):
    (here / "deep.toml").write_text("x = " + "[" * 50_000 + "]" * 50_000 + "\n")
    refused(capsys, here, "info", "deep.toml", needles=("deep.toml", "nested too deeply"))


# ---- the boundary ----------------------------------------------------------------------------
def test_internal_error_exits_1_and_debug_keeps_the_traceback(capsys, here, monkeypatch):
    def broken(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(info_command, "cmd_info", broken)
    refused(capsys, here, "info", status=1,
            needles=("internal error: ZeroDivisionError: a bug", "--debug"))
    with pytest.raises(ZeroDivisionError):
        main(["info", "--debug"])


def test_keyboard_interrupt_exits_130_and_leaves_no_output(capsys, here, monkeypatch):
    import hydrodesign.core.simulate as sim

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim, "simulate", interrupted)
    refused(capsys, here, "simulate", "--duration", "1 s", "--csv", "x.csv", status=130,
            needles=("interrupted",))


def test_closed_output_pipe_ends_quietly_with_141(capsys, here, monkeypatch):
    """``hydrodesign info | head -1``: the reader leaves, the command ends with 128 + SIGPIPE
    and no message (the shell convention), not with an error line or a traceback."""
    class Closed:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["info"]) == 141
    monkeypatch.undo()
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_inside_the_solver_ends_as_an_interrupt(capfd, here, monkeypatch, signum,
                                                       status):
    """A signal while CasADi's integrator runs (sent 0.5 s into a 60 s simulation) reaches
    Python in a residual callback; CasADi reports it as the integrator's failure, and the
    command still ends as interrupted (not as a failed simulation), with that one line (the
    integrator's own messages off) and without its CSV."""
    import threading

    import hydrodesign.core.simulate as sim

    timers = []
    integrate = sim.simulate

    def signalled(*args, **kwargs):
        timers.append(threading.Timer(0.5, os.kill, (os.getpid(), signum)))
        timers[-1].start()
        return integrate(*args, **kwargs)

    monkeypatch.setattr(sim, "simulate", signalled)
    try:
        t0 = time.perf_counter()
        code = main(["simulate", "--input", "u=sine(10 Hz, 0.05)", "--duration", "60 s",
                     "--points", "20001", "--csv", "x.csv"])
    finally:
        for timer in timers:
            timer.cancel()
    err = capfd.readouterr().err
    assert len(timers) == 1
    assert code == status, err
    assert err.strip().splitlines() == ["hydrodesign: error: interrupted"
                                        if signum == signal.SIGINT else
                                        "hydrodesign: error: terminated (SIGTERM)"]
    assert time.perf_counter() - t0 < 10.0
    assert list(here.iterdir()) == []


@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_report_removes_its_temporary_folder(tmp_path, signum, status):
    """The report's work folder (``hydrodesign-report-*`` in TMPDIR) exists while chapters
    run; a signal then ends the command with one line and removes it (no PDF written)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.Popen([sys.executable, "-m", "hydrodesign", "report", "--out", "r.pdf"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while not any(tmp.glob("hydrodesign-report-*")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        assert any(tmp.glob("hydrodesign-report-*")), "the report made no work folder"
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == status, err
    one_line(err, "terminated" if signum == signal.SIGTERM else "interrupted")
    assert list(tmp.iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tmp"]


LATE_SIGNAL = """
import atexit, os, signal, sys
import hydrodesign.cli as cli
SIG = signal.{name}
def main(argv=None):  # a run that a signal has ended: its one line and status
    print("hydrodesign: error: interrupted", file=sys.stderr)
    return 128 + SIG
cli.main = main
atexit.register(lambda: os.kill(os.getpid(), SIG))  # the same signal again, while exiting
cli.run()
"""


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_while_an_interrupted_run_exits_is_ignored(name):
    """The console entry point: once a signal has ended the run, another one during the exit
    (a solver's late report of the interrupt, a second Ctrl-C) neither kills the process by
    the signal (status −2/−15) nor prints a traceback: the status stays 128 + signal."""
    proc = subprocess.run([sys.executable, "-c", LATE_SIGNAL.format(name=name)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 128 + getattr(signal, name), proc.stderr
    one_line(proc.stderr, "interrupted")


# ---- campaigns -------------------------------------------------------------------------------
#: the small campaign's [rig] facts
TINY_RIG = """fluid.density = "870 kg/m^3"
fluid.bulk_modulus = "1.4 GPa"
supply.pressure = "200 bar"
load.mass = "1000 kg"
"""


def run_csv(samples: int = 50, rate: float = 100.0) -> str:
    import math

    rows = [f"{k / rate!r},{0.1 * math.sin(2 * math.pi * 10 * k / rate)!r},"
            f"{0.05 * math.sin(2 * math.pi * 10 * k / rate - 0.3)!r}" for k in range(samples)]
    return "t,u,x_m\n" + "\n".join(rows) + "\n"


def tiny_campaign(folder: Path, file: str = "runs/run.csv", rate: str = "100 Hz",
                  edit: tuple[str, str] | None = None, write_run: bool = True) -> Path:
    """A valid one-run campaign (a 10 Hz stepped sine, 0.5 s at 100 Hz), edited in one place."""
    (folder / "runs").mkdir(parents=True)
    text = campaign_text(TINY_RIG, file, rate)
    if edit is not None:
        assert edit[0] in text, edit[0]
        text = text.replace(*edit, 1)
    (folder / "campaign.toml").write_text(text, encoding="utf-8")
    if write_run:
        (folder / "runs" / "run.csv").write_text(run_csv(), encoding="utf-8")
    return folder


def test_tiny_campaign_is_read(capsys, here):
    from hydrodesign.identification.campaign import read_campaign

    c = read_campaign(tiny_campaign(here / "camp"))
    assert c.runs[0].t.size == 50 and c.rig["load.mass"] == 1000.0


@pytest.mark.parametrize("file", ["../other/runs/run.csv", "/etc/passwd", "ABSOLUTE"])
def test_run_file_outside_the_campaign_is_refused_unread(capsys, here, file):
    other = here / "other" / "runs"
    other.mkdir(parents=True)
    (other / "run.csv").write_text(run_csv())
    if file == "ABSOLUTE":
        file = str(other / "run.csv")
    camp = tiny_campaign(here / "camp", file=file, write_run=False)
    line = refused(capsys, here, "sidf", camp, "--csv", "s.csv",
                   needles=("runs[0].file", "inside the campaign folder"))
    assert "root:" not in line and "t,u,x_m" not in line  # nothing of the file is echoed


def test_run_file_linked_outside_the_campaign_is_refused(capsys, here):
    (here / "outside.csv").write_text(run_csv())
    camp = tiny_campaign(here / "camp", write_run=False)
    (camp / "runs" / "run.csv").symlink_to(here / "outside.csv")
    refused(capsys, here, "sidf", camp, "--csv", "s.csv",
            needles=("runs[0].file", "symbolic link leading outside the campaign folder"))


def test_run_file_linked_inside_the_campaign_is_read(here):
    from hydrodesign.identification.campaign import read_campaign

    camp = tiny_campaign(here / "camp", file="runs/link.csv")
    (camp / "runs" / "link.csv").symlink_to("run.csv")
    assert read_campaign(camp).runs[0].t.size == 50


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_run_file_that_is_a_fifo_is_refused_without_blocking(capsys, here):
    camp = tiny_campaign(here / "camp", write_run=False)
    os.mkfifo(camp / "runs" / "run.csv")
    refused(capsys, here, "sidf", camp, "--csv", "s.csv",
            needles=("runs[0].file", "not a regular file"))


def test_run_file_that_unpacks_past_its_limit_is_refused(capsys, here):
    """At 1 Hz the limit is (3600 + 2) rows × 3 columns × 26 characters = 280 956 characters;
    a .csv.gz of 20 kB unpacking to 2 MB is refused, naming the limit and its reasons."""
    import gzip

    from hydrodesign.identification.campaign import run_file_limit

    assert run_file_limit(1.0, 3) == 3602 * 3 * 26
    camp = tiny_campaign(here / "camp", file="runs/bomb.csv.gz", rate="1 Hz")
    with gzip.open(camp / "runs" / "bomb.csv.gz", "wt") as fh:
        fh.write("t,u,x_m\n" + "0,0,0\n" * 350_000)
    refused(capsys, here, "sidf", camp, "--csv", "s.csv",
            needles=("bomb.csv.gz", "more than 280956 characters", "3600 s"))


@pytest.mark.parametrize("old, new, fact", [
    ('load.mass = "1000 kg"', 'load.mass = "-1000 kg"', "rig.load.mass"),
    ('fluid.bulk_modulus = "1.4 GPa"', 'fluid.bulk_modulus = "0 GPa"', "rig.fluid.bulk_modulus"),
    ('fluid.density = "870 kg/m^3"', 'fluid.density = "nan kg/m^3"', "rig.fluid.density"),
    ('load.mass = "1000 kg"', 'load.mass = "1000 kg"\nvalve.internal_leakage = "-2 L/min"',
     "rig.valve.internal_leakage"),
    ('supply.pressure = "200 bar"', 'supply.pressure = "200 bar**99999999999"',
     "rig.supply.pressure"),
])
def test_rig_fact_out_of_range_is_refused_naming_the_fact(capsys, here, old, new, fact):
    from hydrodesign.identification.campaign import RIG_UNITS

    if fact.removeprefix("rig.") not in RIG_UNITS:
        pytest.skip(f"{fact} is not a fact of this format version")
    camp = tiny_campaign(here / "camp", edit=(old, new))
    refused(capsys, here, "model", "from-campaign", camp, "--out", "m.toml",
            needles=("campaign.toml", fact))


def test_segment_of_zero_amplitude_is_refused(capsys, here):
    camp = tiny_campaign(here / "camp", edit=("amplitude = 0.1", "amplitude = 0.0"))
    refused(capsys, here, "sidf", camp, "--csv", "s.csv",
            needles=("runs[0].segments[0].amplitude", "must be positive"))


# ---- counts and values -----------------------------------------------------------------------
@pytest.mark.parametrize("argv, needles", [
    (("linearize", "--lines", "modal:1000"), ("--lines", "modal:1000", "from 1 to 32")),
    (("linearize", "--lines", "lumped:100000"), ("--lines", "lumped:100000", "from 1 to 256")),
    (("linearize", "--lines", "lumped:" + "9" * 5000), ("--lines", "from 1 to 256")),
    (("bode", "--input", "valve.u", "--output", "x", "--points", "1000000000"),
     ("--points", "outside 2..100000")),
    (("simulate", "--duration", "1 s", "--points", "1"), ("--points", "outside 2..1000000")),
    (("sidf", ROOT.parent / "shared" / "data" / "example_c", "--csv", "s.csv", "--harmonics",
      "100000000"), ("--harmonics", "outside 1..100")),
    (("control", "dp-loop", "--positions", "100000"), ("--positions", "outside 1..25")),
    (("control", "codegen", "--out", "c", "--rate", "nan"), ("--rate", "not a finite number")),
    (("diagnose", ROOT.parent / "shared" / "data" / "example_c", "--f-max", "inf"),
     ("--f-max", "not a finite number")),
])
def test_counts_are_bounded_and_the_bound_is_named(capsys, here, argv, needles):
    t0 = time.perf_counter()
    refused(capsys, here, *argv, needles=needles)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("argv, needles", [
    (("simulate", "--input", "u=step(nan, 0.01)", "--duration", "1 s"), ("step time", "nan")),
    (("simulate", "--input", "u=sine(inf, 0.01)", "--duration", "1 s"), ("frequency", "inf")),
    (("simulate", "--input", "u=sine(10 Hz, 0)", "--duration", "1 s"), ("amplitude is 0",)),
    (("simulate", "--input", "u=sine(10 Hz, nan)", "--duration", "1 s"), ("amplitude",)),
    (("simulate", "--duration", "inf"), ("--duration", "inf")),
    (("simulate", "--duration", "nan s"), ("--duration",)),
    (("bode", "--input", "valve.u", "--output", "x", "--fmax", "inf"), ("--fmax", "inf")),
    (("bode", "--input", "valve.u", "--output", "x", "--fmin", "-inf"), ("--fmin",)),
    (("bode", "--input", "valve.u", "--output", "x", "--fmax", "1e308"),
     ("--fmax 1e308", "outside 1e-06 Hz to 1e+06 Hz")),
    (("trim", "--at", "x=5m"), ("--at actuator.x", "5 m", "outside the stroke", "1.15 m")),
    (("trim", "--at", "x=-1 mm"), ("--at actuator.x", "outside the stroke")),
    (("trim", "--at", "actuator.stroke=0.5m"), ("[operating_point] actuator.x", "0.575 m",
                                                "0 to 0.5 m")),
])
def test_non_finite_zero_and_out_of_range_values_are_refused_before_solving(capsys, here, argv,
                                                                           needles):
    import hydrodesign.core.trim as trim_module

    def no_solve(*args, **kwargs):
        raise AssertionError("solved a refused problem")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(trim_module, "trim", no_solve)
        refused(capsys, here, *argv, needles=needles)


def test_non_finite_value_in_an_input_csv_is_refused(capsys, here):
    (here / "u.csv").write_text("t,u\n0,0\n0.5,nan\n1,0\n")
    refused(capsys, here, "simulate", "--input", "u=csv(u.csv, u)", "--duration", "1 s",
            needles=("u.csv", "line 3", "not a finite number"))


def test_deeply_nested_campaign_is_refused_naming_the_file(capsys, here):
    camp = tiny_campaign(here / "camp", edit=('name = "small"',
                                               "name = " + "[" * 50_000 + "]" * 50_000))
    refused(capsys, here, "sidf", camp, "--csv", "s.csv",
            needles=("campaign.toml", "nested too deeply"))


def test_unit_grammar_accepts_every_quantity_of_the_shipped_files():
    """Every ``"<number> <unit>"`` of the model files and the example campaigns passes the
    restricted grammar and converts to its SI base units (the grammar refuses no real input)."""
    import re

    from hydrodesign.units import Q_, check_unit_text

    files = [*sorted((ROOT / "models").glob("*.toml")), DEFAULT,
             *sorted((ROOT.parent / "shared" / "data").glob("*/campaign.toml"))]
    quantity = re.compile(r'"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?) ?([^"\d\s.eE+-][^"]*)"')
    units = {m.group(2).strip() for f in files for m in quantity.finditer(f.read_text())}
    units |= {m.group(1) for f in files for m in re.finditer(r'unit = "([^"]+)"', f.read_text())}
    assert {"mm", "bar", "L/min", "cSt", "kg/m^3", "m^3/(s Pa)", "N s/m"} <= units
    for unit in sorted(units):
        if unit in ("1", "%"):
            continue
        check_unit_text(unit, "here")
        assert Q_(unit).to_base_units().magnitude > 0, unit
