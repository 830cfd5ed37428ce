"""The bilevel search beside the stepwise protocol: the tuner searches the weights jointly.

Veerkamp et al. (2021, J Biomech, §4) wished for a bilevel optimisation of the weights
and could not afford one (about 14 hours per evaluation). This script runs it through the
tuner — its studies, worker processes and storage — on the criteria the stepwise
protocol (``studies/stepwise.py``) combined: ``cot`` fixed at 1, ``muscle_activity``,
``head_stability``, ``impact`` and ``knee_ligament`` searched (each normalised by its
value in the ``cot`` walk, the tuner's default), scored by overall R² against the same
normative set, at the same mesh.

One study per sampler and seed (TPE, CMA-ES — the paper's optimiser —, GP; ``--samplers``,
``--seeds``), each with one worker, for ``--trials`` trials. A seeded run with one worker
proposes the same first N points whatever its budget, so the best of a run's first N
trials *is* the result of a run of N: the stepwise budget N (its number of solves, read
from its ``summary.json``) and the full budget come from one run. ``--objective both``
adds a TPE study of R² and RMSE together and draws its Pareto front.

Writes to ``--out``: ``runs`` (each sampler and seed: best R² at N and at the full
budget, its weights), ``comparison`` (the stepwise result beside each sampler's best at
N and at the full budget, in the NLP's own weights), ``best_so_far.png``, ``pareto.png``
(with ``--objective both``) and ``summary.json``::

    python studies/bilevel.py --stepwise studies/results/stepwise/summary.json \\
        --out studies/results/bilevel
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState
from plots import finish
from provenance import header, start_run, write_summary
from records import study_of

from tuner import storage
from tuner.definition import MODELS, StudyDefinition, parse_definition
from tuner.normative import BUILTIN_SETS, CATEGORIES, DEFAULT_SET
from tuner.records import PENALTY, FailureClass
from tuner.report import write_table
from tuner.worker import STORAGE_ENV, make_sampler, worker_command

log = logging.getLogger("gaittune.bilevel")

CRITERIA = ("cot", "muscle_activity", "head_stability", "impact", "knee_ligament")
SAMPLERS = ("tpe", "cmaes", "gp")
SEEDS = (1, 2)
TRIALS = 200
#: Heartbeat of the worker processes [s] and the grace before a silent one's trial is
#: failed [s] (the tuner's defaults would do; a shorter grace frees a killed run sooner).
HEARTBEAT_S, GRACE_S = 10, 60


@dataclass(frozen=True)
class Run:
    """One study of the search: a sampler, a seed, an objective."""

    sampler: str
    seed: int
    objective: str = "r2"

    def name(self, prefix: str) -> str:
        return f"{prefix}-{self.sampler}-s{self.seed}" + (
            "-pareto" if self.objective == "both" else ""
        )


def run_definition(run: Run, args: argparse.Namespace) -> StudyDefinition:
    """The study of one run (validated as a study file would be)."""
    return parse_definition(
        {
            "name": run.name(args.prefix),
            "criteria": list(CRITERIA),
            "model": args.model,
            "normative": args.normative,
            "mesh": args.mesh,
            "sampler": run.sampler,
            "objective": run.objective,
            "seed": run.seed,
            "trials": args.trials,
        },
        source="bilevel",
    )


def run_studies(runs: Sequence[Run], args: argparse.Namespace) -> None:
    """Create (or resume) each run's study and work them, ``--parallel`` at a time, each
    with one worker process (which solves the study's reference walk first)."""
    pending: list[str] = []
    for run in runs:
        definition = run_definition(run, args)
        study = study_of(args.storage, definition, "bilevel")
        if storage.counts(study)[TrialState.COMPLETE] < definition.trials:
            pending.append(definition.name)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", STORAGE_ENV: args.storage}
    running: list[subprocess.Popen[bytes]] = []
    while pending or running:
        while pending and len(running) < args.parallel:
            name = pending.pop(0)
            log.info("study %s: starting its worker", name)
            running.append(subprocess.Popen(worker_command(name, 0, HEARTBEAT_S, GRACE_S), env=env))
        time.sleep(2)
        for p in [p for p in running if p.poll() is not None]:
            running.remove(p)
            if p.returncode != 0:
                raise RuntimeError(f"a worker ({' '.join(map(str, p.args))}) exited {p.returncode}")


def run_wall_s(trials: Sequence[FrozenTrial]) -> float:
    """Seconds from the first trial's start to the last trial's completion."""
    starts = [t.datetime_start for t in trials if t.datetime_start is not None]
    ends = [t.datetime_complete for t in trials if t.datetime_complete is not None]
    return (max(ends) - min(starts)).total_seconds() if starts and ends else 0.0


def best_so_far(trials: Sequence[FrozenTrial]) -> list[float]:
    """Best overall R² after each trial, in trial order (penalised trials count as the
    penalty: they spent a solve)."""
    best, out = -math.inf, []
    for t in sorted(trials, key=lambda t: t.number):
        walks = t.user_attrs.get("failure_class") == FailureClass.WALKS.value
        value = float(t.values[0]) if walks and t.values else PENALTY["r2"]
        best = max(best, value)
        out.append(best)
    return out


def best_within(trials: Sequence[FrozenTrial], n: int) -> FrozenTrial | None:
    """The best walk among the first ``n`` trials."""
    first = sorted(trials, key=lambda t: t.number)[:n]
    walks = [t for t in first if t.user_attrs.get("failure_class") == FailureClass.WALKS.value]
    return max(walks, key=lambda t: float(t.values[0])) if walks else None


def agreement_row(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """Overall and per-category agreement from a trial's (or a summary's) attributes."""
    row: dict[str, Any] = {
        "R² overall": attrs.get("r2/overall", math.nan),
        "RMSE overall [SD]": attrs.get("rmse_sd/overall", math.nan),
    }
    row |= {f"R² {c}": attrs.get(f"r2/{c}", math.nan) for c in CATEGORIES}
    return row


def solver_weights_text(weights: Mapping[str, float]) -> str:
    """The NLP's weights, comparable between the stepwise and the bilevel results."""
    return " ".join(f"{k}={weights[k]:.4g}" for k in CRITERIA if weights.get(k))


def stepwise_weights(summary: Mapping[str, Any]) -> dict[str, float]:
    """The NLP's weights of the stepwise protocol's final cost function (its normalised
    weights over their normalising values)."""
    scales = {k: v["value"] for k, v in summary["normalising_values"].items()}
    return {k: w / scales[k] for k, w in summary["final"]["normalised_weights"].items()}


def stepwise_row(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The stepwise protocol's final result as a comparison row."""
    final = summary["final"]
    weights = stepwise_weights(summary)
    attrs = {"r2/overall": final["R² overall"], "rmse_sd/overall": final["RMSE overall [SD]"]}
    attrs |= {f"r2/{c}": final.get(f"R² {c}", math.nan) for c in CATEGORIES}
    return {
        "search": f"stepwise (Veerkamp et al. 2021), select {summary.get('select', 'rank')}",
        "solves": summary["solves"] - 1,  # the tracking ceiling is not part of the search
        **agreement_row(attrs),
        "NLP weights": solver_weights_text(weights),
    }


def trial_row(label: str, n: int, trial: FrozenTrial | None) -> dict[str, Any]:
    if trial is None:
        return {"search": label, "solves": n, "R² overall": math.nan}
    return {
        "search": label,
        "solves": n,
        "trial": trial.number,
        **agreement_row(trial.user_attrs),
        "NLP weights": solver_weights_text(storage.prefixed(trial.user_attrs, "solver_weight/")),
    }


def plot_best_so_far(
    curves: Mapping[Run, Sequence[float]], budget: int, stepwise_r2: Sequence[float], path: Path
) -> Path:
    """Best-so-far overall R² of every run, the stepwise budget and result marked."""
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    colours = dict(zip(SAMPLERS, ("C0", "C1", "C2"), strict=True))
    for run, curve in curves.items():
        ax.plot(
            np.arange(1, len(curve) + 1),
            curve,
            color=colours.get(run.sampler, "k"),
            ls=("-", "--", ":")[(run.seed - 1) % 3],
            label=f"{run.sampler} seed {run.seed}",
        )
    ax.axvline(budget, color="grey", lw=1)
    ax.annotate("stepwise budget", (budget, ax.get_ylim()[0]), rotation=90, va="bottom", fontsize=8)
    for r2, ls in zip(stepwise_r2, ("-.", ":", "--"), strict=False):
        ax.axhline(r2, color="k", lw=1.5, ls=ls, label=f"stepwise result ({r2:.3f})")
    return finish(fig, ax, path, "trials (inner solves)", "best overall R² so far")


def plot_pareto(study: optuna.Study, stepwise: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """R² against RMSE of every walk of a two-objective study, its front joined."""
    walks = storage.ranked_walks(study)
    front = storage.best_walks(study)
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    ax.scatter(
        [t.values[1] for t in walks], [t.values[0] for t in walks], s=12, c="0.6", label="walks"
    )
    pts = sorted((t.values[1], t.values[0]) for t in front)
    ax.plot(*zip(*pts, strict=True), "C3-o", ms=4, label="Pareto front")
    for row, marker in zip(stepwise, ("k*", "kP", "kX"), strict=False):
        ax.plot(row["RMSE overall [SD]"], row["R² overall"], marker, ms=11, label=row["search"])
    return finish(fig, ax, path, "overall RMSE [SD]", "overall R²")


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--stepwise",
        type=Path,
        action="append",
        default=[],
        help="a stepwise protocol's summary.json (repeatable; the first sets the budget)",
    )
    parser.add_argument("--out", type=Path, default=Path("out/bilevel"))
    parser.add_argument("--storage", help="Optuna storage URL (default: OUT/bilevel.db)")
    parser.add_argument("--prefix", help="study names' prefix (default: from the set and mesh)")
    parser.add_argument("--samplers", default=",".join(SAMPLERS))
    parser.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    parser.add_argument("--trials", type=int, default=TRIALS, help="each run's budget")
    parser.add_argument("--budget", type=int, help="the small budget (default: stepwise's)")
    parser.add_argument("--objective", choices=("r2", "both"), default="r2")
    parser.add_argument("--mesh", type=int, help="intervals (default: stepwise's, else 50)")
    parser.add_argument("--normative", choices=BUILTIN_SETS, help="default: stepwise's")
    parser.add_argument("--model", choices=MODELS, help="default: stepwise's")
    parser.add_argument("--parallel", type=int, default=1, help="studies worked at once")
    parser.add_argument("--no-run", action="store_true", help="report on the stored runs only")
    args = parser.parse_args(argv)
    args.summaries = []
    for path in args.stepwise:
        try:
            summary = json.loads(path.read_text())
            stepwise_row(summary)
        except (OSError, ValueError, KeyError) as exc:
            parser.error(f"--stepwise {path}: not a stepwise summary ({exc})")
        args.summaries.append(summary)
    given = args.summaries[0] if args.summaries else {}
    args.mesh = args.mesh or given.get("mesh", 50)
    args.normative = args.normative or given.get("normative", DEFAULT_SET)
    args.model = args.model or given.get("model", "gait2d")
    if args.budget is None:
        if not args.summaries:
            parser.error("--budget: needed without --stepwise")
        args.budget = int(given["solves"]) - 1
    args.samplers = tuple(s for s in args.samplers.split(",") if s)
    unknown = sorted(set(args.samplers) - {*SAMPLERS, "random"})
    if unknown or not args.samplers:
        parser.error(f"--samplers: unknown {unknown}; choose from {', '.join(SAMPLERS)}, random")
    try:
        args.seeds = tuple(int(s) for s in args.seeds.split(","))
    except ValueError:
        parser.error(f"--seeds {args.seeds!r}: needs integers separated by commas")
    if not 1 <= args.budget <= args.trials or args.parallel < 1:
        parser.error("needs 1 ≤ --budget ≤ --trials and --parallel ≥ 1")
    if args.prefix is None:
        args.prefix = f"bilevel-{args.model}-{args.normative}-m{args.mesh}"
    for sampler in args.samplers:
        try:
            # A sampler that cannot run here (gp without PyTorch) fails before any solve.
            make_sampler(run_definition(Run(sampler, args.seeds[0]), args), None)
        except ValueError as exc:
            parser.error(str(exc))
    if args.storage is None:
        args.storage = f"sqlite:///{(args.out / 'bilevel.db').resolve()}"
    return args


def report(runs: Sequence[Run], args: argparse.Namespace, wall_s: float) -> dict[str, Any]:
    """The tables, figures and summary of the stored runs."""
    out = args.out
    try:
        backend = storage.open_storage(args.storage, must_exist=True)
    except ValueError as exc:
        raise SystemExit(f"bilevel: {exc}") from None
    stepwise_rows = [stepwise_row(s) for s in args.summaries]
    curves: dict[Run, list[float]] = {}
    best: dict[str, dict[str, Any]] = {}
    run_rows, comparison = [], list(stepwise_rows)
    pareto = None
    for run in runs:
        try:
            study = optuna.load_study(study_name=run.name(args.prefix), storage=backend)
        except KeyError:
            # A report (--no-run) over the runs that exist: say which are missing.
            log.warning("no study %s in %s: left out", run.name(args.prefix), args.storage)
            continue
        trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if run.objective == "both":
            pareto = study
            continue
        curves[run] = best_so_far(trials)
        small, full = best_within(trials, args.budget), best_within(trials, len(trials))
        label = f"{run.sampler} seed {run.seed}"
        run_rows.append(
            {
                "sampler": run.sampler,
                "seed": run.seed,
                "trials": len(trials),
                f"best R² at {args.budget}": small.values[0] if small else math.nan,
                f"best R² at {len(trials)}": full.values[0] if full else math.nan,
                "walks": sum(
                    t.user_attrs.get("failure_class") == FailureClass.WALKS.value for t in trials
                ),
                "solve time [min]": sum(t.user_attrs.get("solver/wall_time_s", 0) for t in trials)
                / 60,
                # From the first trial's start to the last one's end, whichever invocation
                # ran them (a report alone solves nothing).
                "wall time [min]": run_wall_s(trials) / 60,
            }
        )
        comparison += [
            trial_row(f"{label}, first {args.budget}", args.budget, small),
            trial_row(f"{label}, all {len(trials)}", len(trials), full),
        ]
        for key, trial in ((f"{label}, first {args.budget}", small), (label, full)):
            if trial is not None:
                best[key] = {
                    "trial": trial.number,
                    "r2": trial.values[0],
                    "solver_weights": storage.prefixed(trial.user_attrs, "solver_weight/"),
                }
    write_table(out / "runs", run_rows, "Each sampler and seed: best overall R²")
    write_table(out / "comparison", comparison, "Stepwise against the bilevel search")
    written = [
        plot_best_so_far(
            curves, args.budget, [r["R² overall"] for r in stepwise_rows], out / "best_so_far.png"
        )
    ]
    if pareto is not None:
        written.append(plot_pareto(pareto, stepwise_rows, out / "pareto.png"))
    summary = {
        **header(args.commit),
        "storage": storage.shown(args.storage),
        "mesh": args.mesh,
        "model": args.model,
        "normative": args.normative,
        "budget": args.budget,
        "trials": args.trials,
        "wall_time_s_this_invocation": wall_s,
        "runs": run_rows,
        "comparison": comparison,
        "best": best,
        "best_so_far": {f"{r.sampler} seed {r.seed}": c for r, c in curves.items()},
        "pareto_front": (
            [
                {"trial": t.number, "r2": t.values[0], "rmse_sd": t.values[1]}
                for t in storage.best_walks(pareto)
            ]
            if pareto is not None
            else None
        ),
    }
    write_summary(out / "summary.json", summary)
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    args.commit = start_run()
    args.out.mkdir(parents=True, exist_ok=True)
    runs = [Run(s, seed) for s in args.samplers for seed in args.seeds]
    if args.objective == "both":
        runs.append(Run("tpe", args.seeds[0], "both"))
    t0 = time.perf_counter()
    if not args.no_run:
        run_studies(runs, args)
    summary = report(runs, args, time.perf_counter() - t0)
    for row in summary["comparison"]:
        print(f"{row['search']}: R² {row['R² overall']:.3f} ({row.get('NLP weights', '')})")
    for row in summary["runs"]:
        print(f"{row['sampler']} seed {row['seed']}: {row['wall time [min]']:.1f} min wall")
    minutes = summary["wall_time_s_this_invocation"] / 60
    print(f"this invocation {minutes:.1f} min; tables in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
