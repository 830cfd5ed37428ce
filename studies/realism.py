"""How realistic is the inner problem's optimum? Single criteria and the paper's weights.

Solves, at one mesh and the default normative set's speed, each of Veerkamp et al.'s
(2021, J Biomech) criteria alone, the ``tracking`` ceiling (tracking the scored set, so
circular by construction), and the paper's Table 3 combination (impact 1.0,
head_stability 1.5, cot 5.0, muscle_activity 0.10, each divided by a normalising value;
knee_ligament 0.25 absolute) under three normalisations:

- ``cot_walk``: each criterion's value in the ``cot``-alone walk;
- ``tracking_walk``: its value in the walk that tracks the normative set (normal walking,
  so that a weight reads as the criterion's relative importance there);
- ``alone``: its value when optimised alone (the paper's), undefined where that value is
  the criterion's floor.

Further weight vectors (normalised like ``cot_walk``) are given with ``--hand``. Every
solve starts cold from the reference walk, as a tuner's cold trial does; with
``--starts`` the ``cot_walk`` combination is solved again from each single criterion's
walk and the tracking walk, as a trial from them would be (warm with their multipliers
where they serve; an epigraph ``cot``'s slacks from a walk where ``cot`` did not weigh
carry none, so that start is cold from the walk's gait), so that its optima can be
compared by their objective; each row says how its solve started and ended. Prints, for each,
R² per category, overall R² and RMSE [SD], the vertical GRF peak and the braking peak
[BW], stance, stride, the coordinates at their bounds, iterations and wall time (with
``--model``, ``--metabolic`` and ``--scheme``, on another model, metabolic model or
transcription); writes them as JSON (``--json``) with the commit, and over the normative
bands (``--figure``) the best-scoring paper combination's gait, or with ``--starts`` the
Table 3 / cot_walk optimum of lowest objective.

    python studies/realism.py --mesh 50 --json studies/results/realism.json \\
        --figure studies/results/realism_table3.png
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, get_args

from records import (
    TABLE3,
    TABLE3_KNEE_LIGAMENT,
    add_metabolic_argument,
    braking_grf_peak_bw,
    normalised_weights,
    vertical_grf_peak_bw,
    write_record,
)

from solver.criteria import CRITERIA
from tuner.definition import MODELS, StudyDefinition, parse_definition
from tuner.evaluation import plot_evaluation
from tuner.inner import parse_weights
from tuner.objective import StudyContext, TrialOutcome, WarmStart, build_context, run_trial

SINGLE = ("cot", "muscle_activity", "head_stability", "impact")
NORMALISATIONS = ("cot_walk", "tracking_walk", "alone")


def context(
    mesh: int, model: str, metabolic_model: str = "bhargava2004", scheme: str = "trapezoidal"
) -> StudyContext:
    """A context whose scales are 1: the weights given to :func:`solve` are the NLP's.
    It tracks the scored set itself (the ceiling, circular on purpose)."""
    definition = parse_definition(
        {
            "name": "realism",
            "criteria": list(CRITERIA),
            "mesh": mesh,
            "scheme": scheme,
            "model": model,
            "metabolic_model": metabolic_model,
            "normalisation": "none",
            "tracking_normative": "recommended",
        }
    )
    return build_context(definition, dict.fromkeys(CRITERIA, 1.0))


def record(label: str, outcome: TrialOutcome) -> dict[str, Any]:
    """One solve's figures (R² per category, GRF peaks, bounds, cost)."""
    s = outcome.solution
    row: dict[str, Any] = {
        "label": label,
        "weights": outcome.solver_weights,
        "status": outcome.status,
        "failure": outcome.failure.name,
        "reasons": list(outcome.reasons),
        "iterations": outcome.iterations,
        "wall_time_s": outcome.wall_time_s,
        "warm_attempted": outcome.warm_attempted,
        "warm_multipliers": outcome.warm_multipliers,
        "warm_used": outcome.warm_used,
        "fallback_used": outcome.fallback_used,
        "nlp": outcome.nlp,
    }
    if s is not None:
        row.update(
            objective=s.objective,
            criteria=dict(s.criteria),
            grf_vertical_peak_bw=vertical_grf_peak_bw(s.cycle),
            grf_braking_peak_bw=braking_grf_peak_bw(s.cycle),
            stride_length_m=s.stride_length_m,
            at_bounds=list(s.at_bounds),
        )
    m = outcome.metrics
    if m is not None:
        row.update(
            r2={c.category: c.r2 for c in m.categories},
            r2_overall=m.r2_overall,
            rmse_sd_overall=m.rmse_sd_overall,
            stance_fraction=m.gait.stance_fraction,
            pelvis_tilt_offset_deg=m.pelvis_tilt_offset_deg,
        )
    cats = " ".join(f"{k[:4]} {v:5.2f}" for k, v in row.get("r2", {}).items())
    print(
        f"{label:<28} {outcome.status:<22} it {outcome.iterations:5d} {outcome.wall_time_s:6.1f} s"
        f"  R² {row.get('r2_overall', float('nan')):5.2f} RMSE "
        f"{row.get('rmse_sd_overall', float('nan')):5.2f}  vGRF "
        f"{row.get('grf_vertical_peak_bw', float('nan')):4.2f} BW  {cats}"
        f"  J {row.get('objective', float('nan')):.6g}",
        flush=True,
    )
    if row.get("at_bounds"):
        print(f"{'':<28} at bounds: {', '.join(row['at_bounds'])}", flush=True)
    return row


def figure_label(
    solved: Mapping[str, TrialOutcome], best_scoring: str | None, starts: bool
) -> str | None:
    """The solve ``--figure`` draws: with ``starts``, the converged and scored solve of
    lowest objective among ``table 3 / cot_walk`` and its starts (the best optimum that
    weight vector reached), else, or where none of those was scored, ``best_scoring``
    (the best-scoring Table 3 normalisation)."""
    prefix = "table 3 / cot_walk"
    found = [
        (o.solution.objective, label)
        for label, o in solved.items()
        if (label == prefix or label.startswith(f"{prefix} from "))
        and o.solution is not None
        and o.solution.success
        and o.metrics is not None
    ]
    if starts and found:
        return min(found)[1]
    return best_scoring


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--model", default="gait2d", choices=MODELS)
    parser.add_argument(
        "--scheme",
        default="trapezoidal",
        choices=get_args(StudyDefinition.model_fields["scheme"].annotation),
        help="the transcription (a study's scheme; default %(default)s)",
    )
    parser.add_argument(
        "--hand",
        action="append",
        default=[],
        type=parse_weights,
        help="a weight vector normalised by the cot walk, as cot=5,impact=1 (repeatable)",
    )
    add_metabolic_argument(parser)
    parser.add_argument(
        "--starts",
        action="store_true",
        help="also solve Table 3 / cot_walk from each single criterion's walk and the "
        "tracking walk",
    )
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    ctx = context(args.mesh, args.model, args.metabolic, args.scheme)
    rows: list[dict[str, Any]] = []
    solved: dict[str, TrialOutcome] = {}
    for key in (*SINGLE, "tracking"):
        solved[f"alone {key}"] = run_trial(ctx, {key: 1.0})
        rows.append(record(f"alone {key}", solved[f"alone {key}"]))

    def criteria_of(key: str) -> dict[str, float]:
        s = solved[f"alone {key}"].solution
        return dict(s.criteria) if s is not None else dict.fromkeys(CRITERIA, float("nan"))

    scales = {
        "cot_walk": criteria_of("cot"),
        "tracking_walk": criteria_of("tracking"),
        "alone": {k: criteria_of(k)[k] for k in SINGLE},
    }
    best: tuple[float, str] | None = None  # (R², label) of the best-scoring normalisation
    for name in NORMALISATIONS:
        label = f"table 3 / {name}"
        try:
            weights = normalised_weights(TABLE3, scales[name], TABLE3_KNEE_LIGAMENT)
        except ValueError as exc:
            print(f"{label:<28} undefined: {exc}")
            rows.append({"label": label, "undefined": str(exc)})
            continue
        solved[label] = run_trial(ctx, weights)
        rows.append(record(label, solved[label]))
        metrics = solved[label].metrics
        if metrics is not None and (best is None or metrics.r2_overall > best[0]):
            best = (metrics.r2_overall, label)
        if name == "cot_walk" and args.starts:
            for key in (*SINGLE, "tracking"):
                source = solved[f"alone {key}"].solution
                start = f"{label} from {key}"
                if source is None or not source.success:
                    print(f"{start:<28} skipped: the {key} walk did not converge", flush=True)
                    continue
                solved[start] = run_trial(ctx, weights, WarmStart(source, None))
                rows.append(record(start, solved[start]))
    for i, hand in enumerate(args.hand):
        label = f"hand {i} / cot_walk"
        solved[label] = run_trial(ctx, normalised_weights(hand, scales["cot_walk"], None))
        rows.append(record(label, solved[label]))
    wall = time.perf_counter() - t0
    print(f"wall time {wall:.0f} s")
    if args.json is not None:
        write_record(
            args.json,
            "solves",
            rows,
            mesh=args.mesh,
            scheme=args.scheme,
            model=args.model,
            metabolic_model=args.metabolic,
            speed_m_s=ctx.speed_m_s,
            wall_time_s=wall,
            normative=ctx.normative.name,
            scales=scales,
        )
    drawn = figure_label(solved, None if best is None else best[1], args.starts)
    if args.figure is not None and drawn is not None:
        outcome = solved[drawn]
        assert outcome.solution is not None and outcome.metrics is not None
        plot_evaluation(outcome.solution.cycle, ctx.normative, outcome.metrics, args.figure)
        print(f"figure of {drawn} in {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
