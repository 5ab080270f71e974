"""The README is the front door: its test command is the one CI runs, and every command in it
runs here.

Every line of every ```sh block is a command (``&&`` chains split; ``#`` starts a comment).
The first two blocks are the fresh-machine install-and-report and install-and-test commands:
the test command must be the one ``.ci/run`` runs, the install part the same, and the report
command is run (shared with tests/test_report.py, which checks that report's content). Every
other block is run in order, as a newcomer would from the repository folder, in a scratch copy
of it (``models/``, ``studies/``, ``benchmarks/`` linked, ``../shared`` the shared folder):
``.venv/bin/hydrodesign ARGS`` through the CLI's ``main``, ``.venv/bin/python SCRIPT`` in a
subprocess, the few shell tools of :data:`SHELL_TOOLS` as processes. A command the test does
not know fails the test, so a command added to the README is tested or the test says why not.

Commands whose README comment ends in "minutes)" run as written only in the slow test
(``pytest -m slow``); in the default run they are either run in their quick variant or covered
by the faster test named in :data:`LONG` (that test must exist).
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
SHARED = ROOT.parent / "shared"
#: the shell tools the README may use besides hydrodesign and python
SHELL_TOOLS = ("cp", "sed", "mkdir")
#: README commands that take minutes: (start of the command, how the default run covers it)
LONG = {
    "identify ../shared/data/example_c":
        "test_identify::test_identify_cli_json_and_fitted_model",
    "diagnose ../shared/data/example_a":
        "test_diagnosis::test_cli_writes_the_json_and_the_report",
    "diagnose ../shared/data/example_b":
        "test_diagnosis::test_cli_writes_the_json_and_the_report",
    "report --campaign":
        "test_report::test_report_with_a_campaign_has_identification_then_diagnosis",
    "benchmarks/bench_simulate.py": "--quick",
}


@dataclass(frozen=True)
class Command:
    block: int
    line: str        # the README line (the part of a && chain)
    argv: tuple[str, ...]
    long: bool       # its comment says "(minutes)" or "(takes minutes)"

    @property
    def kind(self) -> str:
        head = self.argv[0]
        if head == ".venv/bin/hydrodesign":
            return "cli"
        if head == ".venv/bin/python":
            return "pytest" if self.argv[1:3] == ("-m", "pytest") else "python"
        if head in ("python3", ".venv/bin/pip"):
            return "install"
        if head in SHELL_TOOLS:
            return "shell"
        return "unknown"

    @property
    def args(self) -> tuple[str, ...]:
        return self.argv[1:]


def shell_blocks() -> list[str]:
    return re.findall(r"```sh\n(.*?)```", README, flags=re.S)


def commands(block: int) -> list[Command]:
    out = []
    for raw in shell_blocks()[block].splitlines():
        argv = shlex.split(raw, comments=True)
        if not argv:
            continue
        long = "minutes)" in raw.partition("#")[2]
        part: list[str] = []
        for word in [*argv, "&&"]:
            if word == "&&":
                out.append(Command(block, shlex.join(part), tuple(part), long))
                part = []
            else:
                part.append(word)
    return out


TOUR_BLOCKS = list(range(2, len(shell_blocks())))


# ---- the two commands first ----------------------------------------------------------------
def test_ci_runs_exactly_the_readme_test_command():
    test_cmd = shell_blocks()[1].strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_cmd in ci, "README's test command and .ci/run differ"
    assert [c.kind for c in commands(1)] == ["install", "install", "pytest"]


@pytest.mark.xdist_group("default_report")  # conftest.py: the one default-report build
def test_first_command_installs_as_ci_and_reports_on_the_default():
    """The first block installs as CI does (without the test extras) and runs
    `hydrodesign report`; that report is built here (once per session, see test_report)."""
    from test_report import DEFAULT_ARGV, cli_report

    first, ci = commands(0), commands(1)
    assert [c.kind for c in first] == ["install", "install", "cli"]
    assert first[0].argv == ci[0].argv
    assert first[1].line == ci[1].line.replace('".[test]"', ".").replace("'.[test]'", ".")
    report = first[2]
    assert report.args[0] == "report"
    built = cli_report(report.args)
    assert built.code in (0, None)
    assert built.pdf.read_bytes()[:5] == b"%PDF-"
    assert report.args == DEFAULT_ARGV, "tests/test_report.py checks the report of this command"


def test_every_command_is_known():
    for block in TOUR_BLOCKS:
        for c in commands(block):
            assert c.kind in ("cli", "python", "shell"), f"README: cannot run {c.line!r}"


def test_every_long_command_is_covered_in_the_default_run():
    for block in TOUR_BLOCKS:
        for c in commands(block):
            if not c.long:
                continue
            key = next((k for k in LONG if " ".join(c.args).startswith(k)), None)
            assert key, f"README: {c.line!r} takes minutes; say in LONG how it is covered"
            if LONG[key].startswith("--"):
                continue
            module, test = LONG[key].split("::")
            source = (ROOT / "tests" / f"{module}.py").read_text()
            assert re.search(rf"^def {test}\(", source, flags=re.M), LONG[key]


# ---- running the blocks ----------------------------------------------------------------------
@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A scratch repository folder: models/, studies/, benchmarks/ linked, ../shared beside."""
    work = tmp_path / "hydrodesign"
    work.mkdir()
    for name in ("models", "studies", "benchmarks"):
        (work / name).symlink_to(ROOT / name)
    if SHARED.is_dir():
        (tmp_path / "shared").symlink_to(SHARED)
    monkeypatch.chdir(work)
    return work


def run(c: Command, work: Path, quick: bool = False) -> None:
    if "../shared/" in c.line and not SHARED.is_dir():
        pytest.skip(f"shared folder not found at {SHARED}")
    if c.kind == "cli":
        from hydrodesign.cli import main

        assert main(list(c.args)) in (0, None), c.line
        return
    argv = [sys.executable, *c.args] if c.kind == "python" else list(c.argv)
    if quick:
        argv.append(LONG[next(k for k in LONG if " ".join(c.args).startswith(k))])
    out = subprocess.run(argv, cwd=work, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"{c.line}: {out.stderr[-2000:]}"
    if c.kind == "python" and c.args[0].startswith("benchmarks/"):
        assert "ratio" in out.stdout.strip().splitlines()[-1]  # each prints its ratio last


def _block_id(block: int) -> str:
    first = next((c for c in commands(block) if c.kind != "shell"), commands(block)[0])
    return f"block{block}:{' '.join(first.args[:2])}"


@pytest.mark.parametrize("block", TOUR_BLOCKS, ids=_block_id)
def test_block_runs(block, folder):
    """The block's commands in order; a long one in its quick variant, or left to the test
    named in LONG."""
    for c in commands(block):
        if not c.long:
            run(c, folder)
            continue
        key = next(k for k in LONG if " ".join(c.args).startswith(k))
        if LONG[key].startswith("--"):
            run(c, folder, quick=True)


@pytest.mark.slow
@pytest.mark.parametrize("block", [b for b in TOUR_BLOCKS if any(c.long for c in commands(b))],
                         ids=_block_id)
def test_block_runs_as_written(block, folder):
    for c in commands(block):
        run(c, folder)


def test_python_snippet_runs(tmp_path, monkeypatch):
    block = re.findall(r"```python\n(.*?)```", README, flags=re.S)[0]
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    assert (tmp_path / "dp.png").stat().st_size > 0
