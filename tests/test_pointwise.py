"""The NLP's derivatives assembled from the per-point kernel equal CasADi's own AD of the
whole NLP; the compiled kernel equals the uncompiled one."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from solver import criteria
from solver import guess as guesses
from solver.assembly import IpoptSolver, assembly, with_inert_variable
from solver.problem import BuiltProblem, ProblemConfig, _kernel, get_problem


def whole_nlp_ad_and_ours(
    problem: BuiltProblem, seed: int
) -> tuple[tuple[ca.DM, ...], tuple[ca.DM, ...], np.ndarray, np.ndarray]:
    """At a seeded point near the reference walk, with seeded weights, targets and
    multipliers: (gradient, Jacobian, Hessian) by CasADi's AD of the whole NLP (the
    oracle), the same assembled from the point kernel, and the point and parameters."""
    x = ca.MX.sym("x", problem.lbx.size)
    p = ca.MX.sym("p", problem.plain_nlp.size1_in(1))
    f, g = problem.plain_nlp(x, p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    lagrangian = lam_f * f + ca.dot(lam_g, g)
    oracle = ca.Function(
        "oracle",
        [x, p, lam_f, lam_g],
        [ca.gradient(f, x), ca.jacobian(g, x), ca.triu(ca.hessian(lagrangian, x)[0])],
    )
    rng = np.random.default_rng(seed)
    w0 = problem.pack(guesses.from_reference(problem, 1.2))
    w0 = w0 * (1 + 0.05 * rng.standard_normal(w0.size))
    weights = dict(
        zip(criteria.CRITERIA, rng.uniform(0.1, 2.0, len(criteria.CRITERIA)), strict=True)
    )
    shape = (problem.n_track, problem.n_points)
    pv = problem.parameters(weights, 1.3, rng.standard_normal(shape), rng.uniform(0, 1, shape))
    lf, lg = 0.7, rng.standard_normal(g.numel())
    refs = tuple(ca.DM(v) for v in oracle(w0, pv, lf, lg))
    d = problem.derivatives
    ours = (
        ca.DM(d["grad_f"](w0, pv)[1]),
        ca.DM(d["jac_g"](w0, pv)[1]),
        ca.DM(d["hess_lag"](w0, pv, lf, lg)),
    )
    return refs, ours, w0, pv


@pytest.mark.parametrize("scheme", ["trapezoidal", "hermite_simpson"])
@pytest.mark.parametrize("speed_mode", ["imposed", "free"])
def test_assembled_derivatives_equal_whole_nlp_ad(scheme: str, speed_mode: str) -> None:
    problem = get_problem(ProblemConfig(intervals=4, scheme=scheme, speed_mode=speed_mode))
    assert problem.compiled, "a C compiler is expected on the test machines"
    (grad, jac, hess), ours, w0, pv = whole_nlp_ad_and_ours(problem, 0)
    for name, ref, got in zip(
        ("gradient", "Jacobian", "Hessian"), (grad, jac, hess), ours, strict=True
    ):
        ref_a, got_a = ca.densify(ref).full(), ca.densify(got).full()
        scale = max(1.0, np.abs(ref_a).max())
        assert np.abs(ref_a - got_a).max() <= 1e-12 * scale, name
        # Nothing outside the structure CasADi finds for the whole NLP.
        assert np.all(got_a[ca.densify(ca.DM(ref.sparsity(), 1)).full() == 0] == 0)
    assert jac.nnz() == ours[1].nnz() and hess.nnz() == ours[2].nnz()
    # The NLP IPOPT evaluates (compiled kernel) is the plain one.
    np.testing.assert_allclose(
        np.asarray(
            ca.Function("nlp", [problem.nlp["x"], problem.nlp["p"]], [problem.nlp["g"]])(w0, pv)
        ),
        np.asarray(problem.plain_nlp(w0, pv)[1]),
        rtol=1e-12,
        atol=1e-12,
    )


def test_the_inert_variable_enters_nothing() -> None:
    """The NLP IPOPT solves under ``shift_first``: f and g are the plain NLP's at its
    first variables; its gradient, Jacobian and Hessian are the assembled ones (which
    equal the whole NLP's AD, above) with a 0 appended to the gradient, which stays dense
    (IPOPT reads every entry), and an empty last column (and row) in the others, so that
    without a shift the KKT matrix is singular."""
    problem = get_problem(ProblemConfig(intervals=4))
    _, _, w0, pv = whole_nlp_ad_and_ours(problem, 1)
    nlp, d, plain = problem.inert_nlp, problem.inert_derivatives, problem.derivatives
    x0 = np.append(w0, 123.0)
    f, g = ca.Function("inert", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])(x0, pv)
    f_ref, g_ref = problem.plain_nlp(w0, pv)
    np.testing.assert_allclose(float(f), float(f_ref), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(g), np.asarray(g_ref), rtol=1e-12, atol=1e-12)
    lg = np.random.default_rng(1).standard_normal(problem.lbg.size)
    grad, jac = ca.DM(d["grad_f"](x0, pv)[1]), ca.DM(d["jac_g"](x0, pv)[1])
    hess = ca.DM(d["hess_lag"](x0, pv, 0.7, lg))
    n = w0.size
    assert grad.shape == (n + 1, 1) and grad.nnz() == n + 1 and float(grad[n]) == 0.0
    assert jac.shape == (problem.lbg.size, n + 1) and jac[:, n].nnz() == 0
    assert hess.shape == (n + 1, n + 1)
    assert hess[n, :].nnz() == 0 and hess[:, n].nnz() == 0
    for name, ref, got in (
        ("gradient", plain["grad_f"](w0, pv)[1], grad[:n]),
        ("Jacobian", plain["jac_g"](w0, pv)[1], jac[:, :n]),
        ("Hessian", plain["hess_lag"](w0, pv, 0.7, lg), hess[:n, :n]),
    ):
        np.testing.assert_array_equal(ca.densify(ref).full(), ca.densify(got).full(), name)
    assert d["grad_f"].sparsity_out(1).is_dense()
    assert d["hess_lag"].sparsity_out(0).is_triu()
    # The Functions keep the names, inputs and outputs nlpsol looks for.
    for key, fn in d.items():
        assert (fn.name(), fn.name_in(), fn.name_out()) == (
            plain[key].name(),
            plain[key].name_in(),
            plain[key].name_out(),
        )


def test_compiled_kernel_equals_the_virtual_machine() -> None:
    kernel, compiled, is_compiled = _kernel(None, "bhargava2004")
    assert is_compiled
    rng = np.random.default_rng(1)
    for plain, fast in zip(kernel.functions, compiled, strict=True):
        args = [rng.uniform(0.1, 1.0, plain.size_in(i)) for i in range(plain.n_in())]
        np.testing.assert_allclose(
            ca.densify(fast(*args)).full(), ca.densify(plain(*args)).full(), rtol=1e-12, atol=1e-12
        )


def test_assembly_places_and_sums_blocks() -> None:
    # Two copies of a 2×2 upper-triangular block [[a, b], [·, c]]; copy k sits at global
    # rows/cols (0, 1 + k): the shared index 0 sums the two copies' a.
    block = ca.Sparsity.upper(2)
    index = np.array([[0, 1], [0, 2]])
    sp, gather = assembly(block, index, index, (3, 3), upper=True)
    nz = np.array([1.0, 2.0, 3.0, 10.0, 20.0, 30.0])  # (a, b, c) of each copy
    got = ca.densify(ca.DM(sp, ca.mtimes(gather, ca.DM(nz)))).full()
    np.testing.assert_array_equal(got, [[11.0, 2.0, 20.0], [0.0, 3.0, 0.0], [0.0, 0.0, 30.0]])


def test_ipopt_solver_answers_in_the_nlps_variables() -> None:
    """IPOPT on a small NLP with the inert variable, given scalar and vector starts and
    bounds as nlpsol takes them: min (x₀ − 2)² + (x₁ − 2)² with x₀ + x₁ ≤ 1.5 and
    x₀ ∈ [0, 1] has its optimum at (0.75, 0.75) on the row (multiplier 2.5), which the
    padded solve returns in the NLP's two variables."""
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p")
    f = (x[0] - 2) ** 2 + (x[1] - 2) ** 2
    g = x[0] + x[1]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g")
    derivatives = {
        "grad_f": ca.Function(
            "nlp_grad_f", [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad_f_x"]
        ),
        "jac_g": ca.Function(
            "nlp_jac_g", [x, p], [g, ca.jacobian(g, x)], ["x", "p"], ["g", "jac_g_x"]
        ),
        "hess_lag": ca.Function(
            "nlp_hess_l",
            [x, p, lam_f, lam_g],
            [ca.triu(ca.hessian(lam_f * f + lam_g * g, x)[0])],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        ),
    }
    nlp, padded = with_inert_variable({"x": x, "p": p, "f": f, "g": g}, derivatives)
    options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, **padded}
    solver = IpoptSolver(ca.nlpsol("s", "ipopt", nlp, options), inert=True)
    for x0, lbx in ((0.5, [0.0, -10.0]), ([0.2, 0.9], [0.0, -10.0])):
        result = solver(x0=x0, p=0.0, lbx=lbx, ubx=[1.0, 10.0], ubg=1.5, lam_x0=0.0)
        assert solver.stats()["success"]
        assert result["x"].shape == result["lam_x"].shape == (2, 1)
        np.testing.assert_allclose(np.asarray(result["x"]).ravel(), [0.75, 0.75], atol=1e-7)
        np.testing.assert_allclose(float(result["lam_g"]), 2.5, rtol=1e-6)
