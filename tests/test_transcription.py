"""Transcriptions against analytic solutions, with their observed order of accuracy."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from solver.problem import excitation_chatter
from solver.transcription import Transcription, refined_nodes

# The schemes' orders of accuracy at the nodes: 2 and 4 (Betts 2010 §4.6), 2s − 1 for
# s-stage Radau IIA (Hairer & Wanner 1996, Table 5.5).
ORDERS = [("trapezoidal", 2), ("hermite_simpson", 4), ("radau2", 3), ("radau3", 5)]


def graded(intervals: int) -> tuple[float, ...]:
    """Nodes crowded towards τ = 0: τ_k = (k/N)^1.5 (a smooth, non-uniform mesh)."""
    return tuple((np.arange(intervals + 1) / intervals) ** 1.5)


def solve_oscillator(
    scheme: str, intervals: int, duration: float = 2.0, nodes: tuple[float, ...] | None = None
) -> np.ndarray:
    """x'' = −x, x(0) = 1, x'(0) = 0 by collocation defects alone (a root-finding NLP)."""
    tr = Transcription(scheme, intervals, nodes)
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


@pytest.mark.parametrize("mesh", ["uniform", "graded"])
@pytest.mark.parametrize(("scheme", "order"), ORDERS)
def test_observed_order_of_accuracy(scheme: str, order: int, mesh: str) -> None:
    errors = []
    for n in (8, 16, 32):
        x = solve_oscillator(scheme, n, nodes=graded(n) if mesh == "graded" else None)
        errors.append(abs(x[0, -1] - math.cos(2.0)))
    observed = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert observed[-1] == pytest.approx(order, abs=0.3), observed


@pytest.mark.parametrize("mesh", ["uniform", "graded"])
@pytest.mark.parametrize(("scheme", "order"), ORDERS)
def test_quadrature_order(scheme: str, order: int, mesh: str) -> None:
    errs = []
    for n in (8, 16):
        tr = Transcription(scheme, n, graded(n) if mesh == "graded" else None)
        # eᵗ, not a function whose ends cancel the one-sided rules' errors.
        errs.append(abs(float(np.exp(tr.tau) @ tr.quadrature) - (math.e - 1.0)))
    assert math.log2(errs[0] / errs[1]) == pytest.approx(order, abs=0.2)


def stability_function(scheme: str, z: float) -> float:
    """x₁/x₀ over one interval of x' = λx with z = λh, by the defects alone."""
    tr = Transcription(scheme, 2)
    # Two intervals of h = 1/2 at duration 2 z: each interval's z is λ·T·(1/2) with λ = 1.
    x = ca.SX.sym("x", 1, tr.n_points)
    g = ca.vertcat(ca.vec(tr.defects(x, x, 2 * z)), x[0, 0] - 1.0)
    root = ca.rootfinder("r", "newton", ca.Function("g", [ca.vec(x)], [g]))
    values = np.asarray(root(np.ones(tr.n_points))).ravel()
    return float(values[tr.mesh_points[1]])


@pytest.mark.parametrize("z", [-0.5, -3.0])
def test_stability_functions_by_hand(z: float) -> None:
    # Hairer & Wanner 1996 §IV.3 and Table 5.5: the trapezoidal rule's (1 + z/2)/(1 − z/2),
    # two-stage Radau IIA's (1 + z/3)/(1 − 2z/3 + z²/6).
    assert stability_function("trapezoidal", z) == pytest.approx((1 + z / 2) / (1 - z / 2))
    assert stability_function("radau2", z) == pytest.approx(
        (1 + z / 3) / (1 - 2 * z / 3 + z**2 / 6)
    )
    # Three-stage Radau IIA's: (1 + 2z/5 + z²/20) / (1 − 3z/5 + 3z²/20 − z³/60).
    assert stability_function("radau3", z) == pytest.approx(
        (1 + 2 * z / 5 + z**2 / 20) / (1 - 3 * z / 5 + 3 * z**2 / 20 - z**3 / 60)
    )


def test_radau_damps_a_stiff_mode_the_trapezoidal_rule_flips() -> None:
    # L-stability: R(z) → 0 as z → −∞ for Radau IIA, −1 for the trapezoidal rule (and +1 at
    # Hermite–Simpson's nodes).
    z = -1e6
    assert stability_function("trapezoidal", z) == pytest.approx(-1.0, abs=1e-5)
    assert stability_function("hermite_simpson", z) == pytest.approx(1.0, abs=1e-4)
    for scheme in ("radau2", "radau3"):
        assert abs(stability_function(scheme, z)) < 1e-5


def test_points_and_weights() -> None:
    tr = Transcription("hermite_simpson", 5)
    assert tr.n_points == 11 and list(tr.mesh_points) == [0, 2, 4, 6, 8, 10]
    assert tr.quadrature.sum() == pytest.approx(1.0)
    assert Transcription("trapezoidal", 5).quadrature.sum() == pytest.approx(1.0)


def test_the_older_schemes_points_are_unchanged_to_the_bit() -> None:
    # Their points and weights fix every solve's iterations: Hermite–Simpson's midpoints
    # are (node + next node)/2, not node + h/2 (which differs in the last bit).
    nodes = graded(7)
    hs = Transcription("hermite_simpson", 7, nodes)
    n = np.asarray(nodes)
    assert np.array_equal(hs.tau[1::2], (n[:-1] + n[1:]) / 2)
    assert np.array_equal(hs.tau[::2], n)
    assert np.array_equal(Transcription("trapezoidal", 50).tau, np.linspace(0.0, 1.0, 51))
    assert np.array_equal(
        Transcription("hermite_simpson", 25).tau[1::2],
        (np.linspace(0.0, 1.0, 26)[:-1] + np.linspace(0.0, 1.0, 26)[1:]) / 2,
    )
    assert hs.first_point_weighs and not Transcription("radau2", 3).first_point_weighs
    # Evenly spaced exactly where the points' own spacing is.
    for tr in (
        hs,
        Transcription("trapezoidal", 6),
        Transcription("hermite_simpson", 6),
        Transcription("radau2", 6),
        Transcription("radau3", 6),
    ):
        assert tr.evenly_spaced == bool(np.allclose(np.diff(tr.tau), tr.tau[1])), tr.scheme


@pytest.mark.parametrize("scheme", ["trapezoidal", "hermite_simpson", "radau2", "radau3"])
def test_each_defect_is_reported_at_the_point_whose_state_it_determines(scheme: str) -> None:
    # With f = 0 the defects are linear in x: column c's coefficient of point p is the
    # defect of x = e_p. The point entering with coefficient 1 is the one the defect
    # determines (the interval's start enters with -1, Hermite-Simpson's ends with -1/2).
    tr = Transcription(scheme, 4)
    unit = np.eye(tr.n_points)
    coefficients = np.vstack(
        [tr.defects(unit[[p]], np.zeros((1, tr.n_points)), 1.0) for p in range(tr.n_points)]
    )
    ones = [np.flatnonzero(coefficients[:, c] == 1.0) for c in range(coefficients.shape[1])]
    assert all(len(points) == 1 for points in ones)
    assert np.array_equal(tr.defect_points, [int(points[0]) for points in ones])


@pytest.mark.parametrize(
    ("scheme", "nodes"),
    [
        ("trapezoidal", None),
        ("hermite_simpson", None),
        ("radau2", None),
        ("radau3", None),
        ("trapezoidal", tuple(float(t) for t in np.linspace(0.0, 1.0, 7) ** 1.5)),
    ],
)
def test_excitation_chatter_prices_a_ramp_alike_on_any_points(
    scheme: str, nodes: tuple[float, ...] | None
) -> None:
    # By hand: e = a τ changes by a Δτ_j across gap j, which is Δτ_j (n − 1) times the
    # mean; Σ (a Δτ_j)² / (Δτ_j (n − 1)) · N / (n − 1) = a² N / (n − 1)², as Σ Δτ_j = 1.
    tr = Transcription(scheme, 6, nodes)
    a, n = 0.3, tr.n_points
    ramp = ca.DM(np.vstack([a * tr.tau, 2 * a * tr.tau]))
    expected = (1 + 4) * a**2 * tr.intervals / (n - 1) ** 2
    assert float(excitation_chatter(ramp, tr)) == pytest.approx(expected, rel=1e-13)
    # On evenly spaced points the price is the plain sum of squared changes (the price
    # before gaps weighed), to the bit: their problems are unchanged.
    if tr.evenly_spaced:
        e = ca.DM(np.random.default_rng(5).uniform(0.01, 1.0, (3, n)))
        plain = ca.sumsqr(e[:, 1:] - e[:, :-1]) * (tr.intervals / (n - 1))
        assert float(excitation_chatter(e, tr)) == float(plain)


def test_bad_transcription_rejected() -> None:
    with pytest.raises(ValueError, match="unknown scheme"):
        Transcription("euler", 10)
    with pytest.raises(ValueError, match="intervals"):
        Transcription("trapezoidal", 1)
    with pytest.raises(ValueError, match="needs 4 nodes"):
        Transcription("trapezoidal", 3, (0.0, 0.5, 1.0))
    with pytest.raises(ValueError, match="increase from 0 to 1"):
        Transcription("trapezoidal", 2, (0.0, 0.7, 0.6))
    with pytest.raises(ValueError, match="increase from 0 to 1"):
        Transcription("trapezoidal", 2, (0.1, 0.5, 1.0))


def test_non_uniform_points_and_weights() -> None:
    tr = Transcription("hermite_simpson", 2, (0.0, 0.25, 1.0))
    np.testing.assert_allclose(tr.tau, [0.0, 0.125, 0.25, 0.625, 1.0])
    # Simpson on each interval: h/6, 4h/6, (h + h')/6, 4h'/6, h'/6 with h = 1/4, h' = 3/4.
    np.testing.assert_allclose(tr.quadrature, [1 / 24, 1 / 6, 1 / 6, 1 / 2, 1 / 8])
    trap = Transcription("trapezoidal", 2, (0.0, 0.25, 1.0))
    np.testing.assert_allclose(trap.quadrature, [1 / 8, 1 / 2, 3 / 8])
    # Two-stage Radau IIA: stages at h/3 and h, weights 3h/4 and h/4, none at the start.
    radau = Transcription("radau2", 2, (0.0, 0.25, 1.0))
    np.testing.assert_allclose(radau.tau, [0.0, 1 / 12, 0.25, 0.5, 1.0])
    np.testing.assert_allclose(radau.quadrature, [0.0, 3 / 16, 1 / 16, 9 / 16, 3 / 16])
    assert list(radau.mesh_points) == [0, 2, 4]


def test_refined_nodes_equidistribute_the_local_error() -> None:
    uniform = Transcription("trapezoidal", 2)
    # By hand: e = C h³ with h = 1/2, errors 8ε and ε → node densities C^(1/3) ∝ 2 : 1,
    # cumulative 0, 2/3, 1; the new middle node is where it reaches 1/2: τ = 3/8.
    np.testing.assert_allclose(refined_nodes(uniform, np.array([8e-4, 1e-4])), [0, 0.375, 1])
    # Equal errors on equal intervals leave the mesh as it is.
    even = Transcription("hermite_simpson", 4)
    np.testing.assert_allclose(refined_nodes(even, np.full(4, 3e-5)), even.node_tau)
    # An interval without error keeps a floor of nodes rather than vanishing.
    nodes = refined_nodes(even, np.array([1.0, 0.0, 0.0, 0.0]))
    assert np.all(np.diff(nodes) > 0) and nodes[1] < 0.25
    with pytest.raises(ValueError, match="need 4 finite"):
        refined_nodes(even, np.array([1.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="need 4 finite"):
        refined_nodes(even, np.ones(3))
