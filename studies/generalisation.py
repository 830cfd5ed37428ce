"""Do tuned weights transfer to other walking speeds?

Veerkamp et al. (2021, J Biomech, §4) warn that tuned weights may overfit the condition
they were tuned on and ask for cross-validation on other conditions, walking speed
first. This script scores weight vectors, unchanged (the NLP's own weights), at each of
Schwartz et al.'s (2008, J Biomech) speed groups: the speed imposed at the group's mean,
scored against that group's curves, each solve cold from the reference walk at that
speed (as a tuner's cold trial). The vectors come from the stepwise protocol's and the
bilevel search's ``summary.json`` (``--from LABEL=FILE``, repeatable): the stepwise
final cost function, or the bilevel search's best of all its trials; a bilevel search
tuned on one speed group (``studies/bilevel.py --normative schwartz2008_slow``) gives the
"tune on a subset, score on the rest" row.

Writes to ``--out``: ``generalisation.csv``/``.md`` (overall R² and RMSE of each vector at
each speed, and the set it was tuned on), ``generalisation.png`` (R² against speed) and
``summary.json``::

    python studies/generalisation.py --from stepwise=studies/results/stepwise/summary.json \\
        --from bilevel=studies/results/bilevel/summary.json --out studies/results/generalisation
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from bilevel import stepwise_weights
from plots import finish
from provenance import header, start_run, write_summary

from tuner.definition import CRITERIA, MODELS, StudyDefinition, parse_definition
from tuner.normative import load_normative
from tuner.objective import build_context, run_trial
from tuner.report import write_table

#: Schwartz et al. (2008)'s five speed groups, slowest first.
SPEED_SETS = (
    "schwartz2008_very_slow",
    "schwartz2008_slow",
    "schwartz2008_free",
    "schwartz2008_fast",
    "schwartz2008_very_fast",
)


def vector_of(summary: Mapping[str, Any]) -> tuple[dict[str, float], str]:
    """The NLP weights a summary stands for, and the normative set they were tuned on:
    a stepwise summary's final cost function, a bilevel summary's best of all trials."""
    if "final" in summary:
        return stepwise_weights(summary), str(summary["normative"])
    full = {k: v for k, v in summary["best"].items() if ", first " not in k}
    if not full:
        raise ValueError("a bilevel summary without a best trial")
    best = max(full.values(), key=lambda b: b["r2"])
    return dict(best["solver_weights"]), str(summary["normative"])


def score_definition(normative: str, mesh: int, model: str) -> StudyDefinition:
    """The problem of one score: ``normative``'s speed and set, unnormalised weights."""
    return parse_definition(
        {
            "name": "generalisation",
            "criteria": [c for c in CRITERIA if c != "tracking"],
            "normative": normative,
            "mesh": mesh,
            "model": model,
            "normalisation": "none",
            "sampler": "random",
        },
        source="generalisation",
    )


def score(weights: Mapping[str, float], normative: str, mesh: int, model: str) -> dict[str, Any]:
    """One cold solve of ``weights`` at ``normative``'s speed, scored against it."""
    definition = score_definition(normative, mesh, model)
    context = build_context(definition, dict.fromkeys(CRITERIA, 1.0))
    outcome = run_trial(context, weights)
    m = outcome.metrics
    return {
        "speed [m/s]": context.speed_m_s,
        "outcome": outcome.failure.description,
        "R² overall": m.r2_overall if m else math.nan,
        "RMSE overall [SD]": m.rmse_sd_overall if m else math.nan,
        **({f"R² {c.category}": c.r2 for c in m.categories} if m else {}),
        "iterations": outcome.iterations,
        "wall [s]": outcome.wall_time_s,
    }


def plot(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Overall R² against speed, one line per weight vector over the speed groups; the
    set it was tuned on starred, the default set (not a speed group) as an open circle."""
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    for k, label in enumerate(dict.fromkeys(r["weights"] for r in rows)):
        mine = [r for r in rows if r["weights"] == label]
        groups = sorted(
            (r for r in mine if r["scored on"] in SPEED_SETS), key=lambda r: r["speed [m/s]"]
        )
        colour = f"C{k}"
        ax.plot(
            [r["speed [m/s]"] for r in groups],
            [r["R² overall"] for r in groups],
            "-o",
            color=colour,
            label=label,
        )
        for r in mine:
            if r["scored on"] not in SPEED_SETS:
                ax.plot(r["speed [m/s]"], r["R² overall"], "o", mfc="none", ms=10, color=colour)
            if r["tuned here"]:
                ax.plot(r["speed [m/s]"], r["R² overall"], "*", ms=13, color="k")
    return finish(
        fig,
        ax,
        path,
        "imposed speed [m/s] (Schwartz et al. 2008 speed groups)",
        "overall R²",
        "Tuned weights at other speeds (★ tuned on; ○ the default set)",
    )


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--from",
        dest="sources",
        action="append",
        default=[],
        metavar="LABEL=FILE",
        help="a stepwise or bilevel summary.json",
    )
    parser.add_argument("--out", type=Path, default=Path("out/generalisation"))
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--model", default="gait2d", choices=MODELS)
    parser.add_argument(
        "--sets",
        default=",".join(("recommended", *SPEED_SETS)),
        help="normative sets to score (default: the default set, then the speeds)",
    )
    args = parser.parse_args(argv)
    args.vectors = {}
    for source in args.sources:
        label, sep, file = source.partition("=")
        if not sep or not label:
            parser.error(f"--from {source!r}: expected LABEL=FILE")
        try:
            args.vectors[label] = vector_of(json.loads(Path(file).read_text()))
        except (OSError, ValueError, KeyError) as exc:
            parser.error(f"--from {source!r}: not a stepwise or bilevel summary ({exc})")
    if not args.vectors:
        parser.error("--from: give at least one summary")
    args.sets = tuple(s for s in args.sets.split(",") if s)
    if not args.sets:
        parser.error("--sets: give at least one normative set")
    for name in args.sets:
        try:
            load_normative(name)
        except ValueError as exc:
            parser.error(f"--sets: {exc}")
    try:
        score_definition(args.sets[0], args.mesh, args.model)
    except ValueError as exc:
        parser.error(str(exc))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    commit = start_run()
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows = []
    for label, (weights, tuned_on) in args.vectors.items():
        for name in args.sets:
            row = {
                "weights": label,
                "tuned on": tuned_on,
                "scored on": name,
                "tuned here": name == tuned_on,
                **score(weights, name, args.mesh, args.model),
            }
            rows.append(row)
            print(
                f"{label} at {name} ({row['speed [m/s]']:.2f} m/s): {row['outcome']}, "
                f"R² {row['R² overall']:.3f}, RMSE {row['RMSE overall [SD]']:.2f} SD "
                f"({row['wall [s]']:.0f} s)",
                flush=True,
            )
    write_table(args.out / "generalisation", rows, "Tuned weights at other walking speeds")
    plot(rows, args.out / "generalisation.png")
    summary = {
        **header(commit),
        "mesh": args.mesh,
        "model": args.model,
        "vectors": {k: {"solver_weights": w, "tuned_on": t} for k, (w, t) in args.vectors.items()},
        "wall_time_s": time.perf_counter() - t0,
        "rows": rows,
    }
    write_summary(args.out / "summary.json", summary)
    print(f"wall time {summary['wall_time_s'] / 60:.1f} min; tables in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
