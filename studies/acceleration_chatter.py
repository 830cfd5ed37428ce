"""Whether the joint accelerations alternate from point to point, and what smoothing them costs.

The trapezoidal scheme constrains q̇ₖ₊₁ − q̇ₖ = h (q̈ₖ + q̈ₖ₊₁) / 2: only the sum of two
neighbouring points' accelerations, so q̈ can ring (alternate in sign from point to
point) where the dynamics allow it. Solves ``cot`` alone cold from the reference walk at
each ``--smoothing`` weight (``ProblemConfig.acceleration_smoothing``, the squared
changes of q̈ between points in the regularisation) and gives, per weight, the IPOPT
iterations, the ``cot`` reached and the objective, and per coordinate the ringing index
(:func:`ringing_index`: 1 for a pure alternation, near 0 for a smooth curve) and the
largest |q̈|.

    python studies/acceleration_chatter.py --smoothing 0 --smoothing 1 \\
        --json studies/results/acceleration_chatter.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from benchmark_inner import add_metabolic_argument, checked_common, smoothing_weight
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.criteria import validate_weights
from solver.problem import ProblemConfig, get_problem, solve
from tuner.inner import targets
from tuner.normative import load_normative


def ringing_index(values: np.ndarray) -> float:
    """mean |Δ²v| / (2 mean |Δv|) over a sequence of points (dimensionless): 1 for a pure
    alternation (a, −a, a, …), 0 for a straight line, about h ω / 2 for a sine of angular
    frequency ω sampled every h (0 when v does not change)."""
    v = np.asarray(values, float)
    first = np.mean(np.abs(np.diff(v)))
    return float(np.mean(np.abs(np.diff(v, 2))) / (2.0 * first)) if first > 0 else 0.0


def accelerations(controls: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The q̈ rows of a solution's controls [SI] by coordinate (``qddot:<name>``)."""
    return {n.split(":", 1)[1]: controls[i] for i, n in enumerate(names) if n.startswith("qddot:")}


def main(argv: list[str] | None = None) -> int:
    """Solve ``cot`` alone at every weight and print (and with ``--json`` write) the
    iterations, the ``cot`` and each coordinate's ringing."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50, help="mesh intervals")
    parser.add_argument("--speed", type=float, default=1.2, help="imposed speed [m/s]")
    parser.add_argument(
        "--smoothing",
        type=smoothing_weight,
        action="append",
        default=[],
        metavar="W",
        help="an acceleration_smoothing weight to solve at (repeatable; default 0 and 1)",
    )
    parser.add_argument("--json", default=None, help="write the solves here")
    add_metabolic_argument(parser)
    parser.set_defaults(metabolic="bhargava2004_epigraph")
    args = parser.parse_args(argv)
    weights = args.smoothing or [0.0, 1.0]
    if len(set(weights)) < len(weights):
        parser.error(f"--smoothing: each weight once, got {weights}")
    speed = checked_common(parser, args)
    commit = git_commit()
    normative = load_normative()
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for weight in weights:
        problem = get_problem(
            ProblemConfig(
                intervals=args.mesh, metabolic_model=args.metabolic, acceleration_smoothing=weight
            )
        )
        s = solve(
            problem,
            validate_weights({"cot": 1.0}),
            guesses.from_reference(problem, speed),
            speed,
            *targets(problem, normative),
        )
        _, _, _, controls = problem.unpack(s.variables, speed)
        qdd = accelerations(controls, problem.layout.control_names)
        row = {
            "acceleration_smoothing": weight,
            "success": s.success,
            "status": s.status,
            "iterations": s.iterations,
            "wall_time_s": s.wall_time_s,
            "cot": s.criteria["cot"],
            "objective": s.objective,
            "regularisation": s.regularisation,
            "ringing_index": {k: ringing_index(v) for k, v in qdd.items()},
            "max_abs_qddot": {k: float(np.max(np.abs(v))) for k, v in qdd.items()},
        }
        rows.append(row)
        ringing = row["ringing_index"]
        print(
            f"smoothing {weight:g}: {s.status}, {s.iterations} iterations, "
            f"cot {s.criteria['cot']:.5f}, "
            f"objective {s.objective:.5f}; ringing median {np.median(list(ringing.values())):.2f}, "
            f"largest {max(ringing.values()):.2f} ({max(ringing, key=ringing.__getitem__)})  "
            f"({time.perf_counter() - t0:.0f} s so far)",
            flush=True,
        )
    if args.json:
        write_summary(
            Path(args.json),
            {
                **header(commit),
                "mesh": args.mesh,
                "speed_m_s": speed,
                "metabolic_model": args.metabolic,
                "solves": rows,
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
