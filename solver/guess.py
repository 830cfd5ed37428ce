"""Initial guesses for the inner problem.

- :func:`from_reference`: a reference walk of the model (for the built-in model, the
  predictive solution shipped with Moco's example2DWalking); the default for the built-in
  model: a solve from it takes fewer IPOPT iterations than from the normative kinematics.
- :func:`from_kinematics`: joint angles of a normative set over the gait cycle (right leg
  from right heel strike; the left leg is the same curve half a cycle later), pelvis
  translation from the speed, the pelvis height that puts the lowest sphere on the ground,
  velocities and accelerations by periodic differentiation, activations and excitations
  at 0.1. A data-informed guess converges far more reliably than a quasi-random one
  (Falisse et al. 2019; Lin & Pandy 2017, J Biomech 59, for tracking solutions as
  guesses).
- :func:`from_solution`: a previous solution, resampled to this problem's points, with
  its IPOPT multipliers when the problem is the same (warm start).
- :func:`closest_solution`: of several solved gaits, the one to warm-start new weights
  from, by :func:`objective_under` (a gait's objective under other weights).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from solver import muscles, paths, skeleton
from solver.bounds import TENDON_FORCE_BOUNDS
from solver.criteria import CRITERIA, typical_size, validate_weights
from solver.problem import NLP_FIELDS, BuiltProblem, Guess, config_dict
from solver.sides import mirror_name, side_of
from solver.solution import GaitSolution
from solver.solving import epigraph_floor, without_epigraph_multipliers

#: Penetration [m] of the lowest sphere in the guess: about the static depth in stance.
GUESS_PENETRATION_M = 0.004
GUESS_ACTIVATION = 0.1
#: Bisections of a guessed tendon force over [0, 5]: 5/2⁴⁰ ≈ 5e-12.
TENDON_BISECTIONS = 40
#: A guessed metabolic slack (an epigraph ``cot``) is this far above its largest floor [W].
EPIGRAPH_GUESS_MARGIN_W = 0.5


def half_cycle_duration_guess(speed_m_s: float) -> float:
    """Step time [s] from the speed: step length ≈ 0.45 + 0.2·v m (a fit to adult walking
    between 0.8 and 1.8 m/s, Grieve 1968's near-linear step length–speed relation)."""
    return (0.45 + 0.2 * speed_m_s) / speed_m_s


def _periodic_derivative(values: np.ndarray, dt: float) -> np.ndarray:
    """Central differences of samples of a periodic signal (last sample = first)."""
    core = values[..., :-1]
    d = (np.roll(core, -1, axis=-1) - np.roll(core, 1, axis=-1)) / (2 * dt)
    return np.concatenate([d, d[..., :1]], axis=-1)


def from_kinematics(
    problem: BuiltProblem,
    curves: Mapping[str, np.ndarray],
    speed_m_s: float,
    duration_s: float | None = None,
) -> Guess:
    """A guess from joint-angle curves over the full gait cycle.

    Parameters
    ----------
    problem : the built problem the guess is for.
    curves : by right-side or midline coordinate name (``hip_flexion_r``, ``knee_angle_r``,
        ``ankle_angle_r``, ``pelvis_tilt``, ``lumbar``), the coordinate [rad] at uniformly
        spaced phases from 0 to 1 of the cycle (right heel strike to right heel strike,
        both ends included), in OpenSim's signs. Missing coordinates are held at 0.
    speed_m_s : walking speed [m/s].
    duration_s : half-cycle duration T [s] (default :func:`half_cycle_duration_guess`).
    """
    model = problem.model
    names = model.coordinate_names
    known = set(names)
    for name in curves:
        if name not in known:
            raise ValueError(f"guess curve for unknown coordinate {name!r}")
    T = duration_s if duration_s is not None else half_cycle_duration_guess(speed_m_s)
    tau = problem.transcription.tau
    n_full = 2 * (len(tau) - 1) + 1
    phase_full = np.linspace(0.0, 1.0, n_full)
    nq = len(names)
    q_full = np.zeros((nq, n_full))
    for j, name in enumerate(names):
        # A left coordinate follows the right one half a cycle later.
        left = side_of(name) == 1
        source, shift = (mirror_name(name), 0.5) if left else (name, 0.0)
        if source in curves:
            c = np.asarray(curves[source], float)
            grid = np.linspace(0.0, 1.0, len(c))
            q_full[j] = np.interp((phase_full + shift) % 1.0, grid, c)
    tx, ty = model.coordinate_index("pelvis_tx"), model.coordinate_index("pelvis_ty")
    q_full[tx] = speed_m_s * 2 * T * phase_full
    lo, hi = model.coordinates[ty].working_range
    q_full[ty] = 0.5 * (lo + hi)
    kin = skeleton.segment_kinematics(model, q_full, np.zeros_like(q_full))
    lowest = np.min(
        [
            skeleton.point_kinematics(kin, c.segment, c.location).pos[1] - c.radius
            for c in model.contacts
        ],
        axis=0,
    )
    # Lift or lower the whole body so the lowest sphere just touches, then smooth the
    # height with a short periodic moving average so the velocities stay plausible.
    ty_raw = q_full[ty] - lowest - GUESS_PENETRATION_M
    kernel = np.ones(5) / 5
    core = ty_raw[:-1]
    ty_smooth = np.convolve(np.concatenate([core[-2:], core, core[:2]]), kernel, mode="valid")
    q_full[ty] = np.append(ty_smooth, ty_smooth[0])
    dt = 2 * T / (n_full - 1)
    qdot_full = _periodic_derivative(
        q_full - np.outer(q_full[:, -1] - q_full[:, 0], phase_full), dt
    )
    qdot_full[tx] = speed_m_s
    qddot_full = _periodic_derivative(qdot_full, dt)
    n = len(tau)
    if problem.transcription.evenly_spaced:
        q, qdot, qddot = q_full[:, :n], qdot_full[:, :n], qddot_full[:, :n]
    else:
        # The cycle's phase at the points (Radau IIA's stages, or a graded mesh's nodes,
        # are not evenly spaced).
        q, qdot, qddot = (
            np.array([np.interp(tau / 2, phase_full, row) for row in values])
            for values in (q_full, qdot_full, qddot_full)
        )
    return _resting_muscles(problem, q, qdot, qddot, T, speed_m_s)


def _resting_muscles(
    problem: BuiltProblem,
    q: np.ndarray,
    qdot: np.ndarray,
    qddot: np.ndarray,
    duration_s: float,
    speed_m_s: float,
) -> Guess:
    """A guess from kinematics at the points, clipped to the bounds, with every muscle at
    :data:`GUESS_ACTIVATION` and the actuators idle."""
    model = problem.model
    nm, na, n = len(model.muscles), len(model.actuators), q.shape[1]
    q = _clip_rows(problem, q, "q:")
    qdot = _clip_rows(problem, qdot, "qdot:")
    qddot = _clip_rows(problem, qddot, "qddot:")
    a = np.full((nm, n), GUESS_ACTIVATION)
    ft, dft = _tendons_in_equilibrium(problem, q, qdot, a)
    states = np.vstack([q, qdot, a, ft])
    controls = np.vstack([np.full((nm, n), GUESS_ACTIVATION), np.zeros((na, n)), qddot, dft])
    return Guess(states, _with_slacks(problem, states, controls), duration_s, speed_m_s)


def _with_slacks(problem: BuiltProblem, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """``controls`` [n_u × n] followed, for an epigraph ``cot``, by each muscle's metabolic
    slack at the points: the largest of its floors (E, m · 1 W/kg + Ẇ) and 0, plus
    :data:`EPIGRAPH_GUESS_MARGIN_W`, so that the guess is strictly inside the epigraph."""
    if not problem.layout.epigraph_rows:
        return controls
    top = epigraph_floor(problem, states, controls)
    return np.vstack([controls, top + EPIGRAPH_GUESS_MARGIN_W])


def _tendons_in_equilibrium(
    problem: BuiltProblem, q: np.ndarray, qdot: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Compliant tendons' normalised forces and rates at the points of ``q``, ``qdot``
    [n_q × n] and activations ``a`` [n_m × n]: at each point the force F̃_T ∈ [0, 5] at which
    the still tendon carries what its fibre pulls (the equilibrium row zero with
    dF̃_T/dt = 0, found by bisection: the residual grows with F̃_T, as a longer tendon
    leaves a shorter fibre), and the rates zero."""
    model = problem.model
    lo, hi = TENDON_FORCE_BOUNDS
    forces = []
    for name in model.compliant_muscle_names:
        k = model.muscle_names.index(name)
        muscle = model.muscles[k]
        l_mt = paths.muscle_tendon_length(model, muscle, q)
        v_mt = paths.lengthening_speed(model, muscle, q, qdot)
        low, high = np.full(q.shape[1], lo), np.full(q.shape[1], hi)
        for _ in range(TENDON_BISECTIONS):
            mid = 0.5 * (low + high)
            residual = muscles.muscle_tendon_force(muscle, a[k], l_mt, v_mt, mid, 0.0).equilibrium
            low, high = np.where(residual < 0, mid, low), np.where(residual < 0, high, mid)
        forces.append(0.5 * (low + high))
    n_ft = len(forces)
    return np.array(forces).reshape(n_ft, q.shape[1]), np.zeros((n_ft, q.shape[1]))


def _clip_rows(problem: BuiltProblem, values: np.ndarray, prefix: str) -> np.ndarray:
    """Clip rows of states or controls named ``prefix…`` to their SI bounds."""
    in_states = prefix in ("q:", "qdot:", "a:", "ft:")
    names = problem.state_names if in_states else problem.control_names
    lo, hi = problem.x_bounds if in_states else problem.u_bounds
    rows = [i for i, s in enumerate(names) if s.startswith(prefix)]
    clipped: np.ndarray = np.clip(values, lo[rows][:, None], hi[rows][:, None])
    return clipped


def from_solution(problem: BuiltProblem, solution: GaitSolution) -> Guess:
    """A guess from a previous solution.

    Solved by the same configuration: its variables and IPOPT multipliers as they are
    (a warm start; where an epigraph ``cot`` did not weigh, its slacks start above their
    floors, and their multipliers at 0). Otherwise: its half cycle resampled to this
    problem's points, without multipliers.

    Raises
    ------
    ValueError
        The solution is of another model (by the model file's content; a solution that
        does not say, from an older file, is taken as it is).
    """
    check_model(problem, solution)
    duration, speed, x, u = resample_solution(problem, solution)
    if _same_problem(problem, solution):
        rows = problem.layout.epigraph_rows
        lam_x, lam_g = solution.lam_x, solution.lam_g
        if rows:
            # Slacks fixed at 0 (cot did not weigh) start above their floors again, and
            # slacks that floated far above them (cot barely weighed) start near them.
            u = u.copy()
            top = epigraph_floor(problem, x, u) + EPIGRAPH_GUESS_MARGIN_W
            inert = not solution.weights.get("cot", 0.0)
            u[rows] = top if inert else np.minimum(u[rows], top)
            if inert and lam_x is not None and lam_g is not None:
                # Multipliers of fixed slacks and freed rows say nothing of an epigraph
                # that weighs (solver.solving.solve then starts such a solve cold).
                lam_x, lam_g = without_epigraph_multipliers(problem, lam_x, lam_g)
        return Guess(x, u, duration, speed, lam_x, lam_g)
    return Guess(x, u, duration, speed)


def objective_under(
    criteria: Mapping[str, float],
    regularisation: float,
    solved_weights: Mapping[str, float],
    weights: Mapping[str, float],
) -> float:
    """A solved gait's objective under other weights, in those weights' units.

    The NLP minimises Σ wᵢJᵢ / Σ wᵢsᵢ + reg (sᵢ: :data:`solver.criteria.TYPICAL`) and
    reports the regularisation multiplied back by its own Σ wᵢsᵢ, so a stored
    regularisation is in the units of the weights it was solved with. Rescaled to the new
    weights' units the result is Σ w'ᵢJᵢ + reg · Σ w'ᵢsᵢ / Σ wᵢsᵢ, which scales with
    ``weights``: multiplying them all by c multiplies every candidate's value by c, so
    the ranking does not change.

    Parameters
    ----------
    criteria : the gait's unweighted criteria by key (units of :mod:`solver.criteria`).
    regularisation : its reported regularisation, in the units of ``solved_weights``.
    solved_weights : the weights it was solved with, by key (missing keys weigh 0).
    weights : the new weights, by key (missing keys weigh 0).

    Returns
    -------
    float
        Σ w'ᵢJᵢ + the rescaled regularisation, in the units of Σ w'ᵢJᵢ.

    Raises
    ------
    ValueError
        Invalid weights (see :func:`solver.criteria.validate_weights`), or a weight for
        a criterion that ``criteria`` does not report.
    """
    old = validate_weights(dict(solved_weights))
    new = validate_weights(dict(weights))
    missing = sorted(k for k, w in new.items() if w and k not in criteria)
    if missing:
        raise ValueError(f"weights for criteria the solution does not report: {missing}")
    terms = sum(w * criteria[k] for k, w in new.items() if w)
    size_old = typical_size([old[k] for k in CRITERIA])
    size_new = typical_size([new[k] for k in CRITERIA])
    return float(terms + regularisation / size_old * size_new)


def closest_solution(
    pool: Sequence[GaitSolution],
    weights: Mapping[str, float],
    *,
    problem: BuiltProblem | None = None,
) -> GaitSolution:
    """The solved gait that scores best under ``weights``: where to warm-start them from.

    A solution keeps its unweighted criteria, so its objective under the new weights
    (:func:`objective_under`) costs nothing to compute. The lowest is the candidate
    nearest the new optimum in the measure IPOPT descends, a better start than the
    candidate with the nearest mix of weights.

    Parameters
    ----------
    pool : solved gaits; unconverged ones are passed over (their criteria describe no
        optimum).
    weights : the new weights, by key.
    problem : when given, gaits of another NLP or model than ``problem``'s are passed
        over too.

    Raises
    ------
    ValueError
        An empty pool, no converged gait (of ``problem``'s model and NLP) in it, or invalid
        weights.
    """
    if not pool:
        raise ValueError("no solved gait to warm-start from")
    converged = [s for s in pool if s.success]
    if not converged:
        raise ValueError(f"none of the {len(pool)} solved gaits converged")
    candidates = converged
    if problem is not None:
        candidates = [s for s in converged if _same_problem(problem, s) and _same_model(problem, s)]
        if not candidates:
            raise ValueError(
                f"none of the {len(converged)} converged gaits is of this problem's model "
                f"(model {problem.model_hash[:12]}) and NLP "
                f"({', '.join(f'{k}={getattr(problem.config, k)!r}' for k in NLP_FIELDS)})"
            )
    return min(
        candidates,
        key=lambda s: objective_under(s.criteria, s.regularisation, s.weights, weights),
    )


def check_model(problem: BuiltProblem, solution: GaitSolution) -> None:
    """Refuse a solution of another model than ``problem``'s, by the model file's content
    (:func:`solver.model.model_content_hash`): a copy of the same file elsewhere passes,
    an edited one does not. A solution without a hash (an older file) passes.

    Raises
    ------
    ValueError
        Naming both hashes (their first 12 characters).
    """
    if not _same_model(problem, solution):
        raise ValueError(
            f"the solution is of another model (model {str(solution.model_hash)[:12]}) than "
            f"the problem's (model {problem.model_hash[:12]})"
        )


def _same_model(problem: BuiltProblem, solution: GaitSolution) -> bool:
    """The solution's model file had the problem's content (or it does not say)."""
    return solution.model_hash is None or solution.model_hash == problem.model_hash


def _same_problem(problem: BuiltProblem, solution: GaitSolution) -> bool:
    """The same NLP (variables, constraints): IPOPT's settings may differ."""
    mine = config_dict(problem.config)
    return (
        all(solution.config.get(k) == mine[k] for k in NLP_FIELDS)
        and solution.variables.size == problem.lbx.size
    )


def resample_solution(
    problem: BuiltProblem, solution: GaitSolution
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """(T, speed, states, controls) of ``solution`` at ``problem``'s points (SI).

    Raises
    ------
    ValueError
        The same NLP, but the solution is of another model's content (:func:`check_model`).
    """
    if _same_problem(problem, solution):
        check_model(problem, solution)
        return problem.unpack(solution.variables, solution.speed_m_s)
    cycle = solution.cycle
    half = (len(cycle.time) + 1) // 2
    t_half = cycle.time[:half] - cycle.time[0]
    duration = float(t_half[-1])
    t = problem.transcription.tau * duration
    na = len(problem.model.actuators)

    def resample(values: np.ndarray) -> np.ndarray:
        return np.array([np.interp(t, t_half, col) for col in values[:half].T])

    q = resample(cycle.coordinates)
    qdot = resample(cycle.speeds)
    a = resample(solution.activations)
    e = resample(cycle.excitations)
    tau = resample(solution.actuator_torques) if na else np.zeros((0, len(t)))
    qddot = np.gradient(qdot, t, axis=1)
    n_ft = len(problem.model.compliant_muscle_names)
    if n_ft and solution.tendon_forces.shape[1:] == (n_ft,):
        ft = resample(solution.tendon_forces)
        dft = np.gradient(ft, t, axis=1)
    else:
        # A file from before tendon forces were kept: each tendon starts where it carries
        # its fibre's force.
        ft, dft = _tendons_in_equilibrium(problem, q, qdot, a)
    states, controls = np.vstack([q, qdot, a, ft]), np.vstack([e, tau, qddot, dft])
    return duration, cycle.speed_m_s, states, _with_slacks(problem, states, controls)


#: Coordinates of joints that the reference walk's model (``2D_gait.osim``) welds at
#: 0 rad: a model that frees them (``studies/derive_toe_model.py``) starts them there.
WELDED_IN_REFERENCE = ("mtp_angle_r", "mtp_angle_l")

#: The built-in model's reference walk (see ``studies/derive_reference_guess.py``).
REFERENCE_GUESS_PATH = Path(__file__).parent / "models" / "gait2d_guess.csv"


def read_reference(path: str | Path | None = None) -> tuple[tuple[str, ...], np.ndarray]:
    """Coordinate names and rows (time [s], then coordinates) of a reference walk CSV."""
    path = Path(path) if path is not None else REFERENCE_GUESS_PATH
    try:
        lines = [
            ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")
        ]
    except FileNotFoundError:
        raise ValueError(f"reference guess file not found: {path}") from None
    header = tuple(h.strip() for h in lines[0].split(","))
    if header[0] != "time":
        raise ValueError(f"{path}: the first column must be 'time', got {header[0]!r}")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return header[1:], data


def from_reference(
    problem: BuiltProblem, speed_m_s: float, path: str | Path | None = None
) -> Guess:
    """A guess from a reference walk of the model (default: the built-in model's, a
    predictive solution of Falisse et al. 2019 shipped with Moco's example2DWalking).

    The half cycle's joint angles are kept; its duration is set so that the reference's
    step length is walked at ``speed_m_s``; velocities and accelerations by differentiation.

    A model with fewer coordinates (one with a locked joint) takes the reference's columns
    of its own coordinates; one with a joint the reference's model welds
    (:data:`WELDED_IN_REFERENCE`, the toes) starts it at the weld's 0 rad.

    Raises
    ------
    ValueError
        When the model has a coordinate the reference lacks.
    """
    names, data = read_reference(path)
    model = problem.model
    missing = sorted(set(model.coordinate_names) - set(names) - set(WELDED_IN_REFERENCE))
    if missing:
        raise ValueError(
            f"the reference walk has no {', '.join(missing)} (it has {', '.join(names)}): "
            "start from the normative set's kinematics instead"
        )
    t_ref = data[:, 0] - data[0, 0]
    tx = model.coordinate_index("pelvis_tx")
    ref_tx = data[:, 1 + names.index("pelvis_tx")]
    duration = float(ref_tx[-1] - ref_tx[0]) / speed_m_s
    tau = problem.transcription.tau
    q = np.array(
        [
            np.interp(tau, t_ref / t_ref[-1], data[:, 1 + names.index(n)])
            if n in names
            else np.zeros_like(tau)
            for n in model.coordinate_names
        ]
    )
    q[tx] = speed_m_s * duration * tau
    # The step where the points are evenly spaced (as before uneven ones were handled, to
    # the bit), else their times.
    even = problem.transcription.evenly_spaced
    spacing = duration * (tau[1] - tau[0]) if even else duration * tau
    qdot = np.gradient(q, spacing, axis=1)
    qdot[tx] = speed_m_s
    qddot = np.gradient(qdot, spacing, axis=1)
    return _resting_muscles(problem, q, qdot, qddot, duration, speed_m_s)
