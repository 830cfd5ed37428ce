"""The README's transcription-error table: ``gaittune validate --refine`` on the problem
of *Simulation of gait using a 3D musculoskeletal model* (a conference abstract of
Ackermann and van den Bogert's group: tracking plus activations squared, w = 1), its
rows written with the commit they ran on.

Each scheme is solved at each mesh (each finer mesh from the coarser solution) to a
scaled constraint violation of 1e-6, then again with as many intervals placed so that
each errs about equally (:func:`solver.transcription.refined_nodes`); each solution's
controls are integrated forward (:func:`solver.validation.validate`) and the mean
absolute end-state difference over the half cycle and per interval recorded. The
abstract's Table 1 gives 0.047 / 0.016 / 0.004 at 25 / 50 / 100 intervals.

    python studies/transcription_error.py --mesh 25,50,100 \\
        --scheme trapezoidal,hermite_simpson --json studies/results/transcription_error.json
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from benchmark_inner import checked_speed_and_json
from provenance import git_commit, header, write_summary

from solver.problem import ProblemConfig
from tuner.inner import interval_counts, scheme_names, validation_rows

#: The abstract's problem (its eq. 4 with w = 1).
WEIGHTS = "tracking=1,muscle_activity=1"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mesh", default="25,50,100", help="mesh intervals, comma-separated")
    parser.add_argument(
        "--scheme", default="trapezoidal,hermite_simpson", help="schemes, comma-separated"
    )
    parser.add_argument("--speed", type=float, default=1.2, help="imposed speed [m/s]")
    parser.add_argument("--json", default=None, help="write the rows here")
    args = parser.parse_args(argv)
    try:
        meshes, schemes = interval_counts(args.mesh), scheme_names(args.scheme)
    except ValueError as exc:
        parser.error(str(exc))
    try:
        ProblemConfig(intervals=min(meshes))
    except ValueError as exc:
        parser.error(f"--mesh: {exc}")
    speed = checked_speed_and_json(parser, args)
    commit = git_commit()
    rows = validation_rows(schemes, meshes, WEIGHTS, speed, None, 1e-6, 2000, True)
    summary = {**header(commit), "weights": WEIGHTS, "speed_m_s": speed, "rows": rows}
    if args.json:
        write_summary(Path(args.json), summary)
    ok = all(r["success"] and math.isfinite(r["end_state_difference"]) for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
