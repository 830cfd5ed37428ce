"""The inner loop as the tuner and the command line use it: one predictive solve.

Joins the solver (which knows nothing of normative data) with a normative set: the
default initial guess comes from the set's joint angles, the ``tracking`` criterion's
targets from its means and SDs (:mod:`tuner.tracking`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from solver import guess as guesses
from solver.criteria import CRITERIA, validate_weights
from solver.export import export_grf, export_states
from solver.model import DEFAULT_MODEL_PATH, model_file
from solver.problem import (
    DEFAULT_SPEED_M_S,
    BuiltProblem,
    Guess,
    ProblemConfig,
    check_speed,
    get_problem,
    solve,
    tracked_names,
)
from solver.solution import STANDARD_GRAVITY, GaitSolution, load_solution, save_solution
from tuner.evaluation import ANGLE_MAP, PELVIS_TILT
from tuner.normative import NormativeSet, load_normative
from tuner.tracking import kinematic_curves, tracking_targets

GUESS_KINDS = ("reference", "normative", "tracking")


@dataclass(frozen=True)
class SolveRequest:
    """What one inner solve needs besides the built problem."""

    weights: dict[str, float]
    speed_m_s: float
    guess: str = "reference"


def parse_weights(text: str) -> dict[str, float]:
    """``cot=1,muscle_activity=0.5`` → a weight dictionary (validated).

    Raises
    ------
    ValueError
        Malformed pairs, a criterion given twice, unknown criteria, negative, non-finite
        or too large weights.
    """
    weights: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        if not sep:
            raise ValueError(f"--weights: expected criterion=value, got {part!r}")
        if key.strip() in weights:
            raise ValueError(f"--weights: {key.strip()!r} is given twice")
        try:
            weights[key.strip()] = float(value)
        except ValueError:
            raise ValueError(
                f"--weights: {key.strip()!r} has a non-numeric weight {value!r}"
            ) from None
    return validate_weights(weights)


def interval_counts(text: str) -> list[int]:
    """``25,50,100`` → mesh interval counts.

    Raises
    ------
    ValueError
        A count that is not an integer, or none at all.
    """
    try:
        counts = [int(m) for m in text.split(",") if m.strip()]
    except ValueError:
        raise ValueError(f"--mesh: comma-separated interval counts, got {text!r}") from None
    if not counts:
        raise ValueError("--mesh: at least one interval count")
    return counts


def scheme_names(text: str) -> list[str]:
    """``trapezoidal,radau2`` → scheme names among :data:`solver.transcription.SCHEMES`.

    Raises
    ------
    ValueError
        An unknown scheme, or none at all.
    """
    from solver.transcription import SCHEMES

    names = [s.strip() for s in text.split(",") if s.strip()]
    unknown = [s for s in names if s not in SCHEMES]
    if not names or unknown:
        detail = f": unknown scheme {unknown[0]!r}" if unknown else ""
        raise ValueError(f"--scheme: among {', '.join(SCHEMES)}, got {text!r}{detail}")
    return names


def parse_speed(text: str) -> tuple[str, float]:
    """``1.2`` → (imposed, 1.2); ``free`` → (free, default speed as the guess's)."""
    if text.strip().lower() == "free":
        return "free", DEFAULT_SPEED_M_S
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--speed must be a number of m/s or 'free', got {text!r}") from None
    return "imposed", check_speed(value)


def targets(problem: BuiltProblem, normative: NormativeSet) -> tuple[np.ndarray, np.ndarray]:
    """Tracking targets of ``normative`` at the problem's points."""
    return tracking_targets(tracked_names(problem.model), problem.transcription.tau, normative)


def model_path(name_or_path: str) -> str | None:
    """:attr:`ProblemConfig.model_path` of a built-in model's name or a model file
    (``None`` for the default model, so that its problems share one build key)."""
    path = model_file(name_or_path)
    return None if path == DEFAULT_MODEL_PATH else str(path)


def initial_guess(
    problem: BuiltProblem, normative: NormativeSet, kind: str, speed_m_s: float
) -> Guess:
    """The guess of ``kind``.

    ``reference``: the built-in models' reference walk (the default),
    ``normative``: the normative set's kinematics, ``tracking``: a solve of the tracking
    problem from the normative guess (Lin & Pandy 2017's practice).
    """
    if kind == "reference":
        return guesses.from_reference(problem, speed_m_s)
    if kind not in GUESS_KINDS:
        raise ValueError(f"--guess must be one of {', '.join(GUESS_KINDS)} or a solution file")
    # A locked coordinate (the lumbar of gait2d_locked_lumbar) is not the model's to move.
    curves = {
        k: v for k, v in kinematic_curves(normative).items() if k in problem.model.coordinate_names
    }
    base = guesses.from_kinematics(problem, curves, speed_m_s)
    if kind == "normative":
        return base
    mean, weight = targets(problem, normative)
    tracked = solve(problem, {"tracking": 1.0}, base, speed_m_s, mean, weight)
    return guesses.from_solution(problem, tracked)


def run(
    config: ProblemConfig,
    request: SolveRequest,
    normative: NormativeSet,
    guess: Guess | None = None,
) -> GaitSolution:
    """Build (or reuse) the problem and solve it once."""
    problem = get_problem(config)
    start = (
        guess
        if guess is not None
        else initial_guess(problem, normative, request.guess, request.speed_m_s)
    )
    mean, weight = targets(problem, normative)
    return solve(problem, request.weights, start, request.speed_m_s, mean, weight)


def format_summary(solution: GaitSolution) -> str:
    lines = [
        f"status      {solution.status} ({'converged' if solution.success else 'NOT converged'})",
        f"iterations  {solution.iterations}",
        f"wall time   {solution.wall_time_s:.2f} s",
        *(
            [f"attempts    {'; '.join(str(a) for a in solution.attempts)}"]
            if len(solution.attempts) > 1
            else []
        ),
        f"objective   {solution.objective:.6g}",
        f"speed       {solution.speed_m_s:.3f} m/s",
        f"stride      {solution.stride_length_m:.3f} m in {solution.stride_duration_s:.3f} s",
        f"{'criterion':<16} {'weight':>10} {'value':>12} {'weighted':>12}",
    ]
    for key in CRITERIA:
        w, value, weighted = solution.weights[key], solution.criteria[key], solution.weighted[key]
        lines.append(f"{key:<16} {w:10.4g} {value:12.5g} {weighted:12.5g}")
    lines.append(f"{'regularisation':<16} {'':>10} {'':>12} {solution.regularisation:12.5g}")
    diagnosis = solution.diagnosis()
    if diagnosis:
        lines += ["", diagnosis]
    elif solution.at_bounds:
        lines += [
            "",
            "Variables pinned at their bounds (the optimum is theirs, not the criteria's):",
        ]
        lines += [f"  {b}" for b in solution.at_bounds]
    return "\n".join(lines)


def plot_solution(solution: GaitSolution, path: Path, also: Sequence[Path] = ()) -> Path:
    """Joint angles, moments and GRF over the gait cycle (right leg), one figure, saved to
    ``path`` and to each of ``also`` (other formats of the same drawing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cycle = solution.cycle
    pct = 100.0 * (cycle.time - cycle.time[0]) / cycle.duration_s
    # The scored angles' clinical signs (pelvis tilt aside: the model's has another zero).
    joints = [
        (coordinate, sign, variable.replace("_", " "))
        for variable, (coordinate, sign) in ANGLE_MAP.items()
        if variable != PELVIS_TILT
    ]
    fig, axes = plt.subplots(3, 3, figsize=(12, 8), constrained_layout=True)
    mass = cycle.body_mass_kg
    for col, (name, sign, label) in enumerate(joints):
        j = cycle.coordinate_index(name)
        axes[0, col].plot(pct, sign * np.degrees(cycle.coordinates[:, j]))
        axes[0, col].set_title(f"{label} [deg]")
        axes[1, col].plot(pct, cycle.joint_moments[:, j] / mass)
        axes[1, col].set_title(f"{name} moment [N·m/kg]")
    weight = mass * STANDARD_GRAVITY
    for col, (label, k) in enumerate((("GRF anterior", 0), ("GRF vertical", 1))):
        axes[2, col].plot(pct, cycle.grf_right[:, k] / weight, label="right")
        axes[2, col].plot(pct, cycle.grf_left[:, k] / weight, label="left")
        axes[2, col].set_title(f"{label} [BW]")
        axes[2, col].legend()
    axes[2, 2].plot(pct, solution.activations)
    axes[2, 2].set_title("activations [-]")
    for ax in axes.ravel():
        ax.set_xlabel("% gait cycle")
    fig.suptitle(
        f"{solution.status}: " + ", ".join(f"{k}={w:g}" for k, w in solution.weights.items() if w)
    )
    for file in (path, *also):
        fig.savefig(file)
    plt.close(fig)
    return path


def cli_solve(args: argparse.Namespace) -> int:
    weights = parse_weights(args.weights)
    mode, speed = parse_speed(args.speed)
    config = ProblemConfig(
        intervals=args.mesh,
        scheme=args.scheme,
        speed_mode=mode,
        model_path=model_path(args.model),
    )
    normative = load_normative(args.normative)
    guess: Guess | None = None
    guess_kind = args.guess
    if args.guess not in GUESS_KINDS:
        previous = load_solution(args.guess)
        guess = guesses.from_solution(get_problem(config), previous)
        guess_kind = "solution"
    solution = run(config, SolveRequest(weights, speed, guess_kind), normative, guess)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    saved = save_solution(solution, out / "solution.npz")
    figure = plot_solution(solution, out / "solution.png")
    model = get_problem(config).model
    states = export_states(model, solution, out / "states.sto")
    grf = export_grf(model, solution, out / "grf.mot")
    if args.json:
        print(
            json.dumps(
                {**solution.summary(), "files": [str(saved), str(figure), str(states), str(grf)]},
                indent=1,
            )
        )
    else:
        print(format_summary(solution))
        print(f"\nwrote {saved}, {figure}, {states}, {grf}")
    return 0 if solution.success else 1


def validation_rows(
    schemes: Sequence[str],
    meshes: Sequence[int],
    weights: str,
    speed: float,
    normative: str | None,
    constraint_tolerance: float,
    max_iterations: int,
    refine: bool,
) -> list[dict[str, Any]]:
    """Solve ``weights`` (``criterion=weight,…``) on each scheme and mesh (each finer mesh
    from the coarser solution; with ``refine`` each mesh again with its nodes moved to
    spread the local error evenly), forward-integrate each solution's controls
    (:func:`solver.validation.validate`) and return one row per solve, printing each as
    it comes: scheme, intervals, mesh (``uniform``/``refined``), status, objective, the
    mean absolute end-state difference over the half cycle [scaled states], per state
    group and per interval. ``normative``: the set whose guess starts the coarsest mesh
    (``None``: the default).

    Raises
    ------
    ValueError
        A bad speed, scheme, mesh or weight, or an unknown normative set: before any
        solve, in that order.
    """
    from solver.transcription import refined_nodes
    from solver.validation import validate

    check_speed(speed)
    # Every configuration is checked before the first (long) solve.
    configs = {
        (s, m): ProblemConfig(
            intervals=m,
            scheme=s,
            constraint_tolerance=constraint_tolerance,
            max_iterations=max_iterations,
        )
        for s in schemes
        for m in meshes
    }
    parsed = parse_weights(weights)
    normative_set = load_normative(normative)
    rows: list[dict[str, Any]] = []
    print(f"constraint violation ≤ {constraint_tolerance:g} (scaled)")
    print(
        f"{'scheme':<16} {'intervals':>9} {'mesh':<8} {'status':<22} {'objective':>12} "
        f"{'end-state diff':>15} {'q':>9} {'qdot':>9} {'a':>9} {'per interval':>13} "
        f"{'solve s':>8}"
    )

    def solve_and_validate(
        config: ProblemConfig, start: GaitSolution | None
    ) -> tuple[GaitSolution, np.ndarray]:
        problem = get_problem(config)
        guess = guesses.from_solution(problem, start) if start is not None else None
        solution = run(config, SolveRequest(parsed, speed), normative_set, guess)
        result = validate(problem, solution)
        mesh = "uniform" if config.mesh_nodes is None else "refined"
        rows.append(
            {
                "scheme": config.scheme,
                "intervals": config.intervals,
                "mesh": mesh,
                "status": solution.status,
                "success": solution.success,
                "objective": solution.objective,
                "end_state_difference": result.mean_abs_difference,
                "per_interval_difference": result.per_interval,
                **result.by_group,
            }
        )
        print(
            f"{config.scheme:<16} {config.intervals:9d} {mesh:<8} {solution.status:<22} "
            f"{solution.objective:12.6g} {result.mean_abs_difference:15.4g} "
            f"{result.by_group['q']:9.3g} {result.by_group['qdot']:9.3g} "
            f"{result.by_group['a']:9.3g} {result.per_interval:13.3g} "
            f"{solution.wall_time_s:8.1f}",
            flush=True,
        )
        return solution, result.interval_differences

    for scheme in schemes:
        previous: GaitSolution | None = None
        for mesh in meshes:
            config = configs[scheme, mesh]
            # Each finer mesh starts from the coarser solution, resampled (mesh refinement).
            solution, local = solve_and_validate(config, previous)
            previous = solution
            if refine:
                # As many intervals again, placed so that each errs about equally.
                nodes = refined_nodes(get_problem(config).transcription, local)
                solve_and_validate(dataclasses.replace(config, mesh_nodes=nodes), solution)
    return rows


def cli_validate(args: argparse.Namespace) -> int:
    meshes = interval_counts(str(args.mesh))
    rows = validation_rows(
        scheme_names(str(args.scheme)),
        meshes,
        args.weights,
        args.speed,
        args.normative,
        args.constraint_tolerance,
        args.max_iterations,
        args.refine,
    )
    if args.json:
        print(json.dumps(rows, indent=1))
    failed = [r for r in rows if not r["success"]]
    for r in failed:
        print(
            f"gaittune: {r['scheme']} at {r['intervals']} intervals did not converge: {r['status']}"
        )
    ok = not failed and all(math.isfinite(r["end_state_difference"]) for r in rows)
    return 0 if ok else 1
