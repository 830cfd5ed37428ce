"""The NLP's first and second derivatives, assembled from its own and the point kernel's.

The objective f and the constraints g are SX expressions of the variables w, the
parameters p and a symbol ψ for the kernel's values at every point, affine in ψ (see
:mod:`solver.pointwise` for the formulas). Their own derivatives (cheap, exact) are SX
Functions; the kernel's are evaluated per point, mapped, and their blocks placed into the
NLP's matrices by constant 0/1 gather matrices (:func:`assembly`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from solver.layout import Layout


def assembly(
    block: ca.Sparsity,
    index_rows: np.ndarray,
    index_cols: np.ndarray,
    shape: tuple[int, int],
    upper: bool = False,
) -> tuple[ca.Sparsity, ca.DM]:
    """Place n copies of a sparse block into one matrix, summing where they overlap.

    Copy k's entry (r, c) goes to (``index_rows[k, r]``, ``index_cols[k, c]``); a
    negative index drops it; ``upper`` folds entries into the upper triangle. Returns the
    sum's sparsity and the 0/1 matrix taking the copies' concatenated nonzeros to its
    nonzeros.
    """
    br, bc = (np.asarray(v, int) for v in block.get_triplet())
    n, nnz = index_rows.shape[0], len(br)
    rows, cols = index_rows[:, br], index_cols[:, bc]
    source = np.arange(n * nnz).reshape(n, nnz)
    keep = (rows >= 0) & (cols >= 0)
    rows, cols, source = rows[keep], cols[keep], source[keep]
    if upper:
        rows, cols = np.minimum(rows, cols), np.maximum(rows, cols)
    sp, target = ca.Sparsity.triplet(shape[0], shape[1], rows.tolist(), cols.tolist(), True)
    gather = ca.DM.triplet(
        [int(t) for t in target],
        [int(c) for c in source],
        ca.DM.ones(len(target)),
        sp.nnz(),
        n * nnz,
    )
    return sp, gather


def _assembled(mapped: ca.MX, pattern: tuple[ca.Sparsity, ca.DM]) -> ca.MX:
    """The sum of a mapped kernel output's blocks, placed by :func:`assembly`."""
    sp, gather = pattern
    return ca.MX(sp, ca.mtimes(gather, mapped.nz[:]))


def _constant(expr: ca.SX, *free: ca.SX, what: str) -> None:
    """Guard the structure the derivative assembly relies on (a programming error)."""
    for sym in free:
        if ca.depends_on(expr, sym):
            raise RuntimeError(f"the NLP is not affine in the point kernel: {what}")


@dataclass(frozen=True)
class OuterNLP:
    """The NLP written in w, p and ψ (SX symbols and expressions).

    ``terms`` are the reported values: each criterion's, the regularisation and the
    objective's scale Σ wᵢsᵢ.
    """

    w: ca.SX
    p: ca.SX
    psi: ca.SX
    f: ca.SX
    g: ca.SX
    terms: ca.SX


@dataclass(frozen=True)
class NLPFunctions:
    """What IPOPT and the solution need, all in the NLP's variables x = w and p.

    ``nlp`` the MX problem for ``nlpsol``; ``derivatives`` its ``grad_f``, ``jac_g`` and
    ``hess_lag`` options; ``terms`` the reported values of a point; ``plain`` the same f
    and g through the uncompiled kernel, which CasADi's AD can differentiate (the oracle
    of the assembled derivatives in the tests).
    """

    nlp: dict[str, Any]
    derivatives: dict[str, ca.Function]
    terms: ca.Function
    plain: ca.Function


def with_inert_variable(
    nlp: dict[str, Any], derivatives: dict[str, ca.Function]
) -> tuple[dict[str, Any], dict[str, ca.Function]]:
    """The same NLP with one more variable, the last, that enters neither f nor g.

    Its gradient entry, Jacobian column and Hessian row and column are zero, so the
    KKT matrix is singular without a shift of the Hessian (δ_w = 0) and regular with any
    δ_w > 0. IPOPT's inertia correction (Wächter and Biegler, 2006, Math. Program.)
    then classes the Hessian as degenerate in its first iterations and starts every
    later iteration from a shift (the last one times ``perturb_dec_fact``), where it
    would otherwise factorise the unshifted matrix first: on this model that matrix has
    the wrong inertia in most iterations, and the factorisation is wasted. The
    variable's step is 0 whatever the shift (its row of the system is δ_w Δx = 0), so
    the rest of the NLP's iterates are those of a shifted Newton step, which IPOPT takes
    anyway wherever the inertia is wrong.

    ``derivatives`` are ``nlpsol``'s ``grad_f``, ``jac_g`` and ``hess_lag`` Functions of
    ``nlp``; the returned ones keep their names, inputs and outputs. The gradient stays
    dense: IPOPT reads every entry of it.
    """
    grad_f, jac_g, hess_lag = (derivatives[k] for k in ("grad_f", "jac_g", "hess_lag"))
    n_w, n_g = nlp["x"].size1(), jac_g.size1_out(0)
    x = ca.MX.sym("x", n_w + 1)
    p = ca.MX.sym(nlp["p"].name(), nlp["p"].sparsity())
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_g)
    w = x[:n_w]
    # f and g through Functions of their own: a CasADi call evaluates every output of the
    # called Function, and IPOPT's evaluations of f and g need no derivatives.
    f = ca.Function("nlp_f", [nlp["x"], nlp["p"]], [nlp["f"]])(w, p)
    g = ca.Function("nlp_g", [nlp["x"], nlp["p"]], [nlp["g"]])(w, p)
    grad = grad_f(w, p)[1]
    jac = jac_g(w, p)[1]
    hess = hess_lag(w, p, lam_f, lam_g)
    padded = {
        "grad_f": ca.Function(
            grad_f.name(),
            [x, p],
            [f, ca.densify(ca.vertcat(grad, ca.MX(1, 1)))],
            grad_f.name_in(),
            grad_f.name_out(),
        ),
        "jac_g": ca.Function(
            jac_g.name(),
            [x, p],
            [g, ca.horzcat(jac, ca.MX(n_g, 1))],
            jac_g.name_in(),
            jac_g.name_out(),
        ),
        "hess_lag": ca.Function(
            hess_lag.name(),
            [x, p, lam_f, lam_g],
            [ca.diagcat(hess, ca.MX(1, 1))],
            hess_lag.name_in(),
            hess_lag.name_out(),
        ),
    }
    return {"x": x, "p": p, "f": f, "g": g}, padded


@dataclass(frozen=True)
class IpoptSolver:
    """IPOPT on the NLP (an ``nlpsol``), called and answering in the NLP's own
    variables whether or not it carries :func:`with_inert_variable`'s (``inert``): the
    inert variable starts at 0, free, without a multiplier, and is dropped from ``x``
    and ``lam_x``; a scalar ``x0``, bound or ``lam_x0`` stands for every NLP variable, as
    ``nlpsol`` takes it."""

    function: ca.Function
    inert: bool

    def __call__(self, **args: Any) -> dict[str, Any]:
        if not self.inert:
            return dict(self.function(**args))
        n_w = self.function.size1_in("x0") - 1
        padded = dict(args)
        for key, value in (("x0", 0.0), ("lbx", -np.inf), ("ubx", np.inf), ("lam_x0", 0.0)):
            if key in padded:
                given = np.broadcast_to(np.asarray(padded[key], float).ravel(), (n_w,))
                padded[key] = np.append(given, value)
        result = dict(self.function(**padded))
        for key in ("x", "lam_x"):
            result[key] = result[key][:-1]
        return result

    def stats(self) -> dict[str, Any]:
        """IPOPT's statistics of the last call (``nlpsol``'s)."""
        stats: dict[str, Any] = self.function.stats()
        return stats


def nlp_functions(
    outer: OuterNLP,
    layout: Layout,
    kernel: tuple[ca.Function, ...],
    plain_psi: ca.Function,
) -> NLPFunctions:
    """Assemble the NLP's derivatives from ``outer``'s own and the point kernel's.

    Parameters
    ----------
    outer : the NLP in w, p and ψ.
    layout : where the kernel's inputs sit in w and p.
    kernel : ψ, its Jacobian, vector–Jacobian product and Hessian (compiled or not;
        :class:`solver.pointwise.PointKernel`).
    plain_psi : ψ uncompiled.
    """
    psi_fn, jac_fn, vjp_fn, hess_fn = kernel
    w, p, psi, f, gvec = outer.w, outer.p, outer.psi, outer.f, outer.g
    n_psi, n = psi.size1(), psi.size2()
    n_w = layout.n_w

    psi_v = ca.vec(psi)
    c_of_p = ca.jacobian(f, psi_v)
    a_mat = ca.jacobian(gvec, psi_v)
    _constant(c_of_p, w, psi, what="∂f/∂ψ depends on the variables")
    _constant(a_mat, w, p, psi, what="∂g/∂ψ is not constant")
    a_dm = ca.DM(ca.evalf(a_mat))
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", gvec.size1())
    grad_w = ca.gradient(f, w)
    jac_w = ca.jacobian(gvec, w)
    hess_w = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, gvec), w)[0])
    for expr, what in ((grad_w, "∂f/∂w"), (jac_w, "∂g/∂w"), (hess_w, "∇²_ww L")):
        _constant(expr, psi, what=f"{what} depends on ψ")
    # One Function per use: a CasADi call evaluates every output of the called Function,
    # and each IPOPT callback needs only some.
    wpp = [w, p, psi]
    outer_f = ca.Function("gait_outer_f", wpp, [f], ["w", "p", "psi"], ["f"])
    outer_g = ca.Function("gait_outer_g", wpp, [gvec], ["w", "p", "psi"], ["g"])
    outer_terms = ca.Function("gait_outer_terms", wpp, [outer.terms], ["w", "p", "psi"], ["terms"])
    outer_c = ca.Function("gait_outer_c", [p], [ca.reshape(c_of_p, n_psi, n)], ["p"], ["c"])
    outer_grad = ca.Function("gait_outer_grad", [w, p], [grad_w], ["w", "p"], ["grad"])
    outer_jac = ca.Function("gait_outer_jac", [w, p], [jac_w], ["w", "p"], ["jac"])
    outer_hess = ca.Function(
        "gait_outer_hess", [w, p, lam_f, lam_g], [hess_w], ["w", "p", "lam_f", "lam_g"], ["hess"]
    )

    zs_index = layout.kernel_index()
    psi_index = np.arange(n)[:, None] * n_psi + np.arange(n_psi)
    zero = np.zeros((n, 1), int)
    grad_pattern = assembly(ca.Sparsity.dense(zs_index.shape[1], 1), zs_index, zero, (n_w, 1))
    jac_pattern = assembly(jac_fn.sparsity_out(0), psi_index, zs_index, (n_psi * n, n_w))
    hess_pattern = assembly(hess_fn.sparsity_out(0), zs_index, zs_index, (n_w, n_w), True)

    w_mx = ca.MX.sym("x", n_w)
    p_mx = ca.MX.sym("p", layout.n_p)
    lf_mx = ca.MX.sym("lam_f")
    lg_mx = ca.MX.sym("lam_g", gvec.size1())
    z_mx = ca.vertcat(layout.state_matrix(w_mx), layout.control_matrix(w_mx))
    speed = layout.speed(w_mx, p_mx[layout.speed_parameter])
    s_mx = ca.repmat(ca.vertcat(layout.duration(w_mx), speed), 1, n)
    args = (z_mx, s_mx, layout.targets(p_mx))
    psi_mx = psi_fn.map(n)(*args)
    f_mx, g_mx = outer_f(w_mx, p_mx, psi_mx), outer_g(w_mx, p_mx, psi_mx)
    c_mx = outer_c(p_mx)
    grad = outer_grad(w_mx, p_mx) + ca.densify(_assembled(vjp_fn.map(n)(*args, c_mx), grad_pattern))
    jac = outer_jac(w_mx, p_mx) + ca.mtimes(a_dm, _assembled(jac_fn.map(n)(*args), jac_pattern))
    mu = lf_mx * c_mx + ca.reshape(ca.mtimes(a_dm.T, lg_mx), n_psi, n)
    hess = outer_hess(w_mx, p_mx, lf_mx, lg_mx) + _assembled(
        hess_fn.map(n)(*args, mu), hess_pattern
    )
    xp = (w_mx, p_mx)
    derivatives = {
        "grad_f": ca.Function("nlp_grad_f", [*xp], [f_mx, grad], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [*xp], [g_mx, jac], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "nlp_hess_l",
            [*xp, lf_mx, lg_mx],
            [hess],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        ),
    }
    terms = ca.Function("terms", [*xp], [outer_terms(w_mx, p_mx, psi_mx)], ["w", "p"], ["terms"])
    plain = plain_psi.map(n)(*args)
    return NLPFunctions(
        nlp={"x": w_mx, "p": p_mx, "f": f_mx, "g": g_mx},
        derivatives=derivatives,
        terms=terms,
        plain=ca.Function(
            "nlp_plain",
            [*xp],
            [outer_f(w_mx, p_mx, plain), outer_g(w_mx, p_mx, plain)],
            ["x", "p"],
            ["f", "g"],
        ),
    )
