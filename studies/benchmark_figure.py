"""Benchmark of a trial's gait figure: the time to draw and save it as PNG and SVG.

Every tuner trial saves this figure (the dashboard previews the PNG, the REST service
serves the SVG), so its cost adds to every trial's solve. Solves one gait (``cot`` alone
at ``--mesh`` intervals, cold from the reference walk), scores it against the default
normative set, then draws :func:`tuner.figures.plot_evaluation` ``--repeats`` times into
a temporary folder and prints the median and each time [s], beside the solve's.

    python studies/benchmark_figure.py --mesh 25 --repeats 7 [--json FILE]

Compare peers (another commit, another machine) by running this script on each.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.problem import ProblemConfig, get_problem, solve
from tuner.figures import plot_evaluation
from tuner.metrics import evaluate
from tuner.normative import load_normative

SPEED = 1.2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=25)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", default=None, help="write the figures to this file")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    commit = git_commit()
    normative = load_normative()
    problem = get_problem(ProblemConfig(intervals=args.mesh))
    solution = solve(problem, {"cot": 1.0}, guesses.from_reference(problem, SPEED), SPEED)
    metrics = evaluate(solution.cycle, normative)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        png, svg = Path(tmp) / "gait.png", Path(tmp) / "gait.svg"
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            plot_evaluation(solution.cycle, normative, metrics, png, also=[svg])
            times.append(time.perf_counter() - t0)
    result = {
        **header(commit),
        "mesh": args.mesh,
        "solve": {
            "status": solution.status,
            "iterations": solution.iterations,
            "wall_time_s": solution.wall_time_s,
        },
        "figure_png_svg_s": {"median": statistics.median(times), "each": times},
    }
    print(json.dumps(result, indent=1))
    if args.json:
        write_summary(Path(args.json), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
