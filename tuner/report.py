"""What a study found, as files, and the dashboard on the same storage.

``gaittune report`` writes: ``summary.json`` (the definition, trials by class, the best
weights, the normalising values), ``best_metrics.csv`` / ``.md`` (the best gait's
agreement per variable, category and overall), ``best_gait.png`` (the best gait over the
normative mean ± SD), ``history.png`` (the optimisation history, or the Pareto front of
a two-objective study), ``importances.json`` / ``.png`` (Optuna's parameter importances),
``resolve.csv`` (the best weight vectors solved again from fixed starts) and
``trials.csv`` (every trial). Everything is drawn from the storage and its artifacts;
only the re-solves solve.

A trial's value depends on where its solve started, not only on its weights (two local
optima of one weight vector can score differently). ``resolve.csv`` shows
that spread: each of the best few weight vectors solved cold from the reference walk and
warm from the study's best solution, so that a user knows what "these weights" give. Each
row carries the re-solve's objective beside the stored trial's (Σ wᵢJᵢ plus the
regularisation, in the NLP's weights): of two optima of the same weights, the one with
the lower objective is the better prediction of that cost function.
"""

from __future__ import annotations

import csv
import json
import math
import warnings
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from solver.guess import objective_under
from tuner import storage
from tuner.evaluation import format_report, plot_evaluation
from tuner.objective import StudyContext, WarmStart, build_context, run_trial

RESOLVE_STARTS = ("cold", "warm from the best")


def load_study(url: str, name: str | None) -> optuna.Study:
    """The study ``name`` of a storage (the only one when ``name`` is None)."""
    return storage.load_named_study(storage.open_storage(url, must_exist=True), url, name)


def weights_of(trial: FrozenTrial) -> dict[str, float]:
    return storage.prefixed(trial.user_attrs, "weight/")


def _context(study: optuna.Study) -> StudyContext:
    definition = storage.stored_definition(study)
    scales = study.user_attrs.get(storage.SCALES_ATTR)
    if scales is None:
        raise ValueError(
            f"study {study.study_name!r} has no normalising values yet (no worker ran)"
        )
    return build_context(definition, {k: float(v) for k, v in scales.items()})


def stored_objective(trial: FrozenTrial) -> float:
    """The NLP objective of a stored trial's solution, Σ wᵢJᵢ + regularisation, from its
    solver weights, criteria and regularisation (:func:`solver.guess.objective_under`)."""
    weights = storage.prefixed(trial.user_attrs, "solver_weight/")
    criteria = storage.prefixed(trial.user_attrs, "criterion/")
    regularisation = float(trial.user_attrs["regularisation"])
    return objective_under(criteria, regularisation, weights, weights)


def resolve_rows(
    best: list[FrozenTrial], start: WarmStart | None, context: StudyContext, n: int
) -> list[dict[str, Any]]:
    """The first ``n`` of the ranked walks ``best`` solved cold and warm from ``start``
    (the best trial's gait), with each re-solve's objective and the stored one's."""
    rows = []
    for t in best[:n]:
        stored = stored_objective(t)
        for label in RESOLVE_STARTS:
            outcome = run_trial(context, weights_of(t), start if label != "cold" else None)
            m = outcome.metrics
            rows.append(
                {
                    "trial": t.number,
                    "start": label,
                    "stored_r2": float(t.user_attrs["r2/overall"]),
                    "class": outcome.failure.name,
                    "r2_overall": m.r2_overall if m else math.nan,
                    "rmse_sd_overall": m.rmse_sd_overall if m else math.nan,
                    "stored_objective": stored,
                    "objective": outcome.solution.objective if outcome.solution else math.nan,
                    "iterations": outcome.iterations,
                    # Whether the start's multipliers served, and whether the epigraph's
                    # smoothed counterpart solved it (its objective is that NLP's).
                    "multipliers": int(outcome.warm_multipliers),
                    "fallback": int(outcome.fallback_used),
                    **{f"weight/{k}": w for k, w in outcome.weights.items()},
                }
            )
    return rows


def write_csv(path: Path, rows: list[dict[str, Any]]) -> Path:
    """Rows as CSV, the columns in their first appearance's order."""
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    return path


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return (
            "–"
            if not math.isfinite(value)
            else f"{value:.3g}"
            if abs(value) < 1e4
            else f"{value:.0f}"
        )
    return "" if value is None else str(value)


def markdown_table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    """Rows as a GitHub Markdown table (floats to three significant digits)."""
    keys = columns or [k for row in rows for k in row]
    keys = list(dict.fromkeys(keys))
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(_cell(row.get(k)) for k in keys) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(stem: Path, rows: list[dict[str, Any]], title: str) -> list[Path]:
    """``stem.csv`` (every digit) and ``stem.md`` (a titled table to read)."""
    md = stem.with_suffix(".md")
    md.write_text(f"# {title}\n\n" + markdown_table(rows), encoding="utf-8")
    return [write_csv(stem.with_suffix(".csv"), rows), md]


def _figure_of(plot: Any, path: Path) -> Path:
    """Save the figure of an Optuna matplotlib plot's axes."""
    axes = plot.flat[0] if hasattr(plot, "flat") else plot
    fig = axes.get_figure()
    fig.set_size_inches(8, 5)
    fig.savefig(path, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def write_report(study: optuna.Study, out: Path, resolve: int = 3) -> list[Path]:
    """Write the report's files into ``out``; returns them."""
    import matplotlib

    matplotlib.use("Agg")
    import optuna.visualization.matplotlib as ovm

    out.mkdir(parents=True, exist_ok=True)
    context = _context(study)
    definition = context.definition
    written: list[Path] = []
    best = storage.ranked_walks(study)
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    front = storage.best_walks(study)
    summary = {
        "study": study.study_name,
        "definition": definition.model_dump(mode="json"),
        "trials_complete": len(complete),
        "trials_by_class": storage.trials_by_class(study),
        "solves": storage.solve_statistics(study),
        "normalisation": context.scales,
        "normalisation_caveats": study.user_attrs.get("gaittune:normalisation_caveats", []),
        "best": [
            {
                "trial": t.number,
                "values": list(t.values),
                "weights": weights_of(t),
                "r2_overall": t.user_attrs.get("r2/overall"),
                "rmse_sd_overall": t.user_attrs.get("rmse_sd/overall"),
            }
            for t in front
        ],
    }
    path = out / "summary.json"
    path.write_text(json.dumps(summary, indent=1, allow_nan=False))
    written.append(path)
    written.append(write_csv(out / "trials.csv", study.trials_dataframe().to_dict("records")))
    start: WarmStart | None = None
    if best:
        artifact = storage.artifact_id(best[0].system_attrs, storage.SOLUTION_FILE)
        if artifact is not None:
            from tuner.evaluation import evaluate

            solution = storage.fetch_solution(study, artifact)
            start = WarmStart(solution, best[0].number)
            metrics = evaluate(solution.cycle, context.normative)
            table = metrics.table()
            written.append(out / "best_metrics.csv")
            table.to_csv(written[-1], index=False)
            written.append(out / "best_metrics.md")
            written[-1].write_text(
                f"# Best trial {best[0].number}\n\n```\n{format_report(metrics)}\n```\n"
            )
            written.append(
                plot_evaluation(solution.cycle, context.normative, metrics, out / "best_gait.png")
            )
        plot = (
            ovm.plot_pareto_front(study, target_names=list(study.metric_names or []))
            if len(study.directions) > 1
            else ovm.plot_optimization_history(
                study, target_name=(study.metric_names or ["value"])[0]
            )
        )
        written.append(_figure_of(plot, out / "history.png"))
        if len(best) >= 2:
            importances = optuna.importance.get_param_importances(study)
            path = out / "importances.json"
            path.write_text(json.dumps(importances, indent=1))
            written.append(path)
            if len(study.directions) == 1:
                written.append(
                    _figure_of(ovm.plot_param_importances(study), out / "importances.png")
                )
    rows = resolve_rows(best, start, context, resolve) if resolve > 0 else []
    if rows:
        written.append(write_csv(out / "resolve.csv", rows))
        spread: dict[int, list[float]] = {}
        for row in rows:
            spread.setdefault(row["trial"], [row["stored_r2"]]).append(row["r2_overall"])
        summary["resolve_r2_spread"] = {
            str(n): max(v) - min(v) for n, v in spread.items() if all(map(math.isfinite, v))
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=False))
    return written


def cli_report(args: Any) -> int:
    """``gaittune report --storage URL --study NAME [--out DIR] [--resolve N]``."""
    study = load_study(args.storage, args.study)
    out = Path(args.out) if args.out else Path("report") / study.study_name
    with warnings.catch_warnings():
        # Optuna marks its matplotlib plots experimental; the report relies on them.
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        written = write_report(study, out, args.resolve)
    for path in written:
        print(f"wrote {path}")
    return 0


def cli_dashboard(args: Any) -> int:
    """``gaittune dashboard --storage URL``: optuna-dashboard with the studies' artifacts."""
    from optuna.artifacts import FileSystemArtifactStore
    from optuna_dashboard import run_server

    backend = storage.open_storage(args.storage, must_exist=True)
    folder = args.artifacts
    if folder is None:
        folders = {
            str(s.user_attrs.get(storage.ARTIFACTS_ATTR))
            for s in optuna.get_all_study_summaries(backend, include_best_trial=False)
            if s.user_attrs.get(storage.ARTIFACTS_ATTR)
        }
        if len(folders) > 1:
            raise ValueError(
                f"the studies keep artifacts in {len(folders)} folders; pick one with --artifacts"
            )
        folder = folders.pop() if folders else str(storage.default_artifact_dir(args.storage))
    print(
        f"optuna-dashboard on http://{args.host}:{args.port}/ (artifacts in {folder})", flush=True
    )
    try:
        run_server(
            backend, host=args.host, port=args.port, artifact_store=FileSystemArtifactStore(folder)
        )
    except OSError as exc:
        # A port in use, an address not of this machine: the server never started.
        raise ValueError(
            f"--host {args.host} --port {args.port}: cannot serve there ({exc.strerror})"
        ) from None
    return 0
