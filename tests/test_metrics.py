"""Agreement metrics against independent oracles (Veerkamp et al. 2021, §2.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tuner.evaluation import (
    PredictedCurves,
    r2_determination,
    r2_pearson,
    rmse,
    rmse_in_sd,
    score_curves,
)
from tuner.normative import load_normative


def test_hand_computed_small_arrays() -> None:
    # pred = [1, 2, 3], ref = [1, 2, 4]: deviations dp = [-1, 0, 1], dr = [-4, -1, 5]/3,
    # Σdp·dr = 3, Σdp² = 2, Σdr² = 14/3 → r² = 9 / (28/3) = 27/28;
    # SS_res = 1, SS_tot = 14/3 → 1 − SS_res/SS_tot = 11/14; RMSE = √(1/3).
    pred, ref = [1.0, 2.0, 3.0], [1.0, 2.0, 4.0]
    assert r2_pearson(pred, ref) == pytest.approx(27 / 28, rel=1e-12)
    assert r2_determination(pred, ref) == pytest.approx(11 / 14, rel=1e-12)
    assert rmse(pred, ref) == pytest.approx(math.sqrt(1 / 3), rel=1e-12)
    assert rmse_in_sd(pred, ref, [1.0, 2.0, 3.0]) == pytest.approx(math.sqrt(1 / 3) / 2, rel=1e-12)


def test_anticorrelated_curve_has_r2_one_but_negative_cod() -> None:
    ref = np.array([0.0, 1.0, 0.0, -1.0])
    # The paper's R² is a squared correlation: a mirror image explains all variance.
    assert r2_pearson(-ref, ref) == pytest.approx(1.0)
    # SS_res = Σ(2·ref)² = 8, SS_tot = 2 → 1 − 4 = −3.
    assert r2_determination(-ref, ref) == pytest.approx(-3.0)


def test_constant_prediction_explains_nothing() -> None:
    assert r2_pearson([2.0, 2.0, 2.0], [1.0, 2.0, 4.0]) == 0.0


def test_shape_mismatch_rejected() -> None:
    with pytest.raises(ValueError, match="equal length"):
        r2_pearson([1.0, 2.0], [1.0, 2.0, 3.0])


def _curves(values: np.ndarray, names: tuple[str, ...], grid: np.ndarray) -> PredictedCurves:
    return PredictedCurves(
        variables=names,
        grid=grid,
        values=values,
        heel_strike_time_s=0.0,
        pelvis_tilt_offset_deg=0.0,
    )


def test_normative_mean_against_itself() -> None:
    ns = load_normative("recommended")
    variables, categories, r2_all, cod_all, rmse_all = score_curves(
        _curves(np.array(ns.mean), ns.variables, ns.grid), ns
    )
    for v in variables:
        assert v.r2 == pytest.approx(1.0, abs=1e-12), v.variable
        assert v.r2_cod == pytest.approx(1.0, abs=1e-12), v.variable
        if v.category == "excitations":
            assert v.rmse_sd is None
        else:
            assert v.rmse_sd == pytest.approx(0.0, abs=1e-12), v.variable
    assert [c.category for c in categories] == ["grf", "angles", "moments", "powers", "excitations"]
    assert r2_all == pytest.approx(1.0) and cod_all == pytest.approx(1.0)
    assert rmse_all == pytest.approx(0.0, abs=1e-12)


def test_scaled_copy() -> None:
    ns = load_normative("schwartz2008_free")
    scale = 1.5
    variables, categories, r2_all, _, rmse_all = score_curves(
        _curves(scale * np.array(ns.mean), ns.variables, ns.grid), ns
    )
    expected_rmse_sd = []
    for k, v in enumerate(variables):
        mean, sd = ns.mean[k], ns.sd[k]
        assert v.r2 == pytest.approx(1.0, abs=1e-12)
        # (1.5·y − y) = 0.5·y: RMSE = 0.5·‖y‖/√n; SS_res = 0.25·Σy².
        assert v.r2_cod == pytest.approx(
            1 - 0.25 * np.sum(mean**2) / np.sum((mean - mean.mean()) ** 2), rel=1e-9
        )
        if v.rmse_sd is not None:
            want = 0.5 * np.linalg.norm(mean) / math.sqrt(mean.size) / sd.mean()
            assert v.rmse_sd == pytest.approx(want, rel=1e-9)
    assert r2_all == pytest.approx(1.0)
    for c in categories:
        members = [v for v in variables if v.category == c.category]
        if c.rmse_sd is not None:
            expected_rmse_sd.append(c.rmse_sd)
            assert c.rmse_sd == pytest.approx(
                np.mean([v.rmse_sd for v in members if v.rmse_sd is not None])
            )
    assert rmse_all == pytest.approx(np.mean(expected_rmse_sd))
    assert "excitations" not in [c.category for c in categories if c.rmse_sd is not None]


def test_phase_shifted_copy_matches_numpy() -> None:
    ns = load_normative("recommended")
    shift = 5  # samples of 2 %: 10 % of the cycle
    # Rotate the periodic samples 0…98 %, then repeat the first at 100 %.
    rolled = np.roll(np.array(ns.mean)[:, :-1], -shift, axis=1)
    rolled = np.concatenate([rolled, rolled[:, :1]], axis=1)
    variables, categories, r2_all, _, _ = score_curves(_curves(rolled, ns.variables, ns.grid), ns)
    per_category: dict[str, list[float]] = {}
    for k, v in enumerate(variables):
        want_r2 = np.corrcoef(rolled[k], ns.mean[k])[0, 1] ** 2
        assert v.r2 == pytest.approx(want_r2, rel=1e-9), v.variable
        assert v.r2 < 0.999, v.variable  # a 10 % shift must be visible
        if v.rmse_sd is not None:
            want = np.sqrt(np.mean((rolled[k] - ns.mean[k]) ** 2)) / np.mean(ns.sd[k])
            assert v.rmse_sd == pytest.approx(want, rel=1e-9)
        per_category.setdefault(v.category, []).append(want_r2)
    for c in categories:
        assert c.r2 == pytest.approx(np.mean(per_category[c.category]), rel=1e-9)
    assert r2_all == pytest.approx(np.mean([np.mean(x) for x in per_category.values()]))
