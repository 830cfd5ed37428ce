"""Transcriptions against analytic solutions, with their observed order of accuracy."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from solver.transcription import Transcription


def solve_oscillator(scheme: str, intervals: int, duration: float = 2.0) -> np.ndarray:
    """x'' = −x, x(0) = 1, x'(0) = 0 by collocation defects alone (a root-finding NLP)."""
    tr = Transcription(scheme, intervals)
    x = ca.MX.sym("x", 2, tr.n_points)
    f = ca.vertcat(x[1, :], -x[0, :])
    g = ca.vertcat(ca.vec(tr.defects(x, f, duration)), x[0, 0] - 1.0, x[1, 0])
    nlp = ca.nlpsol(
        "s",
        "ipopt",
        {"x": ca.vec(x), "f": 0, "g": g},
        {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12},
    )
    sol = nlp(x0=np.zeros(2 * tr.n_points), lbg=0, ubg=0)
    return np.asarray(sol["x"]).reshape((2, tr.n_points), order="F")


@pytest.mark.parametrize(("scheme", "order"), [("trapezoidal", 2), ("hermite_simpson", 4)])
def test_observed_order_of_accuracy(scheme: str, order: int) -> None:
    errors = []
    for n in (8, 16, 32):
        x = solve_oscillator(scheme, n)
        errors.append(abs(x[0, -1] - math.cos(2.0)))
    observed = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert observed[-1] == pytest.approx(order, abs=0.3), observed


@pytest.mark.parametrize(("scheme", "order"), [("trapezoidal", 2), ("hermite_simpson", 4)])
def test_quadrature_order(scheme: str, order: int) -> None:
    errs = []
    for n in (8, 16):
        tr = Transcription(scheme, n)
        t = tr.tau * math.pi
        errs.append(abs(math.pi * float(np.sin(t) @ tr.quadrature) - 2.0))
    assert math.log2(errs[0] / errs[1]) == pytest.approx(order, abs=0.2)


def test_points_and_weights() -> None:
    tr = Transcription("hermite_simpson", 5)
    assert tr.n_points == 11 and list(tr.mesh_points) == [0, 2, 4, 6, 8, 10]
    assert tr.quadrature.sum() == pytest.approx(1.0)
    assert Transcription("trapezoidal", 5).quadrature.sum() == pytest.approx(1.0)


def test_bad_transcription_rejected() -> None:
    with pytest.raises(ValueError, match="unknown scheme"):
        Transcription("euler", 10)
    with pytest.raises(ValueError, match="intervals"):
        Transcription("trapezoidal", 1)
