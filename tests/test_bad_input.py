"""Every bad input a user can give the command line: one line naming the input and what
is wrong, a non-zero exit, nothing written, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gaits import smallest_cycle

from solver.solution import save


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    out = {"empty": tmp_path / "empty.npz", "text": tmp_path / "notes.npz"}
    out["empty"].write_bytes(b"")
    out["text"].write_text("time,hip\n0,1\n")
    whole = save(smallest_cycle(), tmp_path / "whole.npz")
    out["truncated"] = tmp_path / "truncated.npz"
    out["truncated"].write_bytes(whole.read_bytes()[:200])
    out["npy"] = tmp_path / "array.npy"
    np.save(out["npy"], np.zeros(3))
    # A solution file without its format version: a cycle plus the solution's summary.
    with np.load(whole) as data:
        payload = {k: data[k] for k in data.files}
    out["unversioned"] = tmp_path / "unversioned.npz"
    np.savez(out["unversioned"], **payload, solution_json=np.array("{}"))
    out["osim"] = tmp_path / "model.osim"
    out["osim"].write_text("this is not a model\n")
    out["folder"] = tmp_path / "sets"
    out["folder"].mkdir()
    return out


CASES = [
    (("evaluate", "{empty}"), "empty.npz is empty, not a gait cycle .npz file"),
    (("evaluate", "{truncated}"), "truncated.npz is a truncated or corrupt .npz archive"),
    (("evaluate", "{npy}"), "array.npy holds a single .npy array"),
    (("evaluate", "{text}"), "notes.npz is not a NumPy .npz archive"),
    (("solve", "--mesh", "10", "--guess", "{empty}", "--out", "{out}"), "empty.npz is empty"),
    (
        ("solve", "--mesh", "10", "--guess", "{unversioned}", "--out", "{out}"),
        "without its format version",
    ),
    (("evaluate", "{unversioned}", "--normative", "{folder}"), "sets is a folder, not a CSV file"),
    (("validate", "--mesh", "10", "--speed", "0"), "speed must be within 0.4–2.5 m/s, got 0.0"),
    # Nothing to validate was an exit 0 with no solve.
    (("validate", "--mesh", ","), "--mesh: at least one interval count"),
    (("validate", "--scheme", ","), "--scheme: among trapezoidal, hermite_simpson"),
    (("model", "import", "{osim}", "-o", "{out}/m.json"), "model.osim is not an OpenSim model"),
    (("solve", "--weights", "cot=1,cot=2", "--out", "{out}"), "'cot' is given twice"),
    (
        ("solve", "--weights", "cot=1e308", "--out", "{out}"),
        "weight of 'cot' is 1e+308, over 1e+12",
    ),
]


@pytest.mark.parametrize(
    ("args", "message"), CASES, ids=[" ".join(c[0][:2]) + f" {i}" for i, c in enumerate(CASES)]
)
def test_one_line_and_a_non_zero_exit(
    args: tuple[str, ...], message: str, files: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    names = {k: str(v) for k, v in files.items()} | {"out": str(out)}
    run = subprocess.run(
        [sys.executable, "-m", "tuner.cli", *(a.format(**names) for a in args)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert lines[-1].startswith("gaittune: error: ") and message in lines[-1], run.stderr
    assert "Traceback" not in run.stderr and "allow_pickle" not in run.stderr
    assert not out.exists(), "nothing is written"


def test_validate_exits_non_zero_when_a_solve_fails(tmp_path: Path) -> None:
    run = subprocess.run(
        [
            sys.executable, "-m", "tuner.cli", "validate", "--mesh", "10",
            "--scheme", "trapezoidal", "--max-iterations", "1",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 1, run.stdout + run.stderr
    assert "trapezoidal at 10 intervals did not converge: Maximum_Iterations_Exceeded" in run.stdout
