"""How many KKT factorisations an iteration costs, and where a solve's time goes.

IPOPT (Wächter & Biegler 2006, Math Program) factorises the KKT matrix once per trial of
its Hessian perturbation δ_w: first with δ_w = 0, then, while the inertia is wrong, with
δ_w growing from its last value. This script solves each criterion that the tuner's
``cot``-led region is made of — ``cot`` alone, ``muscle_activity`` alone, ``tracking``
alone and Veerkamp et al.'s (2021, J Biomech) Table 3 combination normalised by the
``cot`` walk — cold from the reference walk, without the polish, with IPOPT writing its
detailed log to a file, and reads from that log the trial factorisations of every
iteration, how many iterations needed δ_w > 0, and IPOPT's timing statistics (function
evaluations, the linear solver's factorisations and back-solves, the rest).

If ``tracking`` (a least-squares objective) needs the perturbation as often as ``cot``,
the indefinite curvature comes from the constraints (the skeleton, the muscles, the
contact), not from ``cot``'s metabolic model or its per-distance normalisation.

    python studies/inertia.py --mesh 50 --metabolic bhargava2004_epigraph \\
        --json studies/results/inertia.json
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from benchmark_inner import TABLE3, TABLE3_KNEE_LIGAMENT
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.metabolics import METABOLIC_MODELS
from solver.problem import ProblemConfig, get_problem, solve
from tuner.inner import targets
from tuner.normative import load_normative

#: An iteration line of IPOPT's log: its number (``r`` in the restoration phase), then
#: objective, inf_pr, inf_du, lg(μ), ‖d‖, lg(δ_w) (``-`` for none), α_du, α_pr, ls, and
#: at the detailed print levels the line search's codes.
ITERATION = re.compile(
    r"^\s*(\d+)(r?)\s+\S+\s+\S+\s+\S+\s+\S+\s+\S+\s+(\S+)\s+\S+\s+\S+\s+\d+(\s.*)?$"
)
FACTORISATIONS = re.compile(r"Number of trial factorizations performed:\s*(\d+)")
#: IPOPT's timing statistics [s of CPU] kept, by the name it prints.
TIMINGS = {
    "total": "OverallAlgorithm",
    "function_evaluations": "Function Evaluations",
    "linear_system_solves": "StdAugSystemSolverMultiSolve",
    "back_solves": "LinearSystemBackSolve",
}


def read_log(text: str) -> dict[str, Any]:
    """Per-iteration figures from an IPOPT log written at ``file_print_level`` 6 with
    ``print_timing_statistics``.

    Returns
    -------
    ``iterations`` (IPOPT's, restoration included), ``perturbed`` (those with
    δ_w > 0), ``factorisations`` (trial factorisations in all), ``histogram`` (iterations
    by their count of trial factorisations) and ``timings_s`` (:data:`TIMINGS`, CPU s).

    Raises
    ------
    ValueError
        A log without iteration lines or factorisation counts (not written at level 6).
    """
    lines = [m for m in map(ITERATION.match, text.splitlines()) if m]
    counts = [int(c) for c in FACTORISATIONS.findall(text)]
    if not lines or not counts:
        raise ValueError("the IPOPT log has no iteration lines or factorisation counts")
    timings = {}
    for key, name in TIMINGS.items():
        found = re.search(rf"^\s*{re.escape(name)}\.*:\s*([0-9.]+)", text, re.MULTILINE)
        if found:
            timings[key] = float(found.group(1))
    return {
        # Line 0 is the starting point.
        "iterations": len(lines) - 1,
        "perturbed": sum(m.group(3) != "-" for m in lines),
        "factorisations": sum(counts),
        "histogram": dict(sorted(Counter(counts).items())),
        "timings_s": timings,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--speed", type=float, default=1.26, help="imposed speed [m/s]")
    parser.add_argument(
        "--metabolic",
        default=ProblemConfig().metabolic_model,
        choices=sorted(METABOLIC_MODELS),
        help="cot's metabolic model (default: %(default)s)",
    )
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    commit = git_commit()
    normative = load_normative()
    rows: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:

        def solve_logged(label: str, weights: dict[str, float]) -> dict[str, float]:
            log = Path(tmp) / f"{len(rows)}.txt"
            problem = get_problem(
                ProblemConfig(
                    intervals=args.mesh,
                    metabolic_model=args.metabolic,
                    polish_tolerance=None,
                    retry=False,
                    ipopt_options=(
                        ("output_file", str(log)),
                        ("file_print_level", 6),
                        ("print_timing_statistics", "yes"),
                    ),
                )
            )
            mean, weight = targets(problem, normative)
            guess = guesses.from_reference(problem, args.speed)
            t0 = time.perf_counter()
            s = solve(problem, weights, guess, args.speed, mean, weight)
            row = {
                "weights": weights,
                "status": s.status,
                "success": s.success,
                "objective": s.objective,
                "wall_time_s": time.perf_counter() - t0,
                **read_log(log.read_text()),
            }
            row["factorisations_per_iteration"] = row["factorisations"] / row["iterations"]
            rows[label] = row
            t = row["timings_s"]
            print(
                f"{label:<20} {s.status:<18} it {row['iterations']:4d}  δ_w>0 in "
                f"{row['perturbed']:4d}  factorisations {row['factorisations']:4d} "
                f"({row['factorisations_per_iteration']:.2f}/it) {row['histogram']}  "
                f"CPU s: total {t.get('total', float('nan')):.1f}, functions "
                f"{t.get('function_evaluations', float('nan')):.1f}, linear solves "
                f"{t.get('linear_system_solves', float('nan')):.1f}",
                flush=True,
            )
            return dict(s.criteria)

        cot_walk = solve_logged("cot", {"cot": 1.0})
        for key in ("muscle_activity", "tracking"):
            solve_logged(key, {key: 1.0})
        table3 = {k: w / cot_walk[k] for k, w in TABLE3.items()}
        solve_logged("table 3 / cot_walk", {**table3, "knee_ligament": TABLE3_KNEE_LIGAMENT})

    summary = {
        **header(commit),
        "mesh": args.mesh,
        "speed_m_s": args.speed,
        "metabolic_model": args.metabolic,
        "solves": rows,
    }
    if args.json:
        write_summary(args.json, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
