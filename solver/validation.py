"""Validation of a collocation solution by forward integration (Table 1 of *Simulation of
gait using a 3D musculoskeletal model*, a conference abstract of Ackermann and van den
Bogert's group).

The solution's excitations and actuator torques drive the model from its initial state
with a variable-step stiff integrator over the half cycle; the mean absolute difference
between the integrated and the collocated end states measures the transcription error.
Forward dynamics from the implicit form: the inverse-dynamics residual is linear in q̈,
``r = M q̈ + b``, so ``q̈ = −M⁻¹ b`` with ``M = ∂r/∂q̈`` and ``b = r(q̈ = 0)``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from solver.node import node_layout
from solver.problem import BuiltProblem
from solver.solution import GaitSolution


@dataclass(frozen=True)
class ValidationResult:
    """End-state differences of forward integrations.

    ``mean_abs_difference``: one integration over the whole half cycle from the initial
    state (that abstract's measure), mean over all states (q [rad | m], q̇ [rad/s | m/s],
    a [-]); ``by_group`` splits it into ``q``, ``qdot`` and ``a``. Walking is unstable, so
    this difference grows exponentially with any error; ``per_interval`` integrates each
    mesh interval from its collocated start state instead (multiple shooting) and gives
    the mean absolute difference at the intervals' ends: the transcription's local error
    (``interval_differences``, one per interval, in time order).
    """

    mean_abs_difference: float
    by_group: dict[str, float]
    per_interval: float
    interval_differences: np.ndarray
    integrator: str
    steps: int


def forward_dynamics_function(problem: BuiltProblem) -> ca.Function:
    """Named Function ``forward(x, u) -> xdot`` with x = (q, q̇, a), u = (e, τ_act).

    Raises
    ------
    ValueError
        The model has compliant tendons, whose forward dynamics are implicit (their rate
        is whatever keeps each muscle in equilibrium): not integrated here.
    """
    model = problem.model
    if model.compliant_muscle_names:
        raise ValueError(
            f"validate integrates rigid-tendon models only; {model.name!r} has compliant "
            f"tendons ({', '.join(model.compliant_muscle_names)})"
        )
    lay = node_layout(model)
    nq, nm, na = lay.n_q, lay.n_m, lay.n_act
    x = ca.SX.sym("x", 2 * nq + nm)
    u = ca.SX.sym("u", nm + na)
    qddot = ca.SX.sym("qddot", nq)
    out = problem.node(
        q=x[:nq], qdot=x[nq : 2 * nq], a=x[2 * nq :], e=u[:nm], tau_act=u[nm:], qddot=qddot
    )
    residual = out["residual"]
    mass = ca.jacobian(residual, qddot)
    bias = ca.substitute(residual, qddot, ca.DM.zeros(nq))
    acc = -ca.solve(ca.substitute(mass, qddot, ca.DM.zeros(nq)), bias)
    adot = ca.substitute(out["adot"], qddot, ca.DM.zeros(nq))
    return ca.Function(
        "forward", [x, u], [ca.vertcat(x[nq : 2 * nq], acc, adot)], ["x", "u"], ["xdot"]
    )


def _control_interpolation(
    t: np.ndarray, mesh: np.ndarray, controls: np.ndarray
) -> Callable[[float], np.ndarray]:
    """u(t) between the points as the scheme assumes it (see :func:`validate`): the
    polynomial through each interval's points (``mesh`` indexes its nodes among them)."""

    nodes = t[mesh]

    def within(time: float) -> np.ndarray:
        k = min(max(int(np.searchsorted(nodes, time, side="right")) - 1, 0), mesh.size - 2)
        ts = t[mesh[k] : mesh[k + 1] + 1]
        basis = np.array(
            [np.prod([(time - o) / (ti - o) for o in np.delete(ts, i)]) for i, ti in enumerate(ts)]
        )
        return np.asarray(controls[:, mesh[k] : mesh[k + 1] + 1] @ basis)

    return within


def validate(
    problem: BuiltProblem, solution: GaitSolution, rtol: float = 1e-8, atol: float = 1e-8
) -> ValidationResult:
    """Integrate ``solution``'s controls from its initial state; compare end states.

    Controls are interpolated as each scheme assumes them between its points (Kelly
    2017, SIAM Review 59(4) §3–4): by the polynomial through each interval's points,
    linearly for the trapezoidal scheme, quadratically through node, midpoint and node for
    Hermite–Simpson, and through the node and the stages for Radau IIA (whose defects see
    the stages only; through the start node too, the controls stay continuous across
    nodes). Integrator: SciPy's Radau
    (implicit, variable step) for the stiff contact.
    """
    lay = node_layout(problem.model)
    nm, na = lay.n_m, lay.n_act
    duration, _, x, u = problem.unpack(solution.variables, solution.speed_m_s)
    t = problem.transcription.tau * duration
    controls = u[: nm + na]
    fwd = forward_dynamics_function(problem)

    mesh = problem.transcription.mesh_points
    interpolate = _control_interpolation(t, mesh, controls)

    def rhs(time: float, state: np.ndarray) -> np.ndarray:
        return np.asarray(fwd(state, interpolate(time))).ravel()

    def integrate(t0: float, t1: float, x0: np.ndarray) -> tuple[np.ndarray, int]:
        result = solve_ivp(rhs, (t0, t1), x0, method="Radau", rtol=rtol, atol=atol)
        if not result.success:
            raise ValueError(f"forward integration failed: {result.message}")
        return result.y[:, -1], int(result.t.size)

    end, steps = integrate(0.0, duration, x[:, 0])
    diff = np.abs(end - x[:, -1])
    local = np.array(
        [
            np.abs(integrate(t[i], t[j], x[:, i])[0] - x[:, j]).mean()
            for i, j in itertools.pairwise(mesh)
        ]
    )
    nq = lay.n_q
    return ValidationResult(
        mean_abs_difference=float(diff.mean()),
        by_group={
            "q": float(diff[:nq].mean()),
            "qdot": float(diff[nq : 2 * nq].mean()),
            "a": float(diff[2 * nq :].mean()),
        },
        per_interval=float(local.mean()),
        interval_differences=local,
        integrator="scipy Radau",
        steps=steps,
    )
