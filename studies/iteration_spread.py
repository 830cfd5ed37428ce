"""How far one solve's iteration count is from its neighbours': cold starts perturbed.

Solves ``cot`` alone, then Veerkamp et al.'s (2021, J Biomech) Table 3 combination
(normalised by that ``cot`` walk), cold from the reference walk and again from copies of
it whose states and controls are each multiplied by 1 + ε ξ (ξ standard normal, one seed
per copy, the same seeds for both vectors; ε far below anything measured or meant;
entries that are exactly 0 stay 0), at one speed and mesh. Gives, per weight vector,
the iterations of the unperturbed start and the median, inclusive quartiles and range of
the perturbed ones (converged or not), how many converged, how many converged within
:data:`TARGET_ITERATIONS`, and the range of their objectives (the local optima
reached). A rule or an option is then judged by where it moves the distribution,
not by one solve (``--ipopt`` solves every start with IPOPT options over the defaults).
``--cot-led I`` adds ``studies/benchmark_inner.py``'s cot-led vector I (drawn as it
draws them, normalised by the same unperturbed ``cot`` walk).

    python studies/iteration_spread.py --starts 16 --eps 1e-6 \\
        --json studies/results/iteration_spread.json
    python studies/iteration_spread.py --starts 16 --ipopt mumps_pivtol=1e-4 --json FILE
    python studies/iteration_spread.py --starts 3 --cot-led 17 --json FILE
    python studies/iteration_spread.py --starts 16 --mesh 25 --scheme radau2 --json FILE
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from benchmark_inner import (
    add_metabolic_argument,
    add_scheme_argument,
    checked_speed_and_json,
    cot_led_draws,
    ipopt_options,
    refuse_bad_options,
)
from provenance import git_commit, header, write_summary
from records import table3_weights

from solver import guess as guesses
from solver.criteria import validate_weights
from solver.problem import Guess, ProblemConfig, get_problem, solve
from tuner.inner import targets
from tuner.normative import load_normative

#: Issue 10's target for ``cot`` alone and Table 3 at 50 intervals [iterations].
TARGET_ITERATIONS = 150


def perturbed(guess: Guess, eps: float, seed: int) -> Guess:
    """``guess`` with each state and control multiplied by 1 + ``eps`` ξ, ξ ~ N(0, 1)
    drawn from ``seed`` (bounds are applied by the solve, as for any guess)."""
    rng = np.random.default_rng(seed)
    return dataclasses.replace(
        guess,
        states=guess.states * (1.0 + eps * rng.standard_normal(guess.states.shape)),
        controls=guess.controls * (1.0 + eps * rng.standard_normal(guess.controls.shape)),
    )


def spread(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The perturbed starts' iterations (median, inclusive quartiles and range over all
    of them; how many converged within :data:`TARGET_ITERATIONS`), convergence and the
    converged ones' objectives, beside the unperturbed start."""
    base = next(r for r in runs if r["seed"] is None)
    others = [r for r in runs if r["seed"] is not None]
    iterations = sorted(r["iterations"] for r in others)
    quartiles = statistics.quantiles(iterations, n=4, method="inclusive")
    done = [r["objective"] for r in others if r["success"]]
    return {
        "unperturbed_iterations": base["iterations"],
        "unperturbed_success": base["success"],
        "starts": len(others),
        "converged": len(done),
        "median_iterations": statistics.median(iterations),
        "quartile_iterations": [quartiles[0], quartiles[2]],
        "min_iterations": iterations[0],
        "max_iterations": iterations[-1],
        "within_target": sum(r["success"] and r["iterations"] <= TARGET_ITERATIONS for r in others),
        "median_wall_time_s": statistics.median(r["wall_time_s"] for r in others),
        "objective_range": [min(done), max(done)] if done else None,
    }


def main(argv: list[str] | None = None) -> int:
    """Solve both vectors from every start and print (and with ``--json`` write) the
    spread; 1 where the unperturbed ``cot`` walk, which normalises Table 3, fails."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50, help="mesh intervals")
    add_scheme_argument(parser)
    parser.add_argument("--speed", type=float, default=1.2, help="imposed speed [m/s]")
    parser.add_argument("--starts", type=int, default=16, help="perturbed starts per vector")
    parser.add_argument("--eps", type=float, default=1e-6, help="relative size ε of a perturbation")
    parser.add_argument(
        "--ipopt",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an IPOPT option over the defaults for every solve (repeatable, each once)",
    )
    parser.add_argument(
        "--cot-led",
        type=int,
        action="append",
        default=[],
        metavar="I",
        help="also benchmark_inner.py's cot-led vector I (repeatable)",
    )
    parser.add_argument("--json", default=None, help="write the runs and the spread here")
    add_metabolic_argument(parser)
    parser.set_defaults(metabolic="bhargava2004_epigraph")
    args = parser.parse_args(argv)
    if args.starts < 2:
        parser.error(f"--starts: at least 2 perturbed starts, got {args.starts}")
    if not args.eps >= 0 or not np.isfinite(args.eps):
        parser.error(f"--eps: a finite ε ≥ 0, got {args.eps}")
    if any(i < 0 for i in args.cot_led) or len(set(args.cot_led)) < len(args.cot_led):
        parser.error(f"--cot-led: vector numbers ≥ 0, each once, got {args.cot_led}")
    if args.mesh < 2:
        parser.error(f"--mesh: at least 2 intervals, got {args.mesh}")
    speed = checked_speed_and_json(parser, args)
    try:
        ipopt = ipopt_options(args.ipopt)
    except ValueError as exc:
        parser.error(str(exc))
    commit = git_commit()
    problem = get_problem(
        ProblemConfig(
            intervals=args.mesh,
            scheme=args.scheme,
            metabolic_model=args.metabolic,
            ipopt_options=ipopt,
        )
    )
    refuse_bad_options(parser, problem, "--ipopt")
    target = targets(problem, load_normative())
    reference = guesses.from_reference(problem, speed)
    seeds: list[int | None] = [None, *range(args.starts)]
    runs: list[dict[str, Any]] = []
    vectors: dict[str, dict[str, float]] = {"cot alone": validate_weights({"cot": 1.0})}
    t0 = time.perf_counter()
    # Table 3 is normalised once, by the unperturbed cot walk (as benchmark_inner.py
    # does), so that all its starts solve one NLP.
    labels = ["cot alone", "table 3", *(f"cot-led {i}" for i in args.cot_led)]
    for label in labels:
        for seed in seeds:
            start = reference if seed is None else perturbed(reference, args.eps, seed)
            s = solve(problem, vectors[label], start, speed, *target)
            if label == "cot alone" and seed is None:
                if not s.success:
                    print(f"the unperturbed cot walk did not converge ({s.status})")
                    return 1
                vectors["table 3"] = table3_weights(s.criteria)
                draws = cot_led_draws(s.criteria, max(args.cot_led, default=-1) + 1)
                vectors.update({f"cot-led {i}": draws[i] for i in args.cot_led})
            runs.append(
                {
                    "vector": label,
                    "seed": seed,
                    "success": s.success,
                    "status": s.status,
                    "iterations": s.iterations,
                    "wall_time_s": s.wall_time_s,
                    "objective": s.objective,
                }
            )
            print(
                f"{label:>10} {'unperturbed' if seed is None else f'seed {seed:3d}':>11}: "
                f"{s.status}, {s.iterations} iterations, {s.wall_time_s:.1f} s, "
                f"objective {s.objective:.6g}  ({time.perf_counter() - t0:.0f} s so far)",
                flush=True,
            )
    summary = {
        **header(commit),
        "mesh": args.mesh,
        "scheme": args.scheme,
        "speed_m_s": speed,
        "metabolic_model": args.metabolic,
        "eps": args.eps,
        "ipopt_options": dict(ipopt),
        "target_iterations": TARGET_ITERATIONS,
        "vectors": {k: spread([r for r in runs if r["vector"] == k]) for k in vectors},
    }
    for label, row in summary["vectors"].items():
        print(
            f"{label}: unperturbed {row['unperturbed_iterations']}; perturbed median "
            f"{row['median_iterations']} (quartiles {row['quartile_iterations']}, range "
            f"{row['min_iterations']}–{row['max_iterations']}), {row['within_target']} of "
            f"{row['starts']} within {TARGET_ITERATIONS}, {row['converged']} converged"
        )
    if args.json:
        write_summary(Path(args.json), {**summary, "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
