"""Module and function sizes of the library (issue 33): no module over
:data:`MAX_MODULE_LINES` lines and no function over :data:`MAX_FUNCTION_LINES`, except a
function that is one block of equations (:data:`EQUATION_BLOCKS`, each with its reason) and
the places still to split (:data:`TO_SPLIT`, each with what it mixes). A new module or function
over the limits fails, and so does an exception that no longer needs its entry (so the lists
only shrink).
"""

from __future__ import annotations

import ast
from pathlib import Path

from test_docstrings import REDESIGN_PENDING

REPO = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80

#: Functions that are one block of equations, read against their source in one piece.
EQUATION_BLOCKS = {
    "hydrodesign/components/actuator.py:Actuator.build":
        "the actuator's equations, seed (2.27)-(2.33): chambers, leakages, end stops, friction",
    "hydrodesign/components/valve/two_stage.py:flapper_nozzle_valve":
        "the two-stage valve's equations (2.1)-(2.19), each effect switched where it is written",
}

#: Modules and functions over the limits that still mix several concerns (the next splits).
TO_SPLIT = {
    "hydrodesign/identification/sidf.py": "the estimator, free-response removal and the table",
    "hydrodesign/modelfile.py": "parsing, components, connections, lines and the platform",
    "hydrodesign/core/simulate.py:simulate": "input checks, grid, the integration methods",
    "hydrodesign/core/system.py:System.flatten": "composition, elimination and checks",
    "hydrodesign/core/trim.py:trim": "problem set-up, the Newton and Ipopt solves, checks",
    "hydrodesign/cushion/design.py:CushionProblem.solve": "the time-domain design NLP set up "
                                                          "and solved in one body",
    "hydrodesign/cushion/design.py:CushionProblem._solve_position":
        "the design NLP in the travelled distance set up and solved in one body",
    "hydrodesign/report/chapters/control.py:_control_design": "computes and renders",
    "hydrodesign/report/chapters/identification.py:identification": "renders every table",
    "hydrodesign/report/chapters/linear.py:linear_analysis": "computes and renders",
    "hydrodesign/report/chapters/lines.py:transmission_lines": "computes and renders",
    "hydrodesign/report/diagnosis_chapter.py:diagnosis_content": "renders every table",
    "hydrodesign/studies/flapper_nozzle.py:run": "every figure of the study in one body",
    "hydrodesign/studies/spool_flow.py:run": "every figure of the study in one body",
    "hydrodesign/studies/step_responses.py:run": "every figure of the study in one body",
}


def _functions(node: ast.AST, prefix: str = "") -> list[tuple[str, int]]:
    """(qualified name, lines) of every function in ``node``, methods and nested ones too."""
    out = []
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.ClassDef):
            out += _functions(child, f"{prefix}{child.name}.")
        elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
            out.append((f"{prefix}{child.name}", child.end_lineno - child.lineno + 1))
            out += _functions(child, f"{prefix}{child.name}.")
    return out


def oversized() -> dict[str, int]:
    """``path`` or ``path:Qualified.name`` → lines, of every module and function of the
    library over the limits (hydrodesign/diagnosis/ excluded until its redesign)."""
    out: dict[str, int] = {}
    for path in sorted((REPO / "hydrodesign").rglob("*.py")):
        rel = path.relative_to(REPO).as_posix()
        if rel.startswith(REDESIGN_PENDING):
            continue
        source = path.read_text(encoding="utf-8")
        if len(source.splitlines()) > MAX_MODULE_LINES:
            out[rel] = len(source.splitlines())
        out.update({f"{rel}:{name}": size for name, size in _functions(ast.parse(source))
                    if size > MAX_FUNCTION_LINES})
    return out


def test_no_module_or_function_over_the_limits():
    found = oversized()
    new = {k: v for k, v in found.items() if k not in EQUATION_BLOCKS and k not in TO_SPLIT}
    assert not new, f"over {MAX_MODULE_LINES} lines per module / {MAX_FUNCTION_LINES} per " \
                    f"function: {new}"


def test_every_exception_is_still_needed():
    found = oversized()
    stale = [k for k in (*EQUATION_BLOCKS, *TO_SPLIT) if k not in found]
    assert not stale, f"within the limits now, remove from the lists: {stale}"
