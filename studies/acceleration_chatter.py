"""Whether a solved gait's joint accelerations alternate from point to point (ring).

The trapezoidal scheme constrains q̇ₖ₊₁ − q̇ₖ = h (q̈ₖ + q̈ₖ₊₁) / 2: only the sum of two
neighbouring points' accelerations. It is A-stable but not L-stable (its stability
function tends to −1 for an ever stiffer mode: Hairer & Wanner 1996, *Solving Ordinary
Differential Equations II*, Springer, §IV.3), so a stiff mode such as the foot's contact
is not damped but flips sign from one point to the next. Hermite–Simpson (the three-stage
Lobatto IIIA method) does not damp it either: its stability function tends to +1 at the
mesh nodes. Radau IIA (``radau2``, ``radau3``) is L-stable: it damps such a mode.
Solves ``cot`` alone cold from the reference walk with each ``--config SCHEME:INTERVALS``
and gives, per solve, the IPOPT iterations, the ``cot`` reached, per coordinate two
measures of roughness over the points (:func:`ringing_index`, 1 for a pure alternation,
√3/2 for uncorrelated noise, about 0 for a smooth curve; :func:`sign_change_share`, 1,
2/3 and about 0), the ringing index over the mesh nodes alone (evenly spaced on a
uniform mesh for every scheme) and the largest |q̈| [rad/s², m/s² for the pelvis
translations], and the transcription's error: the solution's controls integrated forward
from its first state (:func:`solver.validation.validate`), the mean absolute end-state
difference over the half cycle and per interval.

    python studies/acceleration_chatter.py --config trapezoidal:50 \\
        --config hermite_simpson:25 --json studies/results/acceleration_chatter.json
    python studies/acceleration_chatter.py --config trapezoidal:50 --config radau2:25 \\
        --config hermite_simpson:25 --config radau3:17 \\
        --json studies/results/acceleration_chatter_schemes.json
    python studies/acceleration_chatter.py --config trapezoidal:50 --config radau2:25 \\
        --config hermite_simpson:25 --config radau3:17 --metabolic bhargava2004 \\
        --json studies/results/acceleration_chatter_schemes_smoothed.json
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from benchmark_inner import add_metabolic_argument, checked_speed_and_json
from provenance import git_commit, header, write_summary

from solver import guess as guesses
from solver.criteria import validate_weights
from solver.problem import ProblemConfig, get_problem, solve
from solver.solving import NonFiniteSolutionError
from solver.validation import validate
from tuner.inner import targets
from tuner.normative import load_normative

DEFAULT_CONFIGS = ("trapezoidal:50", "hermite_simpson:25")


def ringing_index(values: np.ndarray) -> float:
    """mean |Δ²v| / (2 mean |Δv|) over a sequence of points (dimensionless): 1 for a pure
    alternation (a, −a, a, …), 0 for a straight line, about h ω / 2 for a sine of angular
    frequency ω sampled every h (0 when v does not change)."""
    v = np.asarray(values, float)
    first = np.mean(np.abs(np.diff(v)))
    return float(np.mean(np.abs(np.diff(v, 2))) / (2.0 * first)) if first > 0 else 0.0


def sign_change_share(values: np.ndarray) -> float:
    """The share of consecutive changes Δvₖ, Δvₖ₊₁ of opposite sign (dimensionless): 1 for a
    pure alternation, 2/3 for uncorrelated noise (the middle of three independent values
    is their largest or smallest), 0 for a monotone sequence; ``nan`` for fewer than three
    values."""
    d = np.diff(np.asarray(values, float))
    return float(np.mean(d[1:] * d[:-1] < 0)) if d.size > 1 else float("nan")


def accelerations(controls: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The q̈ rows of a solution's controls [SI] by coordinate (``qddot:<name>``)."""
    return {n.split(":", 1)[1]: controls[i] for i, n in enumerate(names) if n.startswith("qddot:")}


def scheme_and_mesh(text: str) -> ProblemConfig:
    """``SCHEME:INTERVALS`` as a configuration's scheme and mesh (``argparse`` type)."""
    scheme, _, intervals = text.partition(":")
    try:
        return ProblemConfig(intervals=int(intervals), scheme=scheme)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: SCHEME:INTERVALS ({exc})") from None


def main(argv: list[str] | None = None) -> int:
    """Solve ``cot`` alone with every configuration and print (and with ``--json``
    write) the iterations, the ``cot`` and each coordinate's ringing."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--config",
        type=scheme_and_mesh,
        action="append",
        default=[],
        metavar="SCHEME:INTERVALS",
        help="a scheme and mesh to solve with (repeatable; default "
        f"{' and '.join(DEFAULT_CONFIGS)})",
    )
    parser.add_argument(
        "--speed", type=float, default=1.2, help="imposed speed [m/s] (default %(default)s)"
    )
    parser.add_argument("--json", default=None, help="write the solves here")
    add_metabolic_argument(parser)
    parser.set_defaults(metabolic="bhargava2004_epigraph")
    args = parser.parse_args(argv)
    configs = args.config or [scheme_and_mesh(c) for c in DEFAULT_CONFIGS]
    if len(set(configs)) < len(configs):
        parser.error("--config: each scheme and mesh once")
    speed = checked_speed_and_json(parser, args)
    commit = git_commit()
    normative = load_normative()
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for config in configs:
        problem = get_problem(dataclasses.replace(config, metabolic_model=args.metabolic))
        label = f"{config.scheme} {config.intervals}"
        try:
            s = solve(
                problem,
                validate_weights({"cot": 1.0}),
                guesses.from_reference(problem, speed),
                speed,
                *targets(problem, normative),
            )
        except NonFiniteSolutionError as exc:
            # A result, as a trial records it: the other configurations still run.
            rows.append(
                {
                    "scheme": config.scheme,
                    "intervals": config.intervals,
                    "success": False,
                    "status": exc.status,
                    "iterations": exc.iterations,
                }
            )
            print(f"{label}: {exc}", flush=True)
            continue
        _, _, _, controls = problem.unpack(s.variables, speed)
        qdd = accelerations(controls, problem.layout.control_names)
        ringing = {k: ringing_index(v) for k, v in qdd.items()}
        signs = {k: sign_change_share(v) for k, v in qdd.items()}
        # At the nodes alone the spacing is even for every scheme (Radau IIA's stages are
        # not: an even curve would read as rough over all its points).
        nodes = problem.transcription.mesh_points
        at_nodes = {k: ringing_index(v[nodes]) for k, v in qdd.items()}
        check = validate(problem, s)
        rows.append(
            {
                "scheme": config.scheme,
                "intervals": config.intervals,
                "points": problem.n_points,
                "success": s.success,
                "status": s.status,
                "iterations": s.iterations,
                "cot": s.criteria["cot"],
                "objective": s.objective,
                "ringing_index": ringing,
                "median_ringing_index": float(np.median(list(ringing.values()))),
                "sign_change_share": signs,
                "median_sign_change_share": float(np.median(list(signs.values()))),
                "max_abs_qddot": {k: float(np.max(np.abs(v))) for k, v in qdd.items()},
                "node_ringing_index": at_nodes,
                "median_node_ringing_index": float(np.median(list(at_nodes.values()))),
                "end_state_difference": check.mean_abs_difference,
                "end_state_difference_by_group": check.by_group,
                "per_interval_difference": check.per_interval,
            }
        )
        print(
            f"{label}: {s.status}, {s.iterations} iterations, cot {s.criteria['cot']:.5f}; "
            f"ringing median {rows[-1]['median_ringing_index']:.2f}, sign changes median "
            f"{rows[-1]['median_sign_change_share']:.2f}, at the nodes "
            f"{rows[-1]['median_node_ringing_index']:.2f}; forward integration: end state "
            f"{check.mean_abs_difference:.3g}, per interval {check.per_interval:.3g}  "
            f"({time.perf_counter() - t0:.0f} s so far)",
            flush=True,
        )
    if args.json:
        write_summary(
            Path(args.json),
            {
                **header(commit),
                "speed_m_s": speed,
                "metabolic_model": args.metabolic,
                "max_abs_qddot_unit": "rad/s² (pelvis_tx, pelvis_ty: m/s²)",
                "solves": rows,
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
