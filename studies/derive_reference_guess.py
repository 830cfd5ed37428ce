"""Derive the built-in model's reference walking guess from Moco's example2DWalking.

Reads ``referenceCoordinates.sto`` (half a gait cycle of ``2D_gait.osim``, 0.47 s, a
predictive simulation of Falisse et al. 2019, shipped with opensim-core under the Apache
License 2.0) and writes ``solver/models/gait2d_guess.csv``: time [s] and the model's
coordinates [rad, m], with the source in its header. Only this script reads ``../shared``.

    python studies/derive_reference_guess.py [--source PATH] [--out PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SOURCE = (
    ROOT.parent / "shared" / "reference" / "moco-2d-walking" / "referenceCoordinates.sto"
)
DEFAULT_OUT = ROOT / "solver" / "models" / "gait2d_guess.csv"


def read_sto(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    header = lines[end + 1].split("\t")
    data = np.array(
        [
            [float(v) for v in line.split("\t") if v.strip()]
            for line in lines[end + 2 :]
            if line.strip()
        ]
    )
    return [h.strip() for h in header if h.strip()], data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--source", type=Path, default=DEFAULT_SOURCE)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    header, data = read_sto(args.source)
    names = ["time"] + [h.split("/")[-2] for h in header[1:]]
    comments = [
        "# gaittune reference walking guess for 2D_gait.osim (half a gait cycle)",
        "# source: opensim-core OpenSim/Examples/Moco/example2DWalking/referenceCoordinates.sto",
        "#   (Apache License 2.0): a predictive simulation (Falisse et al. 2019),",
        "#   simulated, not measured; an initial guess only, never a normative reference",
        "# units: time s; rotations rad; translations m (OpenSim signs)",
        "# written by studies/derive_reference_guess.py",
    ]
    rows = [",".join(names)] + [",".join(f"{v:.9g}" for v in row) for row in data]
    args.out.write_text("\n".join(comments + rows) + "\n")
    print(f"wrote {args.out}: {len(data)} rows, {len(names) - 1} coordinates")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
