"""A finished study's own warm starts, solved again in pairs: which first μ serves them?

Benchmarks draw their warm starts; a tuner makes its own, mostly near their sources.
This reads a finished study (its storage and artifacts) and, for each completed trial
that started warm from another trial's gait with its multipliers, solves the trial's
solver weights again from that same source, once with each first μ given, under the
study's warm budget (``warm_iterations``), as the trial did. Each first μ is an IPOPT
option over the defaults, so a variant's μ starts its polish too: the first attempts
compare, not the totals. Prints and records, per trial, the first attempt's iterations
and status by μ, and the paired summary: by μ, how many converged and the median and
mean of the first attempts' iterations; for each μ after the first, for how many starts
it took fewer, more or the same iterations as the first.

    python studies/warm_paired.py --storage sqlite:///out/gait2d.db --mu 1e-7,3e-7 \\
        --json studies/results/warm_paired_gait2d_epigraph.json
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
from inertia import mus
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.problem import get_problem, solve
from tuner import storage
from tuner.objective import budget_config, build_context


def paired_summary(rows: Sequence[dict[str, Any]], labels: Sequence[str]) -> dict[str, Any]:
    """By label: the starts that converged, and the median and mean first-attempt
    iterations; for each label after the first, the starts where it took fewer, more or
    the same iterations as the first label. ``rows``: one per start, each label's
    ``{"iterations": int, "success": bool}`` under the label."""
    out: dict[str, Any] = {"starts": len(rows)}
    for label in labels:
        its = [r[label]["iterations"] for r in rows]
        out[label] = {
            "converged": sum(1 for r in rows if r[label]["success"]),
            "median_iterations": statistics.median(its) if its else None,
            "mean_iterations": statistics.fmean(its) if its else None,
        }
    first = labels[0]
    for label in labels[1:]:
        diff = [r[label]["iterations"] - r[first]["iterations"] for r in rows]
        out[f"{label} against {first}"] = {
            "fewer": sum(1 for d in diff if d < 0),
            "more": sum(1 for d in diff if d > 0),
            "same": sum(1 for d in diff if d == 0),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--storage", required=True, help="the finished study's storage URL")
    parser.add_argument("--study", default=None, help="its name (default: the only study)")
    parser.add_argument("--mu", default="1e-7,3e-7", help="first μ of each variant")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    try:
        variants = mus(args.mu)
    except ValueError:
        parser.error(f"--mu: comma-separated first μ > 0, each once: {args.mu!r}")
    commit = git_commit()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        backend = storage.open_storage(args.storage, must_exist=True)
        study = storage.load_named_study(backend, args.storage, args.study)
    except ValueError as exc:
        parser.error(str(exc))
    definition = storage.stored_definition(study)
    context = build_context(definition, {k: 1.0 for k in definition.criteria})
    mean, weight = context.tracking_targets
    warm_config = budget_config(context, start="warm", wall_time_left_s=None)
    sources = {c.source_trial: c for c in storage.candidates(study, context.nlp)}
    labels = [f"mu_init {m:g}" for m in variants]
    rows: list[dict[str, Any]] = []
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    for trial in sorted(complete, key=lambda t: t.number):
        attrs = trial.user_attrs
        source = attrs.get("warm_start/source_trial")
        if source is None or not attrs.get("warm_start/multipliers", 1):
            continue
        candidate = sources.get(int(source))
        if candidate is None:
            continue
        weights = storage.prefixed(attrs, "solver_weight/")
        gait = storage.fetch_solution(study, candidate.artifact_id)
        row: dict[str, Any] = {
            "trial": trial.number,
            "source_trial": int(source),
            "stored_iterations": attrs.get("solver/iterations"),
            "weights": weights,
        }
        for label, mu in zip(labels, variants, strict=True):
            problem = get_problem(
                dataclasses.replace(warm_config, ipopt_options=(("mu_init", mu),))
            )
            s = solve(
                problem,
                weights,
                guesses.from_solution(problem, gait),
                context.speed_m_s,
                mean,
                weight,
            )
            first = s.attempts[0]
            row[label] = {
                "iterations": first.iterations,
                "status": first.status,
                # A warm start has no retry: the solve converged where its first attempt did.
                "success": s.success,
                "objective": s.objective,
            }
        rows.append(row)
        print(
            f"trial {trial.number:3d} from {int(source):3d}: "
            + ", ".join(f"{label} {row[label]['iterations']}" for label in labels),
            flush=True,
        )
    result = {
        **header(commit),
        "storage": args.storage,
        "study": study.study_name,
        "mesh": definition.mesh,
        "metabolic_model": definition.metabolic_model,
        "speed_m_s": context.speed_m_s,
        "warm_iterations": definition.budget.warm_iterations,
        "summary": paired_summary(rows, labels),
        "runs": rows,
    }
    print(result["summary"])
    if args.json:
        write_summary(Path(args.json), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
