"""Issue 6, item 6: the valve-choice study (studies/valve_choice.py) against the loop analysis
from first principles.

Above the hydraulic resonance the chambers are a capacitance between valve flow and ΔP, so the
proportional ΔP loop is L(s) ≈ K·K_q·k_h·G_v(s/λ)/s (K_q the valve flow gain, k_h = E(1/V₁ +
1/V₂), G_v the valve's spool response, λ its speed factor). Hence:

- (a) the loop crosses −180° where the valve lags 90°: f₁₈₀ → f_v (the valve's −90° frequency);
- (b) K_c ∝ λ/K_q: K_c(2λ)/K_c(λ) → 2 with an error of order (ω_h/ω_v)² (or smaller), i.e. at
  least about four times smaller per doubling of λ, and K_c·Q_N does not depend on the rated
  flow;
- (c) limiting cases with an ideal flow-source valve (models/flow_source_actuator.toml): without
  a spool lag the loop has relative degree 1, with a first-order lag 2 and a phase that stays
  above −180° (the hydraulic damping b/M + K_c k_h exceeds the mechanical zero b/M), so the
  critical gain is unbounded; with a second-order lag ω_s²/(s² + 2ζω_s s + ω_s²) the crossing is
  at ω_s, where |G_v| = 1/(2ζ), so K_c ∝ ζ (at fixed ω_s) and K_c ∝ ω_s (at fixed ζ, ω_s ≫ ω_h);
- (d) the robust dynamic loop of the study is stable with |S| ≤ 2 and beats the best
  proportional gain at each valve bandwidth (issue 6, Must-show 2, now across the valve choice).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from hydrodesign.control.dp_loop import critical_gain
from hydrodesign.control.loops import nyquist_critical_gain
from hydrodesign.control.plant import plant_cases
from hydrodesign.modelfile import loads_model
from hydrodesign.study import check_result, list_studies, load_study
from hydrodesign.sweep import using

FLOW_SOURCE = Path(__file__).resolve().parents[1] / "models" / "flow_source_actuator.toml"
LAGS = "spool_lag = false, spool_lag_second_order = false"


@pytest.fixture(scope="module")
def study():
    return load_study("valve_choice")


@pytest.fixture(scope="module")
def ladder(study):
    """K_c of the default at λ = 1, 2, 4, 8 (rated flow as built) and at λ = 4 with twice the
    rated flow."""
    rows = {lam: study.evaluate({"valve_scale": lam, "flow_scale": 1.0, "robust": False})
            for lam in (1.0, 2.0, 4.0, 8.0)}
    rows["q2"] = study.evaluate({"valve_scale": 4.0, "flow_scale": 2.0, "robust": False})
    return rows


def test_study_is_listed():
    assert "valve_choice" in [s.name for s in list_studies()]


def test_critical_gain_grows_with_valve_bandwidth_as_predicted(ladder):
    """(a), (b): the deviation K_c(2λ)/(2K_c(λ)) − 1 from K_c ∝ λ is small (< 2 % from λ = 1),
    shrinks at least threefold per doubling (the (ω_h/ω_v)² law: fourfold, or faster where
    corrections of both signs cancel) and is below 0.1 % from λ = 4 to 8; f₁₈₀ approaches
    f_v."""
    lams = (1.0, 2.0, 4.0, 8.0)
    dev = [abs(ladder[b]["K_c_per_bar"] / (2 * ladder[a]["K_c_per_bar"]) - 1)
           for a, b in zip(lams, lams[1:], strict=False)]
    assert dev[0] < 0.02, dev
    assert all(a / b > 3.0 for a, b in zip(dev, dev[1:], strict=False)), dev
    assert dev[-1] < 1e-3, dev
    f_ratio = [ladder[lam]["f180_Hz"] / ladder[lam]["f_v_Hz"] for lam in lams]
    assert abs(f_ratio[-1] - 1) < 0.03, f_ratio
    assert abs(f_ratio[-1] - 1) < abs(f_ratio[0] - 1), f_ratio


def test_critical_gain_is_inverse_to_rated_flow(ladder):
    """(b): doubling the rated flow (the port width) halves K_c: K_c·Q_N within 3 %."""
    a, b = ladder[4.0]["K_c_Q_N_bar_L_per_min"], ladder["q2"]["K_c_Q_N_bar_L_per_min"]
    assert b == pytest.approx(a, rel=0.03)
    assert ladder["q2"]["v_max_m_per_s"] == pytest.approx(2 * ladder[4.0]["v_max_m_per_s"])


def _flow_source(effects: str, **params: str):
    text = FLOW_SOURCE.read_text(encoding="utf-8")
    assert LAGS in text
    text = text.replace(LAGS, effects)
    head = "[components.valve.parameters]\n"
    assert head in text
    text = text.replace(head, head + "".join(f'{k} = "{v}"\n' for k, v in params.items()))
    _, info = loads_model(text, "flow_source_variant.toml")
    return plant_cases(info.dae, [0.575])[0]


def _k_f180(case) -> tuple[float, float]:
    k = critical_gain(case, k_hi=1.0)
    f = np.geomspace(1.0, 5000.0, 6000)
    return k, nyquist_critical_gain(f, case.frf("actuator.dp", 2 * np.pi * f))[0]


def test_ideal_flow_source_valve_has_unbounded_critical_gain():
    """(c): no lag or a first-order spool lag: no proportional gain destabilises the loop."""
    assert critical_gain(_flow_source(LAGS), k_hi=1.0) == np.inf
    assert critical_gain(_flow_source("spool_lag = true, spool_lag_second_order = false"),
                         k_hi=1.0) == np.inf


def test_second_order_lag_alone_sets_the_critical_gain():
    """(c): with a second-order spool lag the loop crosses −180° at ω_s, K_c ∝ ζ and K_c ∝ ω_s
    (the lag is the only remaining limit)."""
    second = "spool_lag = false, spool_lag_second_order = true"
    k1, f1 = _k_f180(_flow_source(second, f_s="200 Hz", zeta_s="0.7"))
    k2, f2 = _k_f180(_flow_source(second, f_s="200 Hz", zeta_s="0.35"))
    k3, f3 = _k_f180(_flow_source(second, f_s="400 Hz", zeta_s="0.7"))
    assert np.isfinite(k1)
    assert f1 == pytest.approx(200.0, rel=0.01) and f2 == pytest.approx(200.0, rel=0.01)
    assert f3 == pytest.approx(400.0, rel=0.01)
    assert k1 / k2 == pytest.approx(2.0, rel=0.01)
    assert k3 / k1 == pytest.approx(2.0, rel=0.02)


def test_quick_study_robust_loop_beats_proportional(study, tmp_path, monkeypatch):
    """(d) on a two-point grid (λ = 1, 2, rated flow as built), run through the study's
    ``run``: CSV and figure written, the robust loop solved, stable, |S| ≤ 2 (grid tolerance),
    above the best proportional bandwidth, and both bandwidths rise with the valve
    bandwidth."""
    monkeypatch.setattr(study, "grid", lambda quick: ([1.0, 2.0], [1.0]))
    with using("serial"):
        res = check_result(study.run(tmp_path, True), "valve_choice")
    rows = list(csv.DictReader(open(res["csv"][0], encoding="utf-8")))
    assert len(rows) == 2 and Path(res["figures"][0]).stat().st_size > 5000
    for r in rows:
        assert r["robust_status"] == "Solve_Succeeded" and r["robust_stable"] == "True", r
        assert float(r["robust_peak_S"]) <= 2.0 * 1.02
        assert float(r["f_robust_Hz"]) > 1.5 * float(r["f_prop_Hz"]), r
    lo, hi = sorted(rows, key=lambda r: float(r["valve_scale"]))
    assert float(hi["f_prop_Hz"]) > float(lo["f_prop_Hz"])
    assert float(hi["f_robust_Hz"]) > float(lo["f_robust_Hz"])
    assert all(np.isfinite(v) for v in res["numbers"].values())
