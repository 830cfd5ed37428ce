"""Warm starts of an epigraph ``cot`` where the tuner searches: from which first μ?

A study's warm start brings the multipliers of a solve that ended with its
complementarity below ``solver.solving.EPIGRAPH_COMPLEMENTARITY``, every slack as close
to its floor; the first μ of the new solve decides how far the
barrier first pushes them back. For the gait2d search's box
(``studies/realism_search_gait2d_epigraph.yaml``, at the normative set's speed), this
solves the study's reference walk cold, draws weight vectors log-uniformly from the
box, and warm-starts each from the reference walk as a trial of the study would (its
multipliers, the study's ``warm_iterations``, no retry) with each first μ given, and
once without the multipliers (a cold start from that gait). A variant's μ (an IPOPT
option over the defaults) is the warm attempt's ceiling (its rule is adaptive μ, which
sets μ itself) and starts the monotone polish of a converged start: compare the variants
by the starts that converge and the first attempt's iterations
(``first_attempt_iterations``), not by their totals.

    python studies/epigraph_warm.py --vectors 22 --mu 1e-5,1e-6,1e-7,1e-8,1e-9 \\
        --json studies/results/epigraph_warm.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from inertia import mu_option
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.problem import get_problem, solve
from solver.solving import EPIGRAPH_MU_INIT
from tuner.definition import DefinitionError, load_definition
from tuner.objective import budget_config, build_context
from tuner.space import solver_weights, weights_from_params
from tuner.worker import scales_from

DEFINITION = Path(__file__).with_name("realism_search_gait2d_epigraph.yaml")
NO_MULTIPLIERS = "no multipliers"


def summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    done = [r for r in runs if r["success"]]
    return {
        "converged": len(done),
        "of": len(runs),
        "median_iterations": statistics.median(r["iterations"] for r in runs),
        "median_iterations_converged": statistics.median(r["iterations"] for r in done)
        if done
        else None,
        "median_wall_time_s": statistics.median(r["wall_time_s"] for r in runs),
        "median_first_attempt_iterations": statistics.median(
            r["attempts"][0]["iterations"] for r in runs
        ),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--definition", default=str(DEFINITION))
    parser.add_argument("--vectors", type=int, default=22)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mu", default="1e-5,1e-6,1e-7,1e-8,1e-9", help="first μ of each variant")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    mus = mu_option(parser, args.mu)
    if args.vectors < 1:
        parser.error(f"--vectors: at least 1, got {args.vectors}")
    commit = git_commit()
    try:
        definition = load_definition(args.definition)
    except DefinitionError as exc:
        parser.error(f"--definition: {exc}")
    if definition.metabolic_model != "bhargava2004_epigraph":
        parser.error(f"--definition: {args.definition} does not use the epigraph cot")

    unscaled = build_context(definition, {k: 1.0 for k in definition.criteria})
    mean, weight = unscaled.tracking_targets
    cold = get_problem(budget_config(unscaled, start="reference", wall_time_left_s=None))
    t0 = time.perf_counter()
    reference = solve(
        cold,
        dict(definition.reference_weights),
        unscaled.cold_guess,
        unscaled.speed_m_s,
        mean,
        weight,
    )
    print(
        f"reference walk: {reference.status}, {reference.iterations} iterations, "
        f"{time.perf_counter() - t0:.1f} s",
        flush=True,
    )
    if not reference.success:
        print("the reference walk did not converge: nothing to warm-start from")
        return 1
    scales, _ = scales_from(definition, {"reference": reference.criteria})
    context = build_context(definition, scales)
    warm_config = budget_config(context, start="warm", wall_time_left_s=None)
    start = guesses.from_solution(cold, reference)
    variants: dict[str, tuple[Any, ...]] = {f"mu_init {m:g}": (("mu_init", m),) for m in mus}
    variants[NO_MULTIPLIERS] = ()

    rng = np.random.default_rng(args.seed)
    runs: list[dict[str, Any]] = []
    for i in range(args.vectors):
        params = {}
        for key in definition.searched:
            r = definition.range_of(key)
            lo, hi = (np.log(r.low), np.log(r.high)) if r.log else (r.low, r.high)
            value = rng.uniform(lo, hi)
            params[key] = float(np.exp(value) if r.log else value)
        normalised = weights_from_params(definition, params)
        weights = solver_weights(normalised, scales)
        for label, options in variants.items():
            problem = get_problem(dataclasses.replace(warm_config, ipopt_options=options))
            guess = (
                dataclasses.replace(start, lam_x=None, lam_g=None)
                if label == NO_MULTIPLIERS
                else start
            )
            s = solve(problem, weights, guess, context.speed_m_s, mean, weight)
            run = {
                "vector": i,
                "variant": label,
                "weights": normalised,
                "success": s.success,
                "status": s.status,
                "iterations": s.iterations,
                "wall_time_s": s.wall_time_s,
                "objective": s.objective,
                "attempts": [
                    {"strategy": a.strategy, "status": a.status, "iterations": a.iterations}
                    for a in s.attempts
                ],
            }
            runs.append(run)
            print(
                f"vector {i:2d} {label:>15}: {s.status}, {s.iterations} iterations, "
                f"{s.wall_time_s:.1f} s",
                flush=True,
            )
    result = {
        **header(commit),
        "definition": Path(args.definition).name,
        "mesh": definition.mesh,
        "speed_m_s": context.speed_m_s,
        "warm_iterations": definition.budget.warm_iterations,
        "default_warm_mu_init": EPIGRAPH_MU_INIT["warm"],
        "reference": {"iterations": reference.iterations, "wall_time_s": reference.wall_time_s},
        "variants": {
            label: summary([r for r in runs if r["variant"] == label]) for label in variants
        },
    }
    print(json.dumps(result, indent=1))
    if args.json:
        write_summary(Path(args.json), {**result, "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
