"""How close to its optimum does a solve stop? IPOPT's tolerance in the region the tuner
searches (issue 10, §1).

IPOPT stops when the scaled KKT error is under ``tol`` (1e-4 by default here). Where the
objective is flat, a dual infeasibility under 1e-4 can leave the objective well above its
optimum, so that a warm-started trial may stop a few iterations after its start and
score its start's gait. This script measures the gap, at one mesh and the default
normative set's speed, for Veerkamp et al.'s (2021, J Biomech) Table 3 combination, the
README's ``hand 0`` vector and seeded ``cot``-led vectors (as ``benchmark_inner.py``'s;
all normalised by the ``cot``-alone walk):

- each is solved cold at every ``--tolerances`` value and, from each vector's previous
  neighbour (the vector before it, solved at the same tolerance), warm as a tuner's trial
  is;
- every solution is then polished: solved again warm from itself at ``--polish``
  (default 1e-8), which finds the optimum it stopped short of (local optima differ, so
  each solve is measured against its own);
- for each solve: iterations, wall time, its objective J and its gap (J − J*)/J* to its
  polished optimum J*, overall R² and its difference from the polished optimum's, and
  the polish's iterations.

    python studies/tolerance.py --mesh 50 --cot-led 6 --json studies/results/tolerance.json
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
from benchmark_inner import cot_led_weights
from provenance import git_commit, header, write_summary
from records import table3_weights

from solver import guess as guesses
from solver.problem import ProblemConfig, get_problem, solve
from solver.solution import GaitSolution
from tuner.evaluation import NotAWalkError, evaluate
from tuner.normative import NormativeSet, load_normative

CRITERIA5 = ("cot", "muscle_activity", "head_stability", "impact", "knee_ligament")
#: The README's ``hand 0`` (the locked-lumbar search's best), normalised by the cot walk.
HAND0 = {
    "cot": 1.0,
    "muscle_activity": 0.162,
    "head_stability": 0.134,
    "impact": 1.086,
    "knee_ligament": 95.77,
}


def objective(solution: GaitSolution, weights: dict[str, float]) -> float:
    """Σ wᵢ Jᵢ of a solution under ``weights`` (regularisation excluded)."""
    return sum(w * solution.criteria[k] for k, w in weights.items())


def r2_of(solution: GaitSolution, normative: NormativeSet) -> float:
    try:
        return evaluate(solution.cycle, normative).r2_overall
    except NotAWalkError:
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--cot-led", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tolerances", default="1e-4,1e-6", help="IPOPT tol values")
    parser.add_argument("--polish", type=float, default=1e-8)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        tolerances = [float(v) for v in args.tolerances.split(",")]
    except ValueError:
        parser.error(f"--tolerances wants numbers separated by commas, got {args.tolerances!r}")
    if args.mesh < 2 or args.cot_led < 0 or not all(t > 0 for t in (*tolerances, args.polish)):
        parser.error("--mesh ≥ 2, --cot-led ≥ 0 and positive tolerances, please")
    commit = git_commit()
    normative = load_normative()
    speed = normative.speed_m_s or 1.26
    # Each solve stops where its own tolerance lets it: no polish.
    base = ProblemConfig(intervals=args.mesh, polish_tolerance=None)
    problems = {tol: get_problem(dataclasses.replace(base, tolerance=tol)) for tol in tolerances}
    polisher = get_problem(dataclasses.replace(base, tolerance=args.polish))
    first = problems[tolerances[0]]
    reference = guesses.from_reference(first, speed)

    def polished(start: GaitSolution, weights: dict[str, float]) -> GaitSolution:
        return solve(polisher, weights, guesses.from_solution(polisher, start), speed)

    cot = polished(solve(first, {"cot": 1.0}, reference, speed), {"cot": 1.0})
    scale = {k: cot.criteria[k] for k in CRITERIA5}
    vectors: dict[str, dict[str, float]] = {
        "table 3 / cot_walk": table3_weights(scale),
        "hand 0 / cot_walk": {k: w / scale[k] for k, w in HAND0.items()},
    }
    rng = np.random.default_rng([args.seed, 1])
    for i in range(args.cot_led):
        vectors[f"cot-led {i:2d}"] = cot_led_weights(rng, scale)

    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    previous: dict[float, GaitSolution] = {}
    for label, weights in vectors.items():
        cold = {tol: solve(p, weights, reference, speed) for tol, p in problems.items()}
        solves = [("cold", tol, s) for tol, s in cold.items()]
        for tol, p in problems.items():
            if tol in previous:
                start = guesses.from_solution(p, previous[tol])
                solves.append(("warm", tol, solve(p, weights, start, speed)))
            previous[tol] = cold[tol]
        for start_kind, tol, s in solves:
            best = polished(s, weights)
            j, j_star = objective(s, weights), objective(best, weights)
            r2 = r2_of(s, normative)
            row = {
                "vector": label,
                "start": start_kind,
                "tolerance": tol,
                "success": s.success,
                "iterations": s.iterations,
                "wall_time_s": s.wall_time_s,
                "objective": j,
                "objective_gap": (j - j_star) / j_star,
                "r2_overall": r2,
                "r2_minus_polished": r2 - r2_of(best, normative),
                "polish_iterations": best.iterations,
            }
            rows.append(row)
            print(
                f"{label:<20} {start_kind:<4} tol {tol:<7g} it {s.iterations:5d} "
                f"{s.wall_time_s:6.1f} s  J gap {100 * row['objective_gap']:+7.3f} %  R² "
                f"{r2:.4f} ({row['r2_minus_polished']:+.4f} vs polished, {best.iterations} it)",
                flush=True,
            )
    summary: dict[str, Any] = {}
    for start_kind in ("cold", "warm"):
        for tol in tolerances:
            sel = [r for r in rows if r["start"] == start_kind and r["tolerance"] == tol]
            if not sel:
                continue
            gaps = [r["objective_gap"] for r in sel]
            summary[f"{start_kind} {tol:g}"] = {
                "solves": len(sel),
                "converged": sum(r["success"] for r in sel),
                "median_iterations": statistics.median(r["iterations"] for r in sel),
                "median_s": statistics.median(r["wall_time_s"] for r in sel),
                "median_objective_gap": statistics.median(gaps),
                "max_objective_gap": max(gaps),
                "max_abs_r2_difference": max(abs(r["r2_minus_polished"]) for r in sel),
            }
            print(f"{start_kind} tol {tol:g}: {summary[f'{start_kind} {tol:g}']}")
    wall = time.perf_counter() - t0
    print(f"wall time {wall:.0f} s")
    if args.json is not None:
        write_summary(
            args.json,
            {
                **header(commit),
                "mesh": args.mesh,
                "speed_m_s": speed,
                "polish_tolerance": args.polish,
                "scales": scale,
                "vectors": vectors,
                "summary": summary,
                "solves": rows,
                "wall_time_s": wall,
            },
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
