"""The front door: load a model, trim it, linearise it, its frequency response, simulate it,
identify and diagnose it, with quantities given with their units and signals named as
everywhere else in hydrodesign (``actuator.x``, or an alias of the model's ``[signals]``).

    import hydrodesign as hd
    m = hd.load_model()                     # the embedded SIMONA-like actuator
    op = hd.trim(m, x="575 mm")             # the model's [operating_point], x overridden
    lin = hd.linearise(m, op, inputs="u", outputs="dp")
    fr = hd.bode(lin, "u", "dp")

Values are text with a unit (``"575 mm"``, ``"2 kN"``, :mod:`hydrodesign.units`) or a number
in SI; names may be aliases. Each function refuses bad input with an
:class:`~hydrodesign.errors.InputError` naming the value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .modelfile import ModelInfo, resolve_values
from .units import to_si


def load_model(path: str | Path | None = None, lines: str | None = None) -> ModelInfo:
    """The model of the TOML file ``path`` (``None``: the embedded default), its lines in
    the representation ``lines`` (``"modal:4"``, ``"lumped:16"``, ``"volume"``; ``None``: each
    line's own), :func:`hydrodesign.modelfile.load_model`. ``.dae`` is the flattened system,
    ``.operating_point`` the file's operating point (SI)."""
    from .modelfile import load_model as _load

    return _load(path, lines=lines)[1]


def _dae(model):
    return model.dae if isinstance(model, ModelInfo) else model


def _si(dae, values: Mapping[str, Any], where: str,
        kinds: Sequence[str] = ("state", "input", "parameter")) -> dict[str, float]:
    """``values`` by qualified name in SI: text with a unit through
    :func:`~hydrodesign.modelfile.resolve_values`, numbers taken as SI (written with their
    declared unit for the same checks of name, kind and range)."""
    text = {k: v for k, v in values.items() if isinstance(v, str)}
    out = resolve_values(dae, text, lambda n: f"{where} {n}", kinds=kinds)
    for name, value in values.items():
        if name in text:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
            raise InputError(f"{where} {name}: expected text with a unit or a number in SI, "
                             f"got {type(value).__name__} {value!r}")
        out.update(resolve_values(dae, {name: f"{float(value)!r} {dae.signal(name).unit}"
                                        if dae.signal(name).unit not in ("", "1")
                                        else float(value)},
                                  lambda n: f"{where} {n}", kinds=kinds))
    return out


def trim(model, at: Mapping[str, Any] | None = None, free: Sequence[str] | None = None,
         **values: Any):
    """The steady state of ``model`` (a loaded model or a Dae): its ``[operating_point]``
    overridden by ``at`` and by ``values`` (``x="575 mm"``; the keywords are aliases or
    plain names, ``at`` also takes qualified names), ``free`` the inputs the trim adjusts
    (default: the model's ``[trim] free``). :func:`hydrodesign.core.trim.trim`."""
    from .core.trim import trim as _trim

    dae = _dae(model)
    point = dict(model.operating_point) if isinstance(model, ModelInfo) else {}
    point.update(_si(dae, {**(at or {}), **values}, "trim:"))
    chosen = None if free is None else [dae.canonical(n) for n in _names(free)]
    return _trim(dae, at=point, free=chosen)


def _names(names: str | Sequence[str] | None) -> list[str] | None:
    return [names] if isinstance(names, str) else None if names is None else list(names)


@dataclass
class LinearModel:
    """A linear model ``ẋ = A x + B u``, ``y = C x + D u`` at an operating point, its signals
    named as in the model (``actuator.x``). :meth:`to_statespace` hands it to python-control
    (whose names write ``actuator:x``, the dot being reserved there)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    operating_point: Any = field(repr=False)
    aliases: dict[str, str] = field(default_factory=dict, repr=False)
    statespace: Any = field(default=None, repr=False)

    def to_statespace(self):
        """The ``control.StateSpace`` (:func:`hydrodesign.core.linearise.linearise`)."""
        return self.statespace

    def as_dict(self) -> dict[str, Any]:
        """A, B, C, D as lists, the signal names and the operating point (SI), as
        ``hydrodesign linearize --json`` writes them."""
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "states": self.states, "inputs": self.inputs,
                "outputs": self.outputs, "operating_point": self.operating_point.as_dict()}


def linearise(model, op, inputs: str | Sequence[str] | None = None,
              outputs: str | Sequence[str] | None = None) -> LinearModel:
    """The linear model of ``model`` at ``op`` (from :func:`trim`) from ``inputs`` to
    ``outputs`` (a name or names, aliases ok; default: every input / output), exact CasADi
    Jacobians with the algebraic variables eliminated
    (:func:`hydrodesign.core.linearise.linearise`)."""
    from .core.linearise import dotted
    from .core.linearise import linearise as _linearise

    dae = _dae(model)
    ins, outs = _names(inputs), _names(outputs)
    ss = _linearise(dae, op, inputs=ins, outputs=None if outs is None else
                    [dae.canonical(n) for n in outs])
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    return LinearModel(A, B, C, D, [dotted(n) for n in ss.state_labels],
                       [dotted(n) for n in ss.input_labels],
                       [dotted(n) for n in ss.output_labels], op, dict(dae.aliases), ss)


def bode(linear, input: str, output: str, f_hz: Sequence[float] | None = None):
    """The frequency response ``output``/``input`` of a :class:`LinearModel` (or a
    ``control.StateSpace``) at ``f_hz`` (default: 0.1 Hz to 1 kHz),
    :func:`hydrodesign.core.frequency.bode`; ``.f_hz``, ``.mag_db``, ``.phase_deg``,
    ``.plot()``, ``.to_csv(path)``."""
    from .core.frequency import bode as _bode

    ss = linear.statespace if isinstance(linear, LinearModel) else linear
    return _bode(ss, input, output, f_hz=None if f_hz is None else np.asarray(f_hz, float))


def simulate(model, duration: str | float, inputs: Mapping[str, Any] | None = None,
             x0=None, points: int = 1001, outputs: Sequence[str] | None = None):
    """The non-linear time response of ``model`` over ``duration`` (``"1 s"`` or seconds) at
    ``points`` samples, from ``x0`` (an operating point of :func:`trim`; default the model's
    trimmed operating point); ``inputs`` maps input names to time functions
    (:func:`hydrodesign.core.simulate.sine`, ``step``, ...) or held values (text with a unit
    or SI). :func:`hydrodesign.core.simulate.simulate`; ``result["actuator.x"]``."""
    from .core.simulate import simulate as _simulate

    dae = _dae(model)
    t_end = to_si(duration, "s", "simulate: duration") if isinstance(duration, str) \
        else float(duration)
    if not t_end > 0:
        raise InputError(f"simulate: duration {duration!r} must be positive")
    if x0 is None:
        x0 = trim(model)
    held = {n: v for n, v in (inputs or {}).items() if isinstance(v, str | int | float)}
    u = {n: f for n, f in (inputs or {}).items() if n not in held}
    u.update(_si(dae, held, "simulate:", ("input",)))
    return _simulate(dae, np.linspace(0.0, t_end, int(points)), inputs=u, x0=x0,
                     outputs=None if outputs is None else list(outputs))


def identify(campaign, model: str | None = None, **options):
    """Grey-box identification of ``model`` (model-file text; default: the campaign's nominal
    model) from ``campaign`` (a folder or a read campaign):
    :func:`hydrodesign.identification.identify`."""
    from .identification import identify as _identify

    return _identify(_campaign(campaign), model, **options)


def diagnose(campaign, model: str | None = None, **options):
    """The sim-to-real gap of ``model`` (model-file text; default: the campaign's nominal
    model) on ``campaign`` (a folder or a read campaign): :func:`hydrodesign.diagnosis.diagnose`."""
    from .diagnosis import diagnose as _diagnose

    return _diagnose(_campaign(campaign), model, **options)


def _campaign(campaign):
    if isinstance(campaign, str | Path):
        from .identification.campaign import read_campaign

        return read_campaign(campaign)
    return campaign
