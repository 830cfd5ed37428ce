"""The caller's side of the OpenSim oracle: run a task in a fresh process.

Importing this module does not import OpenSim (nor CasADi).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def run_oracle(task: str, request: dict[str, Any]) -> dict[str, np.ndarray]:
    """Run one OpenSim task in a fresh process and return its arrays.

    Raises
    ------
    ValueError
        When OpenSim is not installed (the ``opensim`` extra) or the task fails.
    """
    with tempfile.TemporaryDirectory() as tmp:
        req, out = Path(tmp) / "request.json", Path(tmp) / "result.npz"
        req.write_text(json.dumps(request))
        env = {**os.environ, "PYTHONWARNINGS": "ignore"}
        proc = subprocess.run(
            [sys.executable, "-m", "solver.opensim_oracle", task, str(req), str(out)],
            capture_output=True,
            text=True,
            env=env,
            cwd=Path(__file__).resolve().parents[2],
        )
        if proc.returncode != 0:
            # The child's last line is its exception's message; the traceback above it
            # is OpenSim's (or ours) and says nothing a user can act on.
            lines = proc.stderr.strip().splitlines()
            tail = lines[-1] if lines else f"exit status {proc.returncode}"
            if "No module named 'opensim'" in proc.stderr:
                raise ValueError(
                    "OpenSim is not installed: pip install 'gaittune[opensim]' (opensim 4.6)"
                )
            raise ValueError(f"OpenSim oracle task {task!r} failed: {tail}")
        with np.load(out) as data:
            return {k: data[k] for k in data.files}
