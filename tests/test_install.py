"""The package installed as a user installs it (``pip install .``, not editable) into a fresh
virtual environment in a temporary folder outside the repository (issue 33): every module
imports from the installed copy, the package data the report reads are there, and
``hydrodesign report`` on the embedded default writes its PDF from any folder. Both install
(about 15 s, the report about 2 minutes) and are slow; the default run checks the packaging
itself (:func:`test_the_package_ships_what_it_reads`).

The environment gets the dependencies from this interpreter's site-packages through a
``.pth`` line (a path only: the ``.pth`` files there, this checkout's editable install among
them, are not run), so that nothing is downloaded but the build backend of ``pip install``.
"""

from __future__ import annotations

import fnmatch
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Imports every module of the installed package from a folder without a checkout and checks
#: the package data; prints where hydrodesign came from.
CHECK = """
import importlib, importlib.resources, pkgutil, sys
import hydrodesign
for m in pkgutil.walk_packages(hydrodesign.__path__, "hydrodesign."):
    if m.name != "hydrodesign.__main__":
        importlib.import_module(m.name)
files = importlib.resources.files("hydrodesign")
for rel in ("data/default.toml", "report/template.typ"):
    assert files.joinpath(rel).is_file(), rel
from hydrodesign.report.chapters.valve import STUDIES
for s in STUDIES:
    assert callable(importlib.import_module(f"hydrodesign.studies.{s.name}").run), s.name
print(hydrodesign.__file__)
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The fresh environment's python, hydrodesign installed into it from this checkout."""
    root = tmp_path_factory.mktemp("installed")
    assert not root.resolve().is_relative_to(REPO)
    subprocess.run([sys.executable, "-m", "venv", str(root / "venv")], check=True)
    python = root / "venv" / "bin" / "python"
    purelib = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()"
                              "['purelib'])"], check=True, capture_output=True,
                             text=True).stdout.strip()
    (Path(purelib) / "_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([python, "-m", "pip", "install", "-q", "--no-deps", "--ignore-installed",
                    str(REPO)], check=True, capture_output=True, cwd=root)
    return python


def test_the_package_ships_what_it_reads():
    """Every folder of hydrodesign/ with modules is a package (``packages.find`` installs it),
    every other file in it matches ``package-data``, and no module outside the study runner
    (hydrodesign/study.py, which runs the repository's scripts) reaches above the package."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    globs = config["setuptools"]["package-data"]["hydrodesign"]
    package = REPO / "hydrodesign"
    for folder in {p.parent for p in package.rglob("*.py")}:
        assert (folder / "__init__.py").is_file(), folder
    data = [p.relative_to(package).as_posix() for p in package.rglob("*")
            if p.is_file() and p.suffix not in (".py", ".pyc")]
    for rel in data:
        assert any(fnmatch.fnmatch(rel, g) for g in globs), f"{rel} is not package data"
    assert {"data/default.toml", "report/template.typ"} <= set(data)
    for path in package.rglob("*.py"):
        if path.name != "study.py":
            text = path.read_text(encoding="utf-8")
            assert "studies_dir" not in text and "parents[1]" not in text, path


@pytest.mark.slow
def test_installed_copy_imports_and_has_its_data(installed, tmp_path):
    out = subprocess.run([installed, "-c", CHECK], cwd=tmp_path, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    where = Path(out.stdout.strip().splitlines()[-1]).resolve()
    assert where.is_relative_to(installed.parents[1]), where  # the copy, not the checkout


@pytest.mark.slow
def test_installed_copy_writes_the_report(installed, tmp_path):
    """``hydrodesign report`` of the installed copy, from a folder without a checkout (the
    fast test above covers the imports and data it needs)."""
    out = subprocess.run([installed.parent / "hydrodesign", "report", "--out", "r.pdf"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "r.pdf").read_bytes()[:5] == b"%PDF-"
