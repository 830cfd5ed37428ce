"""Do the epigraph ``cot`` and OpenSim's smoothed one find the same optimum?

For ``cot`` alone and Veerkamp et al.'s Table 3 combination (normalised by the smoothed
model's cot walk, so that both formulations solve the same weights), solves each NLP
cold from the reference walk, then each from the other's solution (resampled, without
multipliers: a cold start from that gait). Every gait is scored by the smoothed model's
objective (its reported criteria under the weights, :func:`solver.guess.objective_under`),
so that the numbers compare one trajectory with another, whatever NLP found it.

    python studies/epigraph_optimum.py --mesh 50 --json studies/results/epigraph_optimum.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from benchmark_inner import SPEED
from provenance import git_commit, header, write_summary
from records import table3_weights

from solver import guess as guesses
from solver.problem import BuiltProblem, ProblemConfig, get_problem, solve
from solver.solution import GaitSolution
from tuner.inner import targets
from tuner.normative import load_normative

MODELS = {"smoothed": "bhargava2004", "epigraph": "bhargava2004_epigraph"}


def row(s: GaitSolution, weights: dict[str, float]) -> dict[str, Any]:
    return {
        "success": s.success,
        "iterations": s.iterations,
        "wall_time_s": s.wall_time_s,
        "objective_reported": s.objective,
        "objective_smoothed": guesses.objective_under(
            s.criteria, s.regularisation, s.weights, weights
        ),
        "cot": s.criteria["cot"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    normative = load_normative()
    problems: dict[str, BuiltProblem] = {
        k: get_problem(ProblemConfig(intervals=args.mesh, metabolic_model=m))
        for k, m in MODELS.items()
    }
    mean, weight = targets(problems["smoothed"], normative)
    result: dict[str, Any] = {**header(git_commit()), "mesh": args.mesh}

    def cold(name: str, w: dict[str, float]) -> GaitSolution:
        p = problems[name]
        return solve(p, w, guesses.from_reference(p, SPEED), SPEED, mean, weight)

    base_cot = cold("smoothed", {"cot": 1.0})
    walk = base_cot.criteria
    table3 = table3_weights(walk)
    for label, w in (("cot", {"cot": 1.0}), ("table3", table3)):
        found = {"smoothed": base_cot} if label == "cot" else {}
        for name in MODELS:
            if name not in found:
                found[name] = cold(name, w)
        entry: dict[str, Any] = {"weights": w}
        for name, s in found.items():
            entry[f"{name}_cold"] = row(s, w)
        for name, other in (("smoothed", "epigraph"), ("epigraph", "smoothed")):
            p = problems[name]
            start = guesses.from_solution(p, found[other])
            s = solve(p, w, start, SPEED, mean, weight)
            entry[f"{name}_from_{other}"] = row(s, w)
        result[label] = entry
        print(label, json.dumps(entry, indent=1), flush=True)
    if args.json:
        write_summary(Path(args.json), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
