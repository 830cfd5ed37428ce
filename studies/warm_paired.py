"""A finished study's own warm starts, solved again in pairs: which first μ serves them?

Benchmarks draw their warm starts; a tuner makes its own, mostly near their sources.
This reads a finished study of an epigraph ``cot`` (its storage and artifacts) and, for
each completed trial that started warm from another trial's gait with its multipliers,
solves the trial's solver weights again from that same source, once with each first μ
given, under the study's warm iteration budget (``warm_iterations``; no wall-time
limit). Other trials (cold, warm-started from a reference solve or without multipliers,
or from a trial that is no candidate) are skipped and counted. Each start records the
trial's own stored warm attempt beside the re-solves: at the project's default first μ
(``solver.solving.EPIGRAPH_MU_INIT``), when it is among those given, the first attempt
repeats it where the study ran under the same warm rule. Each first μ is an IPOPT option
over the study's (under the adaptive warm rule, the ceiling of μ: adaptive μ sets its
own start), so a variant's μ starts its polish too: the first attempts compare, not the
totals (both are recorded).
With ``--beside NAME=VALUE`` (repeatable) each start is solved again at each first μ
with those IPOPT options over the study's too (say ``mu_strategy=monotone``, the warm
start's barrier rule before adaptive μ), right after the same μ without them. With
``--gait`` each start is also solved from the source's gait without its multipliers,
as the tuner solves a ``gait`` start (the cold strategy and budget from that point);
its first attempt is a cold one, so the summary then compares the totals too (every
attempt, the polish included). ``--limit N`` reads and solves the first N starts only
(``skipped_trials`` then counts the trials before the last of them).
Prints and records, per start, each variant's first attempt (iterations, status, wall
time) and total; and the paired summary: by variant, how many starts converged; over the
starts that converged under every variant, the median and mean first attempt and its
median wall time and, for each variant after the first, for how many of them it took
fewer, more or the same iterations as the first.

    python studies/warm_paired.py --storage sqlite:///out/gait2d.db --mu 1e-7,3e-7 \\
        --json studies/results/warm_paired_gait2d_epigraph.json
    python studies/warm_paired.py --storage sqlite:///out/gait2d.db --mu 1e-7 \\
        --beside mu_strategy=monotone
    python studies/warm_paired.py --storage sqlite:///out/gait2d.db --mu 1e-7 --gait
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from benchmark_inner import checked_json, ipopt_options, without_multipliers
from inertia import mu_option
from optuna.artifacts.exceptions import ArtifactNotFound
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.metabolics import EPIGRAPH_MODELS
from solver.problem import BuiltProblem, get_problem, solve
from solver.solution import GaitSolution
from solver.solving import EPIGRAPH_MU_INIT, NonFiniteSolutionError
from tuner import storage
from tuner.objective import budget_config, build_context


def paired_summary(
    rows: Sequence[dict[str, Any]], labels: Sequence[str], total: bool = False
) -> dict[str, Any]:
    """The paired counts of :func:`main`'s starts.

    Parameters
    ----------
    rows : one per start, each label's ``{"iterations": int, "wall_time_s": float,
        "success": bool}`` (its first attempt's iterations and wall time [s]; whether it
        converged) under the label, and with ``total`` its ``total_iterations`` and
        ``total_wall_time_s`` (every attempt's).
    labels : the variants, the first the one the others are compared with.
    total : compare the totals instead of the first attempts.

    Returns
    -------
    ``starts``; by label, the starts that ``converged``; ``converged_by_all``, the starts
    that converged under every label; over those, by label, the median and mean first
    attempt and its median wall time [s]; and for each label after the first, for how
    many of those it took ``fewer``, ``more`` or the ``same`` iterations as the first
    label. A start that failed sooner would otherwise count as fewer.
    """
    its_key, time_key = (
        ("total_iterations", "total_wall_time_s") if total else ("iterations", "wall_time_s")
    )
    both = [r for r in rows if all(r[label]["success"] for label in labels)]
    out: dict[str, Any] = {"starts": len(rows), "converged_by_all": len(both)}
    for label in labels:
        its = [r[label][its_key] for r in both]
        out[label] = {
            "converged": sum(1 for r in rows if r[label]["success"]),
            "median_iterations": statistics.median(its) if its else None,
            "mean_iterations": statistics.fmean(its) if its else None,
            "median_wall_time_s": statistics.median(r[label][time_key] for r in both)
            if both
            else None,
        }
    first = labels[0]
    for label in labels[1:]:
        diff = [r[label][its_key] - r[first][its_key] for r in both]
        out[f"{label} against {first}"] = {
            "fewer": sum(1 for d in diff if d < 0),
            "more": sum(1 for d in diff if d > 0),
            "same": sum(1 for d in diff if d == 0),
        }
    return out


def solved_again(
    problem: BuiltProblem,
    weights: dict[str, float],
    gait: GaitSolution,
    speed_m_s: float,
    mean: np.ndarray,
    weight: np.ndarray,
    multipliers: bool = True,
) -> dict[str, Any]:
    """A warm start from ``gait`` (with its multipliers; without, a cold start from its
    point) solved again: its first attempt's iterations, status and wall time [s], its
    total iterations and wall time, whether it converged and its objective. A non-finite
    point is a failed start, as a trial records it; its iterations are then those of all
    its attempts and its wall times ``None`` (the error carries no others)."""
    start = guesses.from_solution(problem, gait)
    if not multipliers:
        start = without_multipliers(start)
    try:
        s = solve(problem, weights, start, speed_m_s, mean, weight)
    except NonFiniteSolutionError as exc:
        return {
            "iterations": exc.iterations,
            "status": exc.status,
            "wall_time_s": None,
            "total_iterations": exc.iterations,
            "total_wall_time_s": None,
            "success": False,
            "objective": None,
        }
    first = s.attempts[0]
    expected = "warm" if multipliers else "adaptive"
    if first.strategy != expected:
        raise RuntimeError(f"expected the {expected} first attempt, IPOPT ran {first.strategy!r}")
    return {
        "iterations": first.iterations,
        "status": first.status,
        "wall_time_s": first.wall_time_s,
        "total_iterations": s.iterations,
        "total_wall_time_s": s.wall_time_s,
        # A warm start has no retry: the solve converged where its first attempt did.
        "success": s.success,
        "objective": s.objective,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--storage", required=True, help="the finished study's storage URL")
    parser.add_argument("--study", default=None, help="its name (default: the only study)")
    parser.add_argument("--mu", default="1e-7,3e-7", help="first μ of each variant")
    parser.add_argument(
        "--beside",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="solve every start again at each first μ with this IPOPT option too "
        "(repeatable), e.g. mu_strategy=monotone",
    )
    parser.add_argument(
        "--gait",
        action="store_true",
        help="also solve every start from the source's gait without its multipliers "
        "(the tuner's gait start: the cold strategy and budget)",
    )
    parser.add_argument(
        "--limit",
        type=int,
        default=None,
        metavar="N",
        help="solve only the first N starts (by trial number; default all)",
    )
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.limit is not None and args.limit < 1:
        parser.error(f"--limit: at least 1 start, got {args.limit}")
    checked_json(parser, args)
    first_mus = mu_option(parser, args.mu)
    try:
        beside = ipopt_options(args.beside, "--beside")
    except ValueError as exc:
        parser.error(str(exc))
    if any(name == "mu_init" for name, _ in beside):
        parser.error("--beside: each option once, and the first μ through --mu, not mu_init")
    commit = git_commit()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        backend = storage.open_storage(args.storage, must_exist=True)
        study = storage.load_named_study(backend, args.storage, args.study)
        definition = storage.stored_definition(study)
    except ValueError as exc:
        parser.error(str(exc))
    # Elsewhere a warm start's μ is IPOPT's adaptive rule from 1e-4, not a first μ.
    if definition.metabolic_model not in EPIGRAPH_MODELS:
        parser.error(
            f"--storage: study {study.study_name!r} does not use an epigraph cot "
            f"(metabolic_model {definition.metabolic_model!r})"
        )
    context = build_context(definition, {k: 1.0 for k in definition.criteria})
    mean, weight = context.tracking_targets
    warm_config = budget_config(context, start="warm", wall_time_left_s=None)
    gait_problem = (
        get_problem(budget_config(context, start="gait", wall_time_left_s=None))
        if args.gait
        else None
    )
    sources = {c.source_trial: c for c in storage.candidates(study, context.nlp)}
    # Each first μ alone, then with the --beside options: the pairs run side by side.
    variants: dict[str, tuple[tuple[str, str | float | int], ...]] = {}
    for mu in first_mus:
        variants[f"mu_init {mu:g}"] = (("mu_init", mu),)
        if beside:
            named = " ".join(f"{k}={v}" for k, v in beside)
            variants[f"mu_init {mu:g}, {named}"] = (("mu_init", mu), *beside)
    labels = [*variants, *(["gait start"] if args.gait else [])]
    default_mu = EPIGRAPH_MU_INIT["warm"]
    default = f"mu_init {default_mu:g}" if default_mu in first_mus else None
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    starts, skipped = [], 0
    for trial in sorted(complete, key=lambda t: t.number):
        if len(starts) == args.limit:
            # Trials past the limit are neither read nor counted as skipped.
            break
        attrs = trial.user_attrs
        source = attrs.get("warm_start/source_trial")
        candidate = None if source is None else sources.get(int(source))
        if candidate is None or not attrs.get("warm_start/multipliers", 1):
            skipped += 1
            continue
        own = storage.artifact_id(trial.system_attrs, storage.SOLUTION_FILE)
        try:
            gait = storage.fetch_solution(study, candidate.artifact_id)
            # The trial's own warm attempt, where its stored solve began with it (not
            # where a failed warm start was solved again cold).
            attempts = () if own is None else storage.fetch_solution(study, own).attempts
        except (OSError, ValueError, ArtifactNotFound) as exc:
            parser.error(f"--storage: trial {trial.number}'s solutions cannot be read: {exc}")
        warm_attempt = (
            attempts[0].iterations if attempts and attempts[0].strategy == "warm" else None
        )
        starts.append((trial, int(source), gait, warm_attempt))
    rows: list[dict[str, Any]] = []
    for trial, source, gait, warm_attempt in starts:
        weights = storage.prefixed(trial.user_attrs, "solver_weight/")
        row: dict[str, Any] = {
            "trial": trial.number,
            "source_trial": source,
            "stored_iterations": trial.user_attrs.get("solver/iterations"),
            "stored_warm_attempt": warm_attempt,
            "weights": weights,
        }
        for label, extra in variants.items():
            options = (*warm_config.ipopt_options, *extra)
            problem = get_problem(dataclasses.replace(warm_config, ipopt_options=options))
            row[label] = solved_again(problem, weights, gait, context.speed_m_s, mean, weight)
        if gait_problem is not None:
            row["gait start"] = solved_again(
                gait_problem, weights, gait, context.speed_m_s, mean, weight, multipliers=False
            )
        rows.append(row)
        print(
            f"trial {trial.number:3d} from {source:3d}: "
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
        "skipped_trials": skipped,
        "limit": args.limit,
        "default_warm_mu_init": default_mu,
        "beside_options": dict(beside),
        # Whether the re-solves are the trials' own: at the default first μ (when it is
        # among the variants) the first attempts against the stored warm attempts.
        "default_mu_repeats_stored_warm_attempt": None
        if default is None
        else {
            "same": sum(1 for r in rows if r["stored_warm_attempt"] == r[default]["iterations"]),
            "of": sum(1 for r in rows if r["stored_warm_attempt"] is not None),
        },
        "summary": paired_summary(rows, labels),
        # A gait start's first attempt is a cold one: its totals compare.
        "summary_of_totals": paired_summary(rows, labels, total=True) if args.gait else None,
        "runs": rows,
    }
    print(result["summary"])
    if args.gait:
        print(result["summary_of_totals"])
    if args.json:
        write_summary(Path(args.json), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
