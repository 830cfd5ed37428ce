"""The ankle and push-off of the predicted gaits (issue 11, item 5): what the foot's
geometry does to them.

In every prediction the ankle lands dorsiflexed with no plantarflexion after heel strike,
push-off plantarflexion stays short of the normative one and stance ends early. The
model's heel sphere sits 13 mm behind the ankle joint, where a human heel's contact lies
several centimetres behind it: without that lever the ground force at heel strike cannot
plantarflex the foot (the heel rocker). This script solves, on a base model
(``--model``), its heel spheres moved back by each of ``--heel-shifts`` (their bottom at
the same height) and, on a model with toe joints (``gait2d_toes``), with each of
``--toe-stiffness`` as the mtp springs' stiffness [N·m/rad] and ``--toe-viscosity`` as
their viscosity [N·m·s/rad], with ``cot`` alone and with each ``--weights`` vector (the
NLP's weights, as a study stores them in ``solver_weight/*``; ``cot`` by ``--metabolic``),
and prints for each: overall R², the ankle's R², its angle at heel strike, the
plantarflexion after it (the first 15 % of the cycle), the push-off peak (40–75 %),
stance, the pelvis's vertical excursion, the vertical GRF peak, the powers' R² and the
toes' range of motion.

    python studies/ankle.py --model gait2d_locked_lumbar --heel-shifts 0,0.03,0.045 \\
        --weights cot=0.539,muscle_activity=1.637,head_stability=0.0523,\\
impact=8.81e-5,knee_ligament=160.8 \\
        --json studies/results/ankle.json
    python studies/ankle.py --model gait2d_toes --heel-shifts 0 --toe-stiffness 10,25,100 \\
        --weights cot=0.545,muscle_activity=1.54,head_stability=0.0639,\\
impact=0.000231,knee_ligament=128.5 --json studies/results/toes.json
    python studies/ankle.py --model gait2d --heel-shifts 0 --weights (the same) \\
        --json studies/results/toes_rigid.json
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from heel_strike import HEELS, Variant, modified_model
from records import add_metabolic_argument, vertical_grf_peak_bw, write_record

from solver import guess as guesses
from solver.model import load_model, model_file
from solver.problem import ProblemConfig, get_problem, solve
from solver.solution import GaitSolution
from tuner.evaluation import NotAWalkError, evaluate, predicted_curves
from tuner.inner import parse_weights
from tuner.normative import load_normative

SPEED_M_S = 1.2
ANKLE = "ankle_dorsiflexion"


def ankle_figures(solution: GaitSolution) -> dict[str, Any]:
    """Agreement and the ankle's landmarks of one solution (``None`` values when it does
    not walk)."""
    normative = load_normative()
    cycle = solution.cycle
    row: dict[str, Any] = {
        "success": solution.success,
        "iterations": solution.iterations,
        "grf_vertical_peak_bw": vertical_grf_peak_bw(cycle),
        "pelvis_height_range_cm": float(
            100 * np.ptp(cycle.coordinates[:, cycle.coordinate_index("pelvis_ty")])
        ),
        "at_bounds": list(solution.at_bounds),
    }
    toes = [n for n in cycle.coordinate_names if n.startswith("mtp_angle")]
    if toes:
        mtp = np.degrees(cycle.coordinates[:, cycle.coordinate_index(toes[0])])
        row["toe_extension_range_deg"] = [float(mtp.min()), float(mtp.max())]
    try:
        metrics = evaluate(cycle, normative)
    except NotAWalkError as exc:
        return row | {"not_a_walk": str(exc)}
    curves = predicted_curves(cycle, normative, threshold_bw=metrics.threshold_bw)
    ankle = curves.curve(ANKLE)
    grid = curves.grid
    early, push = (grid <= 15.0), (grid >= 40.0) & (grid <= 75.0)
    k = normative.index(ANKLE)
    return row | {
        "r2_overall": metrics.r2_overall,
        "rmse_sd_overall": metrics.rmse_sd_overall,
        "r2": {c.category: c.r2 for c in metrics.categories},
        "r2_ankle": metrics.variable(ANKLE).r2,
        "ankle_at_heel_strike_deg": float(ankle[0]),
        "plantarflexion_after_heel_strike_deg": float(ankle[0] - ankle[early].min()),
        "push_off_peak_deg": float(ankle[push].min()),
        "normative_ankle_at_heel_strike_deg": float(normative.mean[k][0]),
        "normative_plantarflexion_after_heel_strike_deg": float(
            normative.mean[k][0] - normative.mean[k][early].min()
        ),
        "normative_push_off_peak_deg": float(normative.mean[k][push].min()),
        "stance_fraction": metrics.gait.stance_fraction,
    }


def _floats_or_none(text: str | None, option: str, positive: bool) -> list[float | None]:
    """The comma-separated values of an option, or ``[None]`` (unchanged) without it.

    Raises
    ------
    ValueError
        A value that is not a number, or not positive (``positive``) / negative.
    """
    if not text:
        return [None]
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option} wants numbers separated by commas, got {text!r}") from None
    if any(not (v > 0 if positive else v >= 0) for v in values):
        raise ValueError(f"{option} values must be {'positive' if positive else '≥ 0'}")
    return list(values)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mesh", type=int, default=50)
    parser.add_argument("--model", default="gait2d_locked_lumbar")
    parser.add_argument("--heel-shifts", default="0,0.03", help="posterior shifts [m]")
    parser.add_argument(
        "--toe-stiffness", default=None, help="mtp spring stiffnesses [N·m/rad], as 10,25"
    )
    parser.add_argument("--toe-viscosity", default=None, help="mtp spring viscosities")
    parser.add_argument("--weights", action="append", default=[], type=parse_weights)
    add_metabolic_argument(parser)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    base = model_file(args.model)
    springs = [k.name for k in load_model(base).springs]
    if (args.toe_stiffness or args.toe_viscosity) and not springs:
        parser.error(f"--toe-stiffness/--toe-viscosity: model {args.model} has no toe springs")
    try:
        shifts = [float(v) for v in args.heel_shifts.split(",")]
    except ValueError:
        parser.error(f"--heel-shifts wants numbers separated by commas, got {args.heel_shifts!r}")
    try:
        stiffnesses = _floats_or_none(args.toe_stiffness, "--toe-stiffness", positive=True)
        viscosities = _floats_or_none(args.toe_viscosity, "--toe-viscosity", positive=False)
    except ValueError as exc:
        parser.error(str(exc))
    weight_sets = [{"cot": 1.0}, *args.weights]
    rows = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="gaittune-ankle-") as tmp:
        for shift, stiffness, viscosity in itertools.product(shifts, stiffnesses, viscosities):
            spring: dict[str, Any] = {}
            label = f"heel_back_{1000 * shift:.0f}mm"
            if stiffness is not None:
                spring["stiffness"] = stiffness
                label += f"_k{stiffness:g}"
            if viscosity is not None:
                spring["viscosity"] = viscosity
                label += f"_c{viscosity:g}"
            variant = Variant(
                label,
                "geometry",
                f"heel spheres {1000 * shift:.0f} mm more posterior, toe springs {spring}",
                contacts={h: {"shift_location": (-shift, 0.0)} for h in HEELS} if shift else {},
                springs=dict.fromkeys(springs, spring) if spring else {},
            )
            path = modified_model(variant, Path(tmp), base)
            problem = get_problem(
                ProblemConfig(intervals=args.mesh, model_path=path, metabolic_model=args.metabolic)
            )
            start = guesses.from_reference(problem, SPEED_M_S)
            for weights in weight_sets:
                solution = solve(problem, weights, start, SPEED_M_S)
                row = {
                    "variant": variant.label,
                    "heel_shift_m": shift,
                    "toe_spring": spring,
                    "weights": weights,
                }
                row |= ankle_figures(solution)
                rows.append(row)
                print(
                    f"{variant.label:<24} {','.join(weights):<40.40} "
                    f"it {row['iterations']:5d}  R² {row.get('r2_overall', float('nan')):.3f}  "
                    f"ankle R² {row.get('r2_ankle', float('nan')):.2f}  at HS "
                    f"{row.get('ankle_at_heel_strike_deg', float('nan')):5.1f}°  PF after HS "
                    f"{row.get('plantarflexion_after_heel_strike_deg', float('nan')):4.1f}°  "
                    f"push-off {row.get('push_off_peak_deg', float('nan')):6.1f}°  stance "
                    f"{100 * row.get('stance_fraction', float('nan')):4.1f} %  pelvis "
                    f"{row['pelvis_height_range_cm']:.1f} cm  vGRF "
                    f"{row['grf_vertical_peak_bw']:.2f} BW  powers "
                    f"{row.get('r2', {}).get('powers', float('nan')):.2f}  toes "
                    f"{row.get('toe_extension_range_deg', '-')}",
                    flush=True,
                )
    wall = time.perf_counter() - t0
    print(f"wall time {wall:.0f} s")
    if args.json is not None:
        write_record(
            args.json,
            "rows",
            rows,
            mesh=args.mesh,
            model=args.model,
            metabolic_model=args.metabolic,
            speed_m_s=SPEED_M_S,
            wall_time_s=wall,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
