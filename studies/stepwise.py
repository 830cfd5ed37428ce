"""Veerkamp et al. (2021, J Biomech)'s stepwise protocol, reproduced through the tuner.

The paper (§2.3, §3, Table 3, Figs 2, 5, 7) built its combined cost function by stepwise
addition, because each evaluation took about 14 hours. This script runs the same
protocol with the project's inner solver; every solve is a trial of one Optuna study
(visible in optuna-dashboard, resumable: run it again and the trials already done are
kept, matched by their weights):

1. ``cot``, ``muscle_activity``, ``head_stability`` and ``impact`` each alone, scored
   against the normative set and ranked by overall R².
2. The best one with weight 1; the next added with each of the systematic weightings
   (:data:`WEIGHTINGS`), each normalised by the added criterion's value when optimised
   alone; the weighting with the best mean rank of overall R² and overall RMSE is kept
   (``--select r2``: the best overall R²), and the next criterion is added to it,
   warm-started from its solution; until all four are in. ``knee_ligament`` is added
   the same way when the knee extends more than the normative band (one SD below its
   most extended mean).
3. The ``tracking`` ceiling (the paper's ExpTrack: tracking the scored set itself), and
   the combined function compared with it on GRF, angles and excitations (moments and
   powers excluded, as in the paper).

Normalisation: the paper's (each criterion's value alone), except where that value is
the criterion's floor, ≈ 0: ``head_stability`` alone glides the head, ``impact`` alone
can all but remove the yank it measures, and ``knee_ligament``'s minimum is zero (the
paper left it unnormalised). Those are normalised by their value in the ``cot``-alone
walk, the tuner's default reference walk (the realism issue's choice, README "The
optimum's realism"); the tables say which.

Writes to ``--out``: ``singles`` (the paper's Fig. 2 as a table: R² and RMSE per
category, stride, stance), ``steps`` (Fig. 5's numbers: every weighting tried, the kept
one marked), ``composition`` (Table 3: score alone, normalising value, normalised weight,
weighted score, share), ``tracking`` (the ceiling beside the combined function), each
as ``.csv`` and ``.md``; ``steps.png`` (Fig. 5), ``final_gait.png`` (Fig. 6: the final
gait over the normative mean ± SD) and ``summary.json`` (everything, with the commit and
the wall times)::

    python studies/stepwise.py --out studies/results/stepwise
    python studies/stepwise.py --quick --out /tmp/stepwise   # coarse mesh, 2 weightings
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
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
from provenance import header, start_run, write_summary
from records import study_of

from solver.criteria import TYPICAL
from solver.solution import GaitSolution
from tuner import storage
from tuner.curves import predicted_curves
from tuner.definition import CRITERIA, MODELS, DefinitionError, StudyDefinition, parse_definition
from tuner.evaluation import Metrics, evaluate, plot_evaluation
from tuner.normative import BUILTIN_SETS, CATEGORIES, DEFAULT_SET, NormativeSet
from tuner.objective import StudyContext, WarmStart, build_context
from tuner.records import FailureClass
from tuner.report import write_table
from tuner.worker import SCALE_FLOOR, Progress, ended_here, make_objective

log = logging.getLogger("gaittune.stepwise")

#: The criteria the paper optimised alone and added step by step.
SINGLES = ("cot", "muscle_activity", "head_stability", "impact")
KNEE = "knee_ligament"
#: The reference walk of the criteria whose value alone is their floor.
REFERENCE = "cot"
#: The weightings tried for each added criterion (multiples of its normalising value):
#: a geometric ladder over two decades around 1, which brackets the paper's final
#: weights (0.10–5.0, Table 3).
WEIGHTINGS = (0.1, 0.3, 1.0, 3.0, 10.0)
QUICK_WEIGHTINGS = (0.3, 3.0)
QUICK_MESH = 20
#: The categories the tracking ceiling is compared on (the paper's §2.3: moments and
#: powers cannot be tracked).
TRACKED_CATEGORIES = ("grf", "angles", "excitations")
PROTOCOL = "stepwise"


@dataclass(frozen=True)
class Result:
    """One solve of the protocol, as its trial stored it.

    Attributes
    ----------
    label : the normalised weights in words (``cot=1 impact=0.3``), the trial's key.
    step : the protocol's step (0 tracking, 1 alone, 2… additions).
    trial : the trial's number.
    weights : normalised weights w̃ [-].
    solver_weights : the NLP's weights w̃ / J_norm.
    failure : the outcome's class.
    r2, rmse : overall R² [-] and RMSE [SD] (``nan`` unless it walks).
    categories : R² and RMSE per category (``r2/grf``, ``rmse_sd/grf``, …).
    criteria : every criterion's value in this gait.
    gait : stride length [m], stance fraction, speed [m/s].
    iterations, wall_time_s : IPOPT iterations and seconds of the trial.
    start : ``cold``, or how it started from which trial (``warm from #3``; the kinds
        of :data:`tuner.storage.TRIAL_STARTS`).
    """

    label: str
    step: int
    trial: int
    weights: dict[str, float]
    solver_weights: dict[str, float]
    failure: FailureClass
    r2: float
    rmse: float
    categories: dict[str, float]
    criteria: dict[str, float]
    gait: dict[str, float]
    iterations: int
    wall_time_s: float
    start: str

    @property
    def walks(self) -> bool:
        return self.failure is FailureClass.WALKS

    def row(self) -> dict[str, Any]:
        """The result as one table row: weights, agreement per category, the gait."""
        out: dict[str, Any] = {"trial": self.trial, "weights": self.label}
        out["outcome"] = self.failure.description
        out["R² overall"] = self.r2
        out["RMSE overall [SD]"] = self.rmse
        for c in CATEGORIES:
            if f"r2/{c}" in self.categories:
                out[f"R² {c}"] = self.categories[f"r2/{c}"]
        for c in CATEGORIES:
            if f"rmse_sd/{c}" in self.categories:
                out[f"RMSE {c}"] = self.categories[f"rmse_sd/{c}"]
        out["speed [m/s]"] = self.gait.get("speed_m_s", math.nan)
        out["stride [m]"] = self.gait.get("stride_length_m", math.nan)
        out["stance [%]"] = 100 * self.gait.get("stance_fraction", math.nan)
        out["iterations"] = self.iterations
        out["wall [s]"] = self.wall_time_s
        out["start"] = self.start
        return out


def label_of(weights: Mapping[str, float]) -> str:
    """``cot=1 impact=0.3``: the weights in criterion order (a trial's key)."""
    return " ".join(f"{k}={weights[k]:.6g}" for k in CRITERIA if k in weights)


def result_of(trial: FrozenTrial, step: int) -> Result:
    """A finished trial as a :class:`Result`."""
    attrs = trial.user_attrs
    walks = FailureClass(int(attrs["failure_class"])) is FailureClass.WALKS
    source = attrs.get("warm_start/source_trial")
    return Result(
        label=str(attrs["stepwise/label"]),
        step=step,
        trial=trial.number,
        weights=storage.prefixed(attrs, "weight/"),
        solver_weights=storage.prefixed(attrs, "solver_weight/"),
        failure=FailureClass(int(attrs["failure_class"])),
        r2=float(attrs["r2/overall"]) if walks else math.nan,
        rmse=float(attrs["rmse_sd/overall"]) if walks else math.nan,
        categories={
            k: float(v)
            for k, v in attrs.items()
            if k.count("/") == 1 and k.split("/")[0] in ("r2", "rmse_sd") and walks
        },
        criteria=storage.prefixed(attrs, "criterion/"),
        gait=storage.prefixed(attrs, "gait/"),
        iterations=int(attrs.get("solver/iterations", 0)),
        wall_time_s=float(attrs.get("solver/wall_time_s", 0.0)),
        start="cold" if source is None else f"{storage.trial_start(attrs)} from #{int(source)}",
    )


#: How a step keeps one weighting (``--select``): by the paper's "best average R² and
#: RMSE", read as the least sum of the two ranks, or by overall R² alone (how the paper
#: ranked the single criteria).
SELECTIONS = ("rank", "r2")


def select(results: Sequence[Result], by: str = "rank") -> Result | None:
    """The weighting a step keeps (Veerkamp et al. 2021, §2.3), ``None`` when none walks.

    ``rank``: the least sum of its rank by overall R² (descending) and by overall RMSE
    (ascending), ties to the higher R². ``r2``: the highest overall R².
    """
    walks = [r for r in results if r.walks]
    if not walks:
        return None
    if by == "r2":
        return max(walks, key=lambda r: r.r2)
    by_r2 = sorted(walks, key=lambda r: -r.r2)
    by_rmse = sorted(walks, key=lambda r: r.rmse)
    return min(walks, key=lambda r: (by_r2.index(r) + by_rmse.index(r), -r.r2))


def ranked_singles(singles: Mapping[str, Result]) -> list[str]:
    """The criteria by overall R² alone, best first; those that do not walk last."""
    return sorted(singles, key=lambda c: -singles[c].r2 if singles[c].walks else math.inf)


def normalising_values(
    singles: Mapping[str, Result],
) -> tuple[dict[str, float], dict[str, str]]:
    """Each criterion's normalising value J_norm [its unit] and where it comes from.

    Its value when optimised alone (Veerkamp et al. 2021, §2.3), unless that is its
    floor (below ``SCALE_FLOOR`` of its typical size) or it has no alone solve
    (``knee_ligament``, whose minimum is zero): then its value in the ``cot``-alone walk,
    itself floored (the tuner's rule, :func:`tuner.worker.scales_from`).
    """
    reference = singles[REFERENCE].criteria
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    for key in (*SINGLES, KNEE):
        alone = singles[key].criteria.get(key) if key in singles else None
        floor = SCALE_FLOOR * TYPICAL[key]
        if alone is not None and alone > floor:
            values[key], sources[key] = alone, "alone"
        elif reference[key] > floor:
            values[key], sources[key] = reference[key], f"{REFERENCE} walk"
        else:
            values[key], sources[key] = floor, f"floor ({SCALE_FLOOR:g} × typical)"
    return values, sources


def knee_overextension_deg(solution: GaitSolution, normative: NormativeSet) -> float:
    """How far [deg] the predicted knee extends beyond the normative band's most extended
    point (mean − SD of knee flexion); ≤ 0 when it stays within."""
    curves = predicted_curves(solution.cycle, normative)
    k = normative.variables.index("knee_flexion")
    lower = float(np.min(normative.mean[k] - normative.sd[k]))
    return lower - float(np.min(curves.curve("knee_flexion")))


@dataclass
class Protocol:
    """Runs the protocol's solves as trials of one study, each once."""

    study: optuna.Study
    context: StudyContext
    progress: Progress

    def trial_of(self, label: str) -> FrozenTrial | None:
        """The completed trial of these weights, if an earlier run solved them."""
        for t in self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
            if t.user_attrs.get("stepwise/label") == label:
                return t
        return None

    def solution(self, result: Result) -> GaitSolution:
        trial = self.study.trials[result.trial]
        artifact = storage.artifact_id(trial.system_attrs, storage.SOLUTION_FILE)
        if artifact is None:
            raise ValueError(f"trial {result.trial} has no stored solution")
        return storage.fetch_solution(self.study, artifact)

    def start_from(self, result: Result) -> WarmStart:
        """A warm start from ``result``'s stored gait."""
        return WarmStart(self.solution(result), result.trial)

    def solve(self, step: int, weights: Mapping[str, float], start: WarmStart | None) -> Result:
        """Solve ``weights`` (normalised) as a trial from ``start`` (cold when ``None``), or
        return the trial that solved them before."""
        label = label_of(weights)
        done = self.trial_of(label)
        if done is not None:
            log.info("%s: kept from trial %d", label, done.number)
            return result_of(done, step)
        objective = make_objective(self.study, self.context, dict(weights), lambda _: start)

        def labelled(trial: optuna.Trial) -> float | tuple[float, ...]:
            trial.set_user_attr("stepwise/label", label)
            trial.set_user_attr("stepwise/step", step)
            return objective(trial)

        finished: list[FrozenTrial] = []
        self.study.optimize(
            labelled, n_trials=1, callbacks=[self.progress, lambda _, t: finished.append(t)]
        )
        if finished[-1].state is not TrialState.COMPLETE:
            raise RuntimeError(f"{label}: trial {finished[-1].number} {finished[-1].state.name}")
        return result_of(finished[-1], step)

    def with_scales(self, scales: Mapping[str, float]) -> Protocol:
        return dataclasses.replace(
            self, context=dataclasses.replace(self.context, scales=dict(scales))
        )


@dataclass(frozen=True)
class Step:
    """One addition: the criterion added, every weighting tried, the one kept."""

    step: int
    added: str
    tried: tuple[Result, ...]
    kept: Result | None


def add_criterion(
    protocol: Protocol,
    step: int,
    current: Result,
    added: str,
    weightings: Sequence[float],
    by: str,
) -> Step:
    """Add ``added`` to ``current``'s weights with each weighting, warm from its gait,
    and keep one (:func:`select` ``by``)."""
    # One read of the kept gait serves every weighting.
    start = protocol.start_from(current)
    tried = tuple(protocol.solve(step, {**current.weights, added: w}, start) for w in weightings)
    return Step(step, added, tried, select(tried, by))


def protocol_definition(args: argparse.Namespace, trials: int) -> StudyDefinition:
    """The protocol's study: every criterion, unnormalised (the script normalises), the
    tracking targets the scored set itself (the ceiling is circular on purpose)."""
    return parse_definition(
        {
            "name": args.study,
            "criteria": list(CRITERIA),
            "model": args.model,
            "normative": args.normative,
            "tracking_normative": args.normative,
            "mesh": args.mesh,
            "normalisation": "none",
            "sampler": "random",
            "objective": "r2",
            "trials": trials,
        },
        source="stepwise",
    )


def planned_trials(weightings: Sequence[float]) -> int:
    """Solves of a full run: the singles, three additions and the knee's, tracking."""
    return len(SINGLES) + (len(SINGLES) - 1) * len(weightings) + len(weightings) + 1


# --- tables and figures ---------------------------------------------------------------


def composition_rows(
    final: Result, scales: Mapping[str, float], sources: Mapping[str, str]
) -> list[dict[str, Any]]:
    """The paper's Table 3: each criterion's score alone, normalising value, normalised
    weight, weighted score w̃·J/J_norm in the final gait, and its share of the total."""
    weighted = {k: w * final.criteria[k] / scales[k] for k, w in final.weights.items()}
    total = sum(weighted.values())
    return [
        {
            "criterion": k,
            "normalised by": sources[k],
            "J_norm": scales[k],
            "normalised weight": final.weights[k],
            "J in the final gait": final.criteria[k],
            "weighted score": weighted[k],
            "share [%]": 100 * weighted[k] / total,
        }
        for k in CRITERIA
        if k in final.weights
    ]


def tracked_agreement(result: Result) -> dict[str, float]:
    """Mean R² over GRF, angles and excitations and mean RMSE over GRF and angles (the
    categories tracking can match; excitations have no RMSE)."""
    r2 = [result.categories[f"r2/{c}"] for c in TRACKED_CATEGORIES]
    rmse = [
        result.categories[f"rmse_sd/{c}"]
        for c in TRACKED_CATEGORIES
        if f"rmse_sd/{c}" in result.categories
    ]
    return {
        "R² (GRF, angles, excitations)": float(np.mean(r2)),
        "RMSE (GRF, angles) [SD]": float(np.mean(rmse)),
    }


def plot_steps(
    labels: Sequence[str], results: Sequence[Result], tracking: Result | None, path: Path
) -> Path:
    """The paper's Fig. 5: overall and per-category R² and RMSE at each kept step."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    x = np.arange(len(results))
    for ax, key, overall, title in (
        (axes[0], "r2", "r2", "R²"),
        (axes[1], "rmse_sd", "rmse", "RMSE [SD]"),
    ):
        for c in CATEGORIES:
            ys = [r.categories.get(f"{key}/{c}", math.nan) for r in results]
            if not all(math.isnan(y) for y in ys):
                ax.plot(x, ys, marker="o", lw=1, alpha=0.7, label=c)
        ax.plot(x, [getattr(r, overall) for r in results], "k-o", lw=2.5, label="overall")
        if tracking is not None and tracking.walks:
            ax.axhline(getattr(tracking, overall), color="k", ls="--", lw=1, label="tracking")
        ax.set_xticks(x, labels, rotation=20, ha="right")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    handles, labels_ = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels_, loc="outside lower center", ncols=len(handles), fontsize=8)
    fig.suptitle("Stepwise combination (Veerkamp et al. 2021, Fig. 5)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# --- the run --------------------------------------------------------------------------


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/stepwise"), help="tables, figures")
    parser.add_argument("--storage", help="Optuna storage URL (default: OUT/stepwise.db)")
    parser.add_argument("--study", help="study name (default: from the model, set and mesh)")
    parser.add_argument("--mesh", type=int, help=f"intervals (default 50; --quick {QUICK_MESH})")
    parser.add_argument(
        "--weightings",
        help=f"comma-separated weightings (default {','.join(map(str, WEIGHTINGS))}; "
        f"--quick {','.join(map(str, QUICK_WEIGHTINGS))})",
    )
    parser.add_argument("--normative", default=DEFAULT_SET, choices=BUILTIN_SETS)
    parser.add_argument("--model", default="gait2d", choices=MODELS)
    parser.add_argument(
        "--select",
        choices=SELECTIONS,
        default="rank",
        help="how a step keeps a weighting: least rank sum of R² and RMSE (default), or R²",
    )
    parser.add_argument("--quick", action="store_true", help="coarse mesh, two weightings")
    args = parser.parse_args(argv)
    if args.mesh is None:
        args.mesh = QUICK_MESH if args.quick else 50
    if args.weightings is None:
        args.weightings = QUICK_WEIGHTINGS if args.quick else WEIGHTINGS
    else:
        try:
            args.weightings = tuple(float(w) for w in args.weightings.split(","))
        except ValueError:
            parser.error(f"--weightings {args.weightings!r}: needs numbers separated by commas")
        if not args.weightings or any(not (math.isfinite(w) and w > 0) for w in args.weightings):
            parser.error("--weightings: needs finite weightings > 0")
    if args.storage is None:
        args.storage = f"sqlite:///{(args.out / 'stepwise.db').resolve()}"
    if args.study is None:
        # One study per selection rule: their budgets are counted apart.
        rule = "" if args.select == "rank" else f"-{args.select}"
        args.study = f"stepwise-{args.model}-{args.normative}-m{args.mesh}{rule}"
    try:
        protocol_definition(args, planned_trials(args.weightings))
    except DefinitionError as exc:
        parser.error(str(exc))
    return args


def run(args: argparse.Namespace) -> dict[str, Any]:
    """The whole protocol; returns the summary it writes."""
    t0 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    definition = protocol_definition(args, planned_trials(args.weightings))
    study = study_of(args.storage, definition, "stepwise")
    study.set_user_attr(storage.PROTOCOL_ATTR, PROTOCOL)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if ended_here(t):
            # An interrupted run's trial: its weights are solved again, by label.
            study.tell(t.number, state=TrialState.FAIL)
    unit = dict.fromkeys(CRITERIA, 1.0)
    protocol = Protocol(study, build_context(definition, unit), Progress(log.info))

    # 1. Each criterion alone, cold (the paper optimised them independently).
    singles = {c: protocol.solve(1, {c: 1.0}, None) for c in SINGLES}
    order = ranked_singles(singles)
    scales, sources = normalising_values(singles)
    protocol = protocol.with_scales({**scales, "tracking": 1.0})
    log.info("ranked alone: %s", ", ".join(f"{c} {singles[c].r2:.3f}" for c in order))

    # 2. Stepwise addition, each step warm from the kept gait of the one before.
    current = singles[order[0]]
    path_labels, path = [order[0]], [current]
    steps: list[Step] = []
    for k, added in enumerate(order[1:], start=2):
        s = add_criterion(protocol, k, current, added, args.weightings, args.select)
        steps.append(s)
        if s.kept is None:
            log.warning("step %d: no weighting of %s walks; kept the step before", k, added)
            continue
        current = s.kept
        path_labels.append(f"+{added}")
        path.append(current)
    extension = knee_overextension_deg(protocol.solution(current), protocol.context.normative)
    knee_note = (
        f"the knee extends {extension:.1f}° beyond the normative band: {KNEE} added"
        if extension > 0
        else f"the knee stays {-extension:.1f}° within the normative band: {KNEE} not added"
    )
    log.info(knee_note)
    if extension > 0:
        s = add_criterion(protocol, len(order) + 1, current, KNEE, args.weightings, args.select)
        steps.append(s)
        if s.kept is not None:
            current = s.kept
            path_labels.append(f"+{KNEE}")
            path.append(current)

    # 3. The tracking ceiling, cold.
    tracking = protocol.solve(0, {"tracking": 1.0}, None)
    wall_s = time.perf_counter() - t0
    return write_outputs(
        args,
        protocol,
        singles,
        order,
        scales,
        sources,
        steps,
        path_labels,
        path,
        tracking,
        knee_note,
        wall_s,
    )


def write_outputs(
    args: argparse.Namespace,
    protocol: Protocol,
    singles: Mapping[str, Result],
    order: Sequence[str],
    scales: Mapping[str, float],
    sources: Mapping[str, str],
    steps: Sequence[Step],
    path_labels: Sequence[str],
    path: Sequence[Result],
    tracking: Result,
    knee_note: str,
    wall_s: float,
) -> dict[str, Any]:
    """The tables, figures and summary of a finished protocol."""
    out = args.out
    final = path[-1]
    single_rows = [
        {"criterion": c, "rank": order.index(c) + 1, **singles[c].row()} for c in SINGLES
    ]
    write_table(out / "singles", single_rows, "Each criterion alone (Veerkamp et al. 2021, Fig. 2)")
    step_rows = [
        {"step": s.step, "added": s.added, "kept": r is s.kept, **r.row()}
        for s in steps
        for r in s.tried
    ]
    write_table(out / "steps", step_rows, "Every weighting of every step (Fig. 5); kept: chosen")
    composition = composition_rows(final, scales, sources)
    write_table(out / "composition", composition, "The final cost function (Table 3)")
    ceiling_rows = [
        {"cost function": name, **tracked_agreement(r), "R² overall": r.r2}
        for name, r in (("combined (stepwise)", final), ("tracking (ExpTrack)", tracking))
        if r.walks
    ]
    write_table(out / "tracking", ceiling_rows, "The combined function against tracking")
    plot_steps(path_labels, path, tracking, out / "steps.png")
    solution = protocol.solution(final)
    metrics: Metrics = evaluate(solution.cycle, protocol.context.normative)
    plot_evaluation(solution.cycle, protocol.context.normative, metrics, out / "final_gait.png")
    solves = [*singles.values(), *(r for s in steps for r in s.tried), tracking]
    summary = {
        **header(args.commit),
        "study": args.study,
        "storage": storage.shown(args.storage),
        "mesh": args.mesh,
        "model": args.model,
        "normative": args.normative,
        "weightings": list(args.weightings),
        "select": args.select,
        "wall_time_s": wall_s,
        "solves": len(solves),
        "solve_wall_time_s": sum(r.wall_time_s for r in solves),
        "ranked_alone": list(order),
        "normalising_values": {k: {"value": scales[k], "from": sources[k]} for k in scales},
        "knee": knee_note,
        "path": [{"step": label, **r.row()} for label, r in zip(path_labels, path, strict=True)],
        "final": {**final.row(), "normalised_weights": final.weights},
        "composition": composition,
        "tracking": tracking.row(),
        "ceiling": ceiling_rows,
        "singles": single_rows,
        "steps": step_rows,
    }
    write_summary(out / "summary.json", summary)
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    args.commit = start_run()
    summary = run(args)
    final = summary["final"]
    print(f"\nfinal: {final['weights']}")
    print(f"  overall R² {final['R² overall']:.3f}, RMSE {final['RMSE overall [SD]']:.2f} SD")
    for row in summary["ceiling"]:
        print(f"  {row}")
    print(
        f"{summary['solves']} solves, {summary['solve_wall_time_s'] / 60:.1f} min solving; "
        f"protocol wall time {summary['wall_time_s'] / 60:.1f} min; tables in {args.out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
