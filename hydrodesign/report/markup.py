"""Typst markup builders: escaped text, numbers, tables, figures and equations.

Every piece of user text (model names, meanings, sources, component docstrings) goes through
:func:`esc` before it reaches the Typst source, so that ``_``, ``*``, ``#``, ``$``, ``@``, ``<``
and the other markup characters print as themselves instead of starting emphasis, code, maths,
references or labels. Chapters build their markup from these helpers and never concatenate raw
user text.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

# Characters with a meaning in Typst markup; a backslash makes each one literal.
_SPECIAL = re.compile(r"([\\#$*_@<>\[\]`~/=\-+'\"%])")
_LABEL_OK = re.compile(r"[^A-Za-z0-9_.:-]")


class Markup(str):
    """Text that already is Typst markup (is not escaped again by the builders)."""

    __slots__ = ()


def esc(text: object) -> Markup:
    """``text`` as Typst markup that prints literally (newlines become spaces)."""
    if isinstance(text, Markup):
        return text
    flat = " ".join(str(text).split())
    return Markup(_SPECIAL.sub(r"\\\1", flat))


#: an identifier with underscores in plain text: ``x_f0``, ``P_s``, ``T_max``, ``x_s_max``,
#: ``Φ_m,nom``, ``alpha_air``, ``bulk_modulus``
_IDENTIFIER = re.compile(r"(?<![\w.])((?:[A-Za-z]\w*\.)*)([A-Za-zΑ-Ωα-ω\u0300-\u036f]+)"
                         r"((?:_[A-Za-z0-9]+)+(?:,[A-Za-z]+)?)(?![A-Za-z0-9_]|\.[A-Za-z0-9_])")
#: combining marks (the bar of x̄): not counted in the length of a symbol's stem
_COMBINING = re.compile("[\u0300-\u036f]")
_GREEK = {"alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "zeta": "ζ", "eta": "η",
          "theta": "θ", "kappa": "κ", "lambda": "λ", "mu": "μ", "nu": "ν", "rho": "ρ",
          "sigma": "σ", "tau": "τ", "phi": "φ", "psi": "ψ", "omega": "ω", "Phi": "Φ",
          "Delta": "Δ", "Omega": "Ω"}


def _literal(text: str) -> str:
    """``text`` with the markup characters escaped, spaces kept (a piece of :func:`prose`)."""
    return _SPECIAL.sub(r"\\\1", text)


def _symbol(match: re.Match) -> str:
    owner, base, subscript = match.group(1), match.group(2), match.group(3)[1:]
    stem = _COMBINING.sub("", base)
    stem = stem[1:] if len(stem) > 1 and stem[0] == "d" else stem  # a differential: dx̄_f
    if not owner and (len(stem) <= 2 or base in _GREEK):  # a symbol: x_f0 → x, subscript f0
        sub = _literal(subscript.replace("_", ","))
        return f"{_literal(_GREEK.get(base, base))}#sub[{sub}];"  # ";" ends the call
    return code(owner + base + "_" + subscript) + ";"  # a (qualified) name: monospace


def prose(text: object) -> Markup:
    """Plain text (a meaning, a source, a conclusion) as escaped markup with its symbols
    typeset: an identifier whose stem is one or two letters or a Greek letter's name is a
    symbol with a subscript (``x_f0`` → x#sub[f0], ``x_s_max`` → x#sub[s,max], ``alpha_air``
    → α#sub[air]); a longer one is a name and is set in monospace (``bulk_modulus``)."""
    if isinstance(text, Markup):
        return text
    flat = " ".join(str(text).split())
    parts, last = [], 0
    for m in _IDENTIFIER.finditer(flat):
        parts += [_literal(flat[last:m.start()]), _symbol(m)]
        last = m.end()
    parts.append(_literal(flat[last:]))
    return Markup("".join(parts))


def cell(content: object) -> Markup:
    """Table-cell content: :class:`Markup` is kept, anything else is escaped."""
    return content if isinstance(content, Markup) else esc(content)


def code(text: object) -> Markup:
    """``text`` in monospace (qualified names such as ``valve.x_s``)."""
    s = str(text).replace("\\", "\\\\").replace('"', '\\"')
    return Markup(f'#raw("{s}")')


def label(name: str) -> str:
    """A valid Typst label name made from ``name`` (for ``<label>`` and ``@label``)."""
    return _LABEL_OK.sub("-", name)


def section_label(title: str) -> str:
    """The label of the chapter titled ``title`` (given by the assembler, for :func:`ref`)."""
    return label(f"sec:{title.lower().replace(' ', '-')}")


def ref(name: str) -> Markup:
    """A reference ``@name`` to a figure, table or equation labelled with :func:`label`."""
    return Markup(f"@{label(name)}")


def number(value: float, digits: int = 4) -> Markup:
    """``value`` with ``digits`` significant digits; positional between 10⁻³ and 10⁶, otherwise
    as a power of ten (``1.23 · 10⁻⁶``)."""
    if value is None or not math.isfinite(value):
        return Markup("—" if value is None or math.isnan(value) else
                      ("∞" if value > 0 else "−∞"))
    if value == 0:
        return Markup("0")
    if 1e-3 <= abs(value) < 1e6:
        text = np.format_float_positional(value, precision=digits, unique=False,
                                          fractional=False, trim="-")
        return Markup(text.replace("-", "−"))
    exponent = math.floor(math.log10(abs(value)))
    mantissa = value / 10.0 ** exponent
    if round(abs(mantissa), digits - 1) >= 10:
        mantissa /= 10
        exponent += 1
    m = np.format_float_positional(mantissa, precision=digits - 1, unique=False, trim="-")
    m = m.replace("-", "−")
    return Markup(f"{m}\u2009·\u200910#super[{str(exponent).replace('-', '−')}]")


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def unit(text: str) -> Markup:
    """A unit written in pint syntax (``m^3/s``, ``N/(m/s)``, ``Pa*s``) as typeset text."""
    if text in ("", "1"):
        return Markup("–")
    pretty = re.sub(r"\^\(?(-?\d+)\)?", lambda m: m.group(1).translate(_SUPERSCRIPT), text)
    pretty = pretty.replace("**", "^").replace("*", "·").replace(" ", "")
    return esc(pretty)


@dataclass(frozen=True)
class Column:
    """A table column: header text, unit (shown under the header) and alignment."""

    header: str
    unit: str | None = None
    align: str = "left"
    width: str = "auto"

    def header_markup(self) -> Markup:
        head = cell(self.header)
        if self.unit is None:
            return Markup(f"*{head}*")
        shown = self.unit if isinstance(self.unit, Markup) else unit(self.unit)
        return Markup(f"*{head}* \\[{shown}\\]")


def _caption(caption: object, short: object | None) -> str:
    """Caption markup; with ``short``, the lists of figures/tables show the short form."""
    if short is None:
        return f"[{cell(caption)}]"
    return f"flex-caption([{cell(caption)}], [{cell(short)}])"


def table(columns: Sequence[Column], rows: Iterable[Sequence[object]], caption: object,
          name: str | None = None, groups: Sequence[tuple[int, object]] = (),
          short: object | None = None) -> Markup:
    """A numbered table (caption on top, header repeated on each page, booktabs rules).

    ``rows`` hold plain values (escaped) or :class:`Markup`; ``groups`` inserts a full-width
    group row ``(row_index, title)`` before the row with that index; ``short`` is the caption
    shown in the list of tables.
    """
    n = len(columns)
    widths = ", ".join(c.width for c in columns)
    aligns = ", ".join(c.align for c in columns)
    lines = [f"#figure(kind: table, caption: {_caption(caption, short)},",
             f"  table(columns: ({widths},), align: ({aligns},),",
             "    table.header(" + ", ".join(f"[{c.header_markup()}]" for c in columns) + "),"]
    group_at: dict[int, list[object]] = {}
    for i, title in groups:
        group_at.setdefault(i, []).append(title)
    count = 0
    for i, row in enumerate(rows):
        for title in group_at.get(i, []):
            lines.append(f"    table.cell(colspan: {n}, inset: (top: 0.7em))[_{cell(title)}_],")
        if len(row) != n:
            raise ValueError(f"table row {i} has {len(row)} cells for {n} columns")
        lines.append("    " + ", ".join(f"[{cell(v)}]" for v in row) + ",")
        count += 1
    if count == 0:
        lines.append(f"    table.cell(colspan: {n})[_none_],")
    lines.append("    table.hline(stroke: 0.8pt),")
    lines.append("  ))" + (f" <{label(name)}>" if name else ""))
    return Markup("\n".join(lines) + "\n")


def figure(path: str, caption: object, name: str | None = None, width: str = "100%",
           short: object | None = None) -> Markup:
    """A numbered figure showing the image file ``path`` (relative to the report root);
    ``short`` is the caption shown in the list of figures."""
    p = path.replace("\\", "/").replace('"', '\\"')
    tail = f" <{label(name)}>" if name else ""
    return Markup(f'#figure(image("{p}", width: {width}), caption: {_caption(caption, short)})'
                  f'{tail}\n')


def equation(math_markup: str, name: str | None = None) -> Markup:
    """A numbered display equation (``math_markup`` is Typst math, written by the code)."""
    tail = f" <{label(name)}>" if name else ""
    return Markup(f"$ {math_markup} ${tail}\n")


def paragraph(*parts: object) -> Markup:
    """A paragraph joined from escaped text and :class:`Markup` pieces."""
    return Markup(" ".join(cell(p) for p in parts) + "\n\n")


def heading(text: object, level: int = 2, name: str | None = None) -> Markup:
    """A (numbered) sub-heading inside a chapter, labelled ``name`` for :func:`ref` if given;
    level 1 is reserved for chapters."""
    tail = f" <{label(name)}>" if name else ""
    return Markup("=" * level + " " + cell(text) + tail + "\n")


def bullet_list(items: Iterable[object]) -> Markup:
    """A bullet list of escaped text / markup items."""
    return Markup("".join(f"- {cell(i)}\n" for i in items) + "\n")
