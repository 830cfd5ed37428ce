"""The NLP at one collocation point: everything nonlinear it needs there, as one function ψ.

The transcribed problem is *affine in ψ*: the collocation defects use T·ẋ (a part of ψ),
the dynamics and penetration rows are parts of ψ, and the objective is a sum over the
points of ψ's per-point criterion contributions, weighted by parameters. With ψ_k the
value at point k (inputs z_k = scaled states and controls, s = (T, v) shared, targets
p_k) the NLP's derivatives are, exactly,

    ∇f   = ∂f/∂w + Σ_k J_kᵀ c_k,            c_k = ∂f/∂ψ_k (parameters only)
    ∂g   = ∂g/∂w + A J_ψ,                    A = ∂g/∂ψ (constant)
    ∇²L  = ∇²_ww(σf + λᵀg) + Σ_k ∇²(μ_kᵀ ψ_k),  μ = σ c + Aᵀλ

so the expensive part is one small kernel per point — the same for every mesh, scheme and
speed mode — mapped over the points (:mod:`solver.codegen` compiles it once per model).
This is the structure Falisse et al. exploit with CasADi's ``map`` (*Computationally
efficient predictive muscle-driven simulations of 3D walking*, congress abstract); here the
second derivatives are taken per point as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from solver import criteria, metabolics
from solver.bounds import EPIGRAPH_SCALE_W
from solver.model import Model
from solver.node import node_function, node_layout

#: Parts of ψ, in order: T·ẋ over the state scales (defects), the scaled inverse-dynamics
#: residual, each compliant tendon's equilibrium residual [-], an epigraph ``cot``'s
#: slack over each floor (t − E, then t − (m · 1 W/kg + Ẇ), per muscle, in the slacks'
#: scale), each sphere's gap [m], each criterion's contribution at the point (its value if
#: the whole cycle looked like this point), an epigraph ``cot``'s contribution with the
#: slacks in place of the rates (what the objective weighs instead of ``cot``'s), the
#: regularisation integrand. The epigraph's parts are empty for the other models.
PARTS = (
    "t_xdot",
    "residual",
    "equilibrium",
    "epigraph",
    "gap",
    "criteria",
    "cot_epigraph",
    "regularisation",
)


@dataclass(frozen=True)
class PointKernel:
    """ψ at one point and its derivatives, as named CasADi Functions.

    Inputs of each: ``z`` [n_z] scaled (x, u), ``s`` [2] = (T [s], v [m/s]), ``pk``
    [2 n_track] = (tracking mean, tracking weight) at the point; ``jac`` outputs ∂ψ/∂(z, s),
    ``vjp`` (input ``c``) Jᵀc, ``hess`` (input ``mu``) the upper triangle of ∇²_(z,s)(μᵀψ).
    """

    psi: ca.Function
    jac: ca.Function
    vjp: ca.Function
    hess: ca.Function
    sizes: dict[str, int]
    #: The model at one point (:func:`solver.node.node_function`), which ψ is built on.
    node: ca.Function

    @property
    def functions(self) -> tuple[ca.Function, ...]:
        return (self.psi, self.jac, self.vjp, self.hess)

    def offset(self, part: str) -> slice:
        """Rows of ``part`` in ψ."""
        start = 0
        for name in PARTS:
            if name == part:
                return slice(start, start + self.sizes[name])
            start += self.sizes[name]
        raise KeyError(part)

    @property
    def n_psi(self) -> int:
        return sum(self.sizes.values())


def body_weight(model: Model) -> float:
    """The model's weight [N] in its own gravity."""
    return model.mass * abs(model.gravity[1])


def residual_scale(model: Model) -> np.ndarray:
    """Scale of each inverse-dynamics residual row: body weight [N] for translations,
    100 N·m for rotations (so that IPOPT sees O(1) rows)."""
    weight = body_weight(model)
    return np.array([weight if c.kind == "translational" else 100.0 for c in model.coordinates])


def point_kernel(
    model: Model,
    metabolic_model: str,
    x_scale: np.ndarray,
    u_scale: np.ndarray,
    effort_scale: np.ndarray,
    n_track: int,
) -> PointKernel:
    """Build ψ and its derivative kernels for ``model``.

    Parameters
    ----------
    model, metabolic_model : the model and the ``cot`` metabolic model key.
    x_scale, u_scale : scales of the states (q, q̇, a, F̃_T) and controls (e, τ, q̈,
        dF̃_T/dt, and for an epigraph ``metabolic_model`` the muscles' slacks t) [SI].
    effort_scale : τ_max of each actuator [N·m] (its effort is τ/τ_max).
    n_track : length of the tracked vector (GRF in body weights, q, e).
    """
    lay = node_layout(model)
    na = lay.n_act
    n_x, n_u = len(x_scale), len(u_scale)
    n_epi = lay.n_m if metabolics.is_epigraph(metabolic_model) else 0
    node = node_function(model, metabolic_model)
    z = ca.SX.sym("z", n_x + n_u)
    s = ca.SX.sym("s", 2)
    pk = ca.SX.sym("pk", 2 * n_track)
    x = lay.states(z[:n_x] * ca.DM(x_scale))
    u_si = z[n_x:] * ca.DM(u_scale)
    u = lay.controls(u_si)
    slack = u_si[n_u - n_epi :]
    q, qdot, a = x["q"], x["qdot"], x["a"]
    e, tau, qddot = u["e"], u["tau_act"], u["qddot"]
    duration, speed = s[0], s[1]
    out = node(**x, **u)

    tracked = ca.vertcat(out["grf"] / body_weight(model), q, e)
    effort = tau / ca.DM(effort_scale) if na else ca.SX.zeros(1)
    rows = criteria.integrands(out, a, effort, tracked, pk[:n_track], pk[n_track:], model.mass)
    # A criterion's value is T Σ_k w_k row_k divided by its normaliser (distance, T or 1),
    # so each point contributes its row times the normalisation of a one-point quadrature.
    values = criteria.criterion_values(rows, np.array([1.0]), duration, speed * duration)
    reg_row = ca.sumsqr(e) + ca.sumsqr(qddot / 100.0) + ca.sumsqr(effort)
    if n_epi:
        floors = out["metabolic_floors"]
        epigraph = ca.vertcat(slack - floors[:n_epi], slack - floors[n_epi:]) / EPIGRAPH_SCALE_W
        rows_t = criteria.integrands(
            {**out, "metabolic": slack}, a, effort, tracked, pk[:n_track], pk[n_track:], model.mass
        )
        values_t = criteria.criterion_values(rows_t, np.array([1.0]), duration, speed * duration)
        cot_epigraph = values_t["cot"]
    else:
        epigraph, cot_epigraph = ca.SX(0, 1), ca.SX(0, 1)

    parts = {
        "t_xdot": duration * ca.vertcat(qdot, qddot, out["adot"], u["dft"]) / ca.DM(x_scale),
        "residual": out["residual"] / ca.DM(residual_scale(model)),
        "equilibrium": out["equilibrium"],
        "epigraph": epigraph,
        "gap": out["sphere_gap"],
        "criteria": ca.vertcat(*(values[k] for k in criteria.CRITERIA)),
        "cot_epigraph": cot_epigraph,
        "regularisation": reg_row,
    }
    psi = ca.vertcat(*(parts[k] for k in PARTS))
    zs = ca.vertcat(z, s)
    c = ca.SX.sym("c", psi.size1())
    mu = ca.SX.sym("mu", psi.size1())
    hess, _ = ca.hessian(ca.dot(mu, psi), zs)
    names = ["z", "s", "pk"]
    return PointKernel(
        psi=ca.Function("gait_psi", [z, s, pk], [psi], names, ["psi"]),
        jac=ca.Function("gait_psi_jac", [z, s, pk], [ca.jacobian(psi, zs)], names, ["jac"]),
        vjp=ca.Function(
            "gait_psi_vjp", [z, s, pk, c], [ca.jtimes(psi, zs, c, True)], [*names, "c"], ["vjp"]
        ),
        hess=ca.Function(
            "gait_psi_hess", [z, s, pk, mu], [ca.triu(hess)], [*names, "mu"], ["hess"]
        ),
        sizes={k: int(v.size1()) for k, v in parts.items()},
        node=node,
    )
