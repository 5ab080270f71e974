"""The README is the front door: its test command is the one CI runs, and its tour commands run."""

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def shell_blocks() -> list[str]:
    return re.findall(r"```sh\n(.*?)```", README, flags=re.S)


def test_ci_runs_exactly_the_readme_test_command():
    test_cmd = shell_blocks()[1].strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_cmd in ci, "README's test command and .ci/run differ"
    assert "pytest" in test_cmd


def test_first_command_runs_the_report_on_the_default():
    assert "hydrodesign report" in shell_blocks()[0]


def tour_commands() -> list[list[str]]:
    cmds = []
    for line in shell_blocks()[2].splitlines():
        line = line.split("#")[0].strip()
        if line.startswith(".venv/bin/hydrodesign"):
            cmds.append(shlex.split(line)[1:])
    return cmds


@pytest.mark.parametrize("argv", tour_commands(), ids=lambda a: " ".join(a[:2]))
def test_tour_command_runs(argv, tmp_path, monkeypatch):
    from hydrodesign.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "models").symlink_to(ROOT / "models")
    assert main(argv) in (0, None)


def test_python_snippet_runs(tmp_path, monkeypatch):
    block = re.findall(r"```python\n(.*?)```", README, flags=re.S)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    assert (tmp_path / "dp.png").stat().st_size > 0


SHARED = ROOT.parent / "shared"


def campaign_commands() -> list[list[str]]:
    """The campaign block; the minutes-long fits are run by tests/test_identify.py and
    tests/test_diagnosis.py on smaller campaigns, and the report with a campaign by
    tests/test_report.py."""
    cmds = []
    for line in shell_blocks()[3].splitlines():
        line = line.split("#")[0].strip()
        argv = shlex.split(line)[1:]
        if argv and argv[0] in ("sidf", "model"):
            cmds.append(argv)
    return cmds


@pytest.mark.parametrize("argv", campaign_commands(), ids=lambda a: " ".join(a[:2]))
def test_campaign_command_runs(argv, tmp_path, monkeypatch):
    from hydrodesign.cli import main

    if not (SHARED / "data").is_dir():
        pytest.skip(f"shared campaigns not found at {SHARED}")
    monkeypatch.chdir(tmp_path)
    argv = [str(SHARED / a[len("../shared/"):]) if a.startswith("../shared/") else a
            for a in argv]
    assert main(argv) in (0, None)


def script_commands() -> list[list[str]]:
    cmds = []
    for line in shell_blocks()[4].splitlines():
        line = line.split("#")[0].strip()
        if line.startswith(".venv/bin/python"):
            argv = shlex.split(line)[1:]
            if argv[0] == "benchmarks/bench_simulate.py":
                argv.append("--quick")  # the full run takes minutes; same code, 20 ms of it
            cmds.append(argv)
    return cmds


@pytest.mark.parametrize("argv", script_commands(), ids=lambda a: a[0])
def test_study_and_benchmark_commands_run(argv, tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, str(ROOT / argv[0]), *argv[1:]], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    if argv[0].startswith("benchmarks/"):
        assert "ratio" in out.stdout.strip().splitlines()[-1]  # each prints its ratio last
