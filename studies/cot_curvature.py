"""Where IPOPT's inertia corrections come from when ``cot`` is optimised alone.

Solves ``cot`` alone cold from the reference walk, and reports from IPOPT's statistics
the Hessian regularisation δ_w it added at each iteration (its inertia corrections) and
the step norms. Then, at the iterate reached after ``--iterate`` iterations, splits the
Lagrangian's Hessian into the objective's part and the constraints' part and gives:

- the eigenvalues of each part and of their sum reduced to the null space of the active
  constraints (equalities, inequalities within 1e-4 of a bound, variables within 1e-4 of
  a bound): IPOPT needs the sum positive definite there, else it adds δ_w·I;
- for each criterion with unit weight, the most negative eigenvalue of its Hessian block
  at any collocation point, in the NLP's scaled variables, and the variables its
  eigenvector weighs most;
- for the muscle that eigenvector of ``cot`` weighs most, at that point: its Bhargava
  rate, mechanical work and heat rate [W] and the eigenvalues of the rate's Hessian in
  (activation, excitation) [W], with OpenSim's two smoothed switches (forbid negative
  total power, minimum heat rate) on and off, one at a time.

    python studies/cot_curvature.py --mesh 25 --iterate 150 \\
        --json studies/results/cot_curvature.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg
from provenance import git_commit

from solver import criteria, muscles, paths
from solver import guess as guesses
from solver.metabolics import Bhargava2004Options, bhargava2004_terms
from solver.problem import BuiltProblem, ProblemConfig, _kernel, get_problem, solve
from tuner.inner import targets
from tuner.normative import load_normative

SPEED = 1.2
#: Within this distance (scaled units) a bound or inequality counts as active.
ACTIVE = 1e-4


def symmetric(upper: Any) -> np.ndarray:
    """A full symmetric matrix from a CasADi upper triangle."""
    h: np.ndarray = ca.densify(ca.DM(upper)).full()
    full: np.ndarray = h + np.triu(h, 1).T
    return full


def reduced_spectra(
    problem: BuiltProblem, w: np.ndarray, p: np.ndarray, lam_g: np.ndarray
) -> dict[str, Any]:
    """Eigenvalues of the objective's, the constraints' and the whole Lagrangian's
    Hessian on the null space of the active constraints at ``w``."""
    d = problem.derivatives
    parts = {
        "objective": symmetric(d["hess_lag"](w, p, 1.0, np.zeros_like(lam_g))),
        "constraints": symmetric(d["hess_lag"](w, p, 0.0, lam_g)),
    }
    parts["lagrangian"] = parts["objective"] + parts["constraints"]
    g_val, jac = d["jac_g"](w, p)
    g_val = np.asarray(g_val).ravel()
    active_rows = (problem.lbg == problem.ubg) | (
        (g_val - problem.lbg < ACTIVE) | (problem.ubg - g_val < ACTIVE)
    )
    at_bound = (w - problem.lbx < ACTIVE) | (problem.ubx - w < ACTIVE)
    active = np.vstack([ca.densify(ca.DM(jac)).full()[active_rows], np.eye(w.size)[at_bound]])
    basis = scipy.linalg.null_space(active, rcond=1e-10)
    out: dict[str, Any] = {
        "variables": int(w.size),
        "active_constraints": int(active.shape[0]),
        "null_space_dimension": int(basis.shape[1]),
    }
    for name, h in parts.items():
        ev = np.linalg.eigvalsh(basis.T @ h @ basis)
        out[name] = {
            "min": float(ev.min()),
            "max": float(ev.max()),
            "median_abs": float(np.median(np.abs(ev))),
            "negative": int(np.sum(ev < -1e-8)),
        }
    return out


def criterion_curvature(problem: BuiltProblem, w: np.ndarray) -> dict[str, Any]:
    """Per criterion (unit weight at one point), the most negative eigenvalue of its
    per-point Hessian over the points, where, and its eigenvector's largest entries."""
    kernel, (_, _, _, hess_fn), _ = _kernel(
        problem.config.model_path, problem.config.metabolic_model
    )
    duration, _, x, u = problem.unpack(w, SPEED)
    z = np.vstack([x / problem.x_scale[:, None], u / problem.u_scale[:, None]])
    names = [*problem.state_names, *problem.control_names, "duration"]
    pk = np.zeros(2 * problem.n_track)
    rows = kernel.offset("criteria")
    out = {}
    for i, key in enumerate(criteria.CRITERIA):
        mu = np.zeros(kernel.n_psi)
        mu[rows.start + i] = 1.0
        worst: tuple[float, float, int, np.ndarray] | None = None
        for k in range(problem.n_points):
            # The speed is a parameter at imposed speed: not among the variables.
            h = symmetric(hess_fn(z[:, k], [duration, SPEED], pk, mu))[:-1, :-1]
            ev, vectors = np.linalg.eigh(h)
            if worst is None or ev[0] < worst[0]:
                worst = (float(ev[0]), float(ev[-1]), k, vectors[:, 0])
        assert worst is not None
        top = np.argsort(-np.abs(worst[3]))[:4]
        out[key] = {
            "min_eigenvalue": worst[0],
            "max_eigenvalue_there": worst[1],
            "point": worst[2],
            "eigenvector": {names[j]: round(float(worst[3][j]), 3) for j in top},
        }
    return out


SWITCHES = {
    "opensim": Bhargava2004Options(),
    "no_minimum_heat_rate": Bhargava2004Options(enforce_minimum_heat_rate_per_muscle=False),
    "no_forbid_negative_total_power": Bhargava2004Options(forbid_negative_total_power=False),
    "neither": Bhargava2004Options(
        forbid_negative_total_power=False, enforce_minimum_heat_rate_per_muscle=False
    ),
}


def muscle_curvature(problem: BuiltProblem, w: np.ndarray, muscle: str, k: int) -> dict[str, Any]:
    """One muscle's Bhargava rate at point ``k`` of ``w`` and its Hessian's eigenvalues in
    (activation, excitation) [W], under each set of :data:`SWITCHES`."""
    model = problem.model
    nq = len(model.coordinates)
    _, _, states, controls = problem.unpack(w, SPEED)
    x, u = states[:, k], controls[:, k]
    i = model.muscle_names.index(muscle)
    m = model.muscles[i]
    q, qdot = x[:nq], x[nq : 2 * nq]
    l_mt = float(paths.muscle_tendon_length(model, m, q))
    v_mt = float(paths.lengthening_speed(model, m, q, qdot))
    a, e = ca.SX.sym("a"), ca.SX.sym("e")
    st = muscles.muscle_tendon_force(m, a, l_mt, v_mt)
    point = (float(x[2 * nq + i]), float(u[i]))
    velocity = ca.Function("v", [a], [st.fiber_velocity])
    out: dict[str, Any] = {
        "muscle": muscle,
        "point": k,
        "activation": point[0],
        "excitation": point[1],
        "fiber_velocity_m_s": float(velocity(point[0])),
    }
    for label, options in SWITCHES.items():
        t = bhargava2004_terms(
            m, e, a, st.fiber_length, st.fiber_velocity, st.fiber.active, st.fiber.total, options
        )
        heat = t.activation + t.maintenance + t.shortening
        hessian = ca.hessian(t.total, ca.vertcat(a, e))[0]
        values = ca.Function("t", [a, e], [t.total, t.mechanical_work, heat, hessian])(*point)
        rate, work, heat_rate = (float(v) for v in values[:3])
        out[label] = {
            "rate_w": rate,
            "mechanical_work_w": work,
            "heat_rate_w": heat_rate,
            "hessian_eigenvalues_w": [float(v) for v in np.linalg.eigvalsh(values[3].full())],
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=25)
    parser.add_argument("--iterate", type=int, default=150)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    # IPOPT's own inertia correction, whose δ_w > 0 marks an iteration of wrong inertia
    # (under shift_first every iteration is shifted).
    problem = get_problem(ProblemConfig(intervals=args.mesh, retry=False, shift_first=False))
    mean, weight = targets(problem, load_normative())
    start = guesses.from_reference(problem, SPEED)
    full = solve(problem, {"cot": 1.0}, start, SPEED, mean, weight)
    history = problem.solver("adaptive").stats()["iterations"]
    delta = np.asarray(history["regularization_size"], float)
    steps = np.asarray(history["d_norm"], float)
    result: dict[str, Any] = {
        "commit": git_commit(),
        "mesh": args.mesh,
        "solve": {
            "status": full.status,
            "iterations": full.iterations,
            "objective": full.objective,
            "iterations_with_inertia_correction": int(np.sum(delta > 0)),
            "median_delta_w": float(np.median(delta)),
            "max_delta_w": float(delta.max()),
            "median_step_norm": float(np.median(steps)),
        },
    }
    stopped_at = dataclasses.replace(problem.config, max_iterations=args.iterate)
    mid_problem = get_problem(stopped_at)
    mid = solve(mid_problem, {"cot": 1.0}, start, SPEED, mean, weight)
    p = mid_problem.parameters(mid.weights, SPEED, mean, weight)
    curvature = criterion_curvature(mid_problem, mid.variables)
    cot = curvature["cot"]
    muscle = next(v for v in cot["eigenvector"] if v.startswith(("a:", "e:")))[2:]
    result["iterate"] = {
        "iteration": mid.iterations,
        "objective": mid.objective,
        "reduced_hessian": reduced_spectra(mid_problem, mid.variables, p, mid.lam_g),
        "criteria": curvature,
        "muscle": muscle_curvature(mid_problem, mid.variables, muscle, cot["point"]),
    }
    print(json.dumps(result, indent=1))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
