"""The library's docstrings and comments explain the code in the present tense (issue 33): no
work-log entry, no wall-clock timing of a past run, no "was X, now Y" history, no lab journal
of measured numbers (those belong in commit messages, tests and benchmarks).

"measured" is a physics word too: the measured SIDF, a measured signal. Each use must be one
of :data:`MEASURED_OK`; every other use reads as a record of a past run and is refused.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: Library folders skipped until their redesign (none left).
REDESIGN_PENDING: tuple[str, ...] = ()

#: What may follow "measured" (the physics uses: what was measured, not when or how long).
MEASURED_OK = (
    r"SIDF", r"data", r"part", r"spool", r"windows?", r"ones?", r"excitation", r"signals?",
    r"runs?", r"positions?", r"points?", r"means?", r"first(?:-harmonics?)?", r"chamber",
    r"velocity", r"time", r"relative", r"pressures?", r"piston", r"p_\w+", r"p\b", r"noise",
    r"harmonics", r"gain", r"centre", r"acceleration", r"values?", r"rest", r"amplitudes?",
    r"responses?", r"FRFs?", r"segments?", r"inputs?", r"outputs?", r"commands?", r"ΔP",
    r"record", r"quantit(?:y|ies)", r"levels?", r"campaigns?", r"\(normalised\)",
    r"``", r"\"", r"like a lab", r"in the cylinder", r"on the model's own", r"on long strokes",
    r"and\b",
    r"or\b", r",", r"\)", r"\.", r"$",
)

PATTERNS = {
    "work-log entry": r"\bsession\s+\d+",
    "wall-clock timing": r"\b(?:took|takes|ran in|runs in|needed|costs?)\s+(?:about\s+|~\s*)?"
                         r"\d+(?:\.\d+)?\s*(?:s|ms|min|minutes|seconds|h)\b"
                         r"|\b\d+(?:\.\d+)?\s*(?:s|ms)\s+(?:against|versus|vs\.?|instead of)\s+\d",
    "was/now history": r"\bwas\b[^.;]{0,60}\bnow\b|\b(?:previously|formerly|used to be|until "
                       r"now)\b|\bearlier (?:environment|version|session)s?\b",
    "measured as a log": r"\bmeasured\b(?!\s*(?:" + "|".join(MEASURED_OK) + r"))",
}


def commentary(source: str) -> list[tuple[int, str]]:
    """(line, text) of every docstring (module, class, function) and comment of ``source``,
    whitespace collapsed."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                out.append((node.body[0].lineno, " ".join(doc.split())))
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out.append((tok.start[0], " ".join(tok.string.split())))
    return out


def findings(source: str, where: str) -> list[str]:
    return [f"{where}:{line}: {kind}: ...{text[max(0, m.start() - 50):m.end() + 30]}..."
            for line, text in commentary(source) for kind, pattern in PATTERNS.items()
            for m in re.finditer(pattern, text)]


def library_files() -> list[Path]:
    return [p for p in sorted((REPO / "hydrodesign").rglob("*.py"))
            if not p.relative_to(REPO).as_posix().startswith(REDESIGN_PENDING)]


def test_library_commentary_has_no_history():
    bad = [f for p in library_files()
           for f in findings(p.read_text(encoding="utf-8"), p.relative_to(REPO).as_posix())]
    assert not bad, "\n".join(bad)


def test_the_checks_find_what_they_refuse_and_pass_physics():
    planted = '''"""The fit (session 12) took 3.4 s; it was slow, now fast.

    The measured SIDF against the model's; measured: 2.1 dB off.
    """
    # measured 0.92 s against 1.58 s
    '''
    kinds = [f.split(": ")[1] for f in findings(planted, "planted")]
    assert sorted(kinds) == sorted(["work-log entry", "wall-clock timing", "was/now history",
                                    "measured as a log", "wall-clock timing",
                                    "measured as a log"])
    physics = '"""The measured SIDF, the measured spool amplitude and ``df_centre="measured"``;\n' \
              'a 100 mm step in 0.3 s; the flow no longer grows with the stroke."""\n'
    assert findings(physics, "physics") == []
