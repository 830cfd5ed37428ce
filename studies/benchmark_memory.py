"""Memory of the inner solver: peak RSS of one process solving many weight vectors.

    python studies/benchmark_memory.py --mesh 100 --solves 100

Prints the resident set size after the build and after every tenth solve; a flat series
after the first solves means no growth (each solve reuses the built problem and solver).
"""

from __future__ import annotations

import argparse
import resource
import sys

import numpy as np

from solver import guess as guesses
from solver.problem import ProblemConfig, get_problem, solve


def rss_mib() -> float:
    """Current resident set size [MiB] (Linux /proc), and peak via getrusage."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=100)
    parser.add_argument("--solves", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    problem = get_problem(ProblemConfig(intervals=args.mesh))
    start = guesses.from_reference(problem, 1.2)
    print(f"built: RSS {rss_mib():.0f} MiB", flush=True)
    rng = np.random.default_rng(args.seed)
    previous = None
    converged = 0
    for i in range(args.solves):
        w = {"muscle_activity": 1.0, "head_stability": float(10 ** rng.uniform(-3, -1))}
        guess = guesses.from_solution(problem, previous) if previous is not None else start
        sol = solve(problem, w, guess, 1.2)
        converged += sol.success
        previous = sol if sol.success else previous
        if i == 0 or (i + 1) % 10 == 0:
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            rss = rss_mib()
            line = f"solve {i + 1:4d}: RSS {rss:.0f} MiB, peak {peak:.0f} MiB, ok {converged}"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
