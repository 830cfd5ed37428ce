"""Score a predicted gait cycle against a normative set (Veerkamp et al. 2021, J Biomech).

The public entry point: it re-exports the names of the modules that hold the pipeline,
each step a small pure function, and holds the command line (:func:`cli_evaluate`).

1. :mod:`tuner.events` — :func:`heel_strike_time`: right heel strike, the onset of the
   right foot's stance after its longest swing. A stance (:func:`stance_spells`) is a
   spell of the vertical GRF above a contact threshold (in body weights) that reaches
   :data:`STANCE_LOAD_BW`, so a swing foot grazing the ground stays in swing; the onset
   is the threshold crossing. :func:`resample_periodic`: the cycle rotated to start at
   that instant and resampled (periodic linear interpolation) onto the normative grid
   (% of the gait cycle). :func:`gait_descriptors`: speed, stride, stance fraction.
2. :mod:`tuner.conventions` — the variable maps and signs between the model's
   coordinates and the normative variables (right leg), applied at the samples by
   :func:`model_signals`.
3. :mod:`tuner.curves` — :func:`predicted_curves`: model quantities mapped to the
   normative variables on the normative grid, in the normative units and clinical signs.
4. :mod:`tuner.metrics` — :func:`evaluate`: per variable the squared Pearson correlation
   with the normative mean (the paper's R²), the coefficient of determination and RMSE ÷
   the mean normative SD (the paper's RMSE in SD); per category and overall the means.
5. :mod:`tuner.figures` — :func:`plot_evaluation` and :func:`format_report`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping
from pathlib import Path

from solver.solution import STANDARD_GRAVITY, load_with_at_bounds
from tuner.conventions import (
    ANGLE_MAP,
    EXCITATION_MAP,
    GRF_MAP,
    MOMENT_MAP,
    PELVIS_TILT,
    POWER_MAP,
    TRANSLATION,
    model_signals,
)
from tuner.curves import PredictedCurves, predicted_curves
from tuner.events import (
    DEFAULT_THRESHOLD_BW,
    STANCE_LOAD_BW,
    GaitDescriptors,
    NotAWalkError,
    gait_descriptors,
    heel_strike_time,
    resample_periodic,
    stance_spells,
)
from tuner.figures import PLOT_SUFFIXES, format_report, plot_evaluation
from tuner.metrics import (
    NO_RMSE_CATEGORIES,
    CategoryScore,
    Metrics,
    VariableScore,
    evaluate,
    r2_determination,
    r2_pearson,
    rmse,
    rmse_in_sd,
    score_curves,
)
from tuner.normative import load_normative

__all__ = [
    "ANGLE_MAP",
    "DEFAULT_THRESHOLD_BW",
    "EXCITATION_MAP",
    "GRF_MAP",
    "MOMENT_MAP",
    "NO_RMSE_CATEGORIES",
    "PELVIS_TILT",
    "PLOT_SUFFIXES",
    "POWER_MAP",
    "STANCE_LOAD_BW",
    "STANDARD_GRAVITY",
    "TRANSLATION",
    "CategoryScore",
    "GaitDescriptors",
    "Metrics",
    "NotAWalkError",
    "PredictedCurves",
    "VariableScore",
    "cli_evaluate",
    "evaluate",
    "format_report",
    "gait_descriptors",
    "heel_strike_time",
    "model_signals",
    "plot_evaluation",
    "predicted_curves",
    "r2_determination",
    "r2_pearson",
    "resample_periodic",
    "rmse",
    "rmse_in_sd",
    "score_curves",
    "stance_spells",
]


def cli_evaluate(args: argparse.Namespace) -> int:
    """``gaittune evaluate SOLUTION [--normative NAME|FILE] [--plot FILE] [--json]``.

    Loads a :class:`~solver.solution.GaitCycle` ``.npz`` or a solution file (a half cycle
    is assembled), warns on stderr of each variable a solution records pinned at a bound,
    prints the metric table (or, with ``--json``, the flat dict) and optionally writes the
    figure. Bad input raises :class:`ValueError`, which the CLI turns into exit code 2.
    """
    cycle, at_bounds = load_with_at_bounds(args.solution)
    normative = load_normative(args.normative)
    if args.plot is not None and Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f"--plot must end in {' or '.join(PLOT_SUFFIXES)}: {args.plot}")
    try:
        metrics = evaluate(cycle, normative)
    except NotAWalkError as exc:
        raise ValueError(f"{args.solution}: not a walk: {exc}") from None
    # The optimum of a pinned variable is the bound's, not the criteria's: said before the
    # scores it shaped (on stderr, so that --json stays parseable).
    for pinned in at_bounds:
        print(f"warning: {args.solution}: {pinned}", file=sys.stderr)
    if args.json:
        flat: Mapping[str, float] = metrics.as_flat_dict()
        print(json.dumps(flat, indent=2))
    else:
        print(format_report(metrics))
    if args.plot is not None:
        written = plot_evaluation(cycle, normative, metrics, args.plot)
        if not args.json:
            print(f"wrote {written}")
    return 0
