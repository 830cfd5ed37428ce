"""Does a cold cot-led solve at 50 intervals converge faster from a coarser mesh's optimum?

For seeded ``cot``-led weight vectors (as :mod:`benchmark_inner` draws them, normalised
by the ``cot``-alone walk), solves each cold from the reference walk at ``--mesh``
intervals, then at ``--coarse`` intervals and again at ``--mesh`` from that coarse
optimum resampled (no multipliers: another NLP). Prints, per vector, the iterations and
seconds of each solve; a start nearer the optimum would show as fewer fine iterations.

    python studies/mesh_sequence.py --mesh 50 --coarse 25 --cot-led 4 [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np
from benchmark_inner import SPEED, cot_led_weights
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.problem import ProblemConfig, get_problem, solve
from solver.solution import GaitSolution
from tuner.inner import targets
from tuner.normative import load_normative


def record(s: GaitSolution) -> dict[str, Any]:
    return {
        "status": s.status,
        "iterations": s.iterations,
        "wall_time_s": s.wall_time_s,
        "cot": s.criteria["cot"],
        "walk": s.is_walk(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--coarse", type=int, default=25)
    parser.add_argument("--cot-led", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if not 0 < args.coarse < args.mesh:
        parser.error("--coarse must be positive and smaller than --mesh")
    commit = git_commit()
    normative = load_normative()
    fine = get_problem(ProblemConfig(intervals=args.mesh))
    coarse = get_problem(ProblemConfig(intervals=args.coarse))
    fine_targets, coarse_targets = targets(fine, normative), targets(coarse, normative)
    alone = solve(fine, {"cot": 1.0}, guesses.from_reference(fine, SPEED), SPEED, *fine_targets)
    cot_walk = alone.criteria
    rng = np.random.default_rng([args.seed, 1])
    rows = []
    for i in range(args.cot_led):
        w = cot_led_weights(rng, cot_walk)
        cold = solve(fine, w, guesses.from_reference(fine, SPEED), SPEED, *fine_targets)
        first = solve(coarse, w, guesses.from_reference(coarse, SPEED), SPEED, *coarse_targets)
        then = solve(fine, w, guesses.from_solution(fine, first), SPEED, *fine_targets)
        rows.append({"cold": record(cold), "coarse": record(first), "from_coarse": record(then)})
        print(
            f"cot-led {i}: cold {cold.iterations} it {cold.wall_time_s:.1f} s; coarse "
            f"{first.iterations} it {first.wall_time_s:.1f} s, then {then.iterations} it "
            f"{then.wall_time_s:.1f} s",
            flush=True,
        )
    result = {
        **header(commit),
        "mesh": args.mesh,
        "coarse": args.coarse,
        "median_iterations": {
            k: statistics.median(r[k]["iterations"] for r in rows) for k in rows[0]
        }
        if rows
        else {},
        "vectors": rows,
    }
    print(json.dumps(result["median_iterations"], indent=1))
    if args.json:
        write_summary(Path(args.json), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
