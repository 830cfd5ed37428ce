"""Checks shared by the derived model options (toes, compliant Achilles): the script
reproduces the committed ``.osim`` and refuses a bad argument in one line, and the import
of that ``.osim`` reproduces the committed JSON and passes every row of the OpenSim check."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def check_derivation(
    tmp_path: Path, script: str, committed: Path, bad: list[str], message: str
) -> Path:
    """Run ``studies/<script>`` into ``tmp_path``; assert it writes ``committed``'s text
    and that ``bad`` arguments exit 2 with ``message``, writing nothing. Returns the file."""
    derive = [sys.executable, str(ROOT / "studies" / script)]
    out = tmp_path / committed.name
    subprocess.run([*derive, "--out", str(out)], check=True, capture_output=True, timeout=60)
    assert out.read_text() == committed.read_text()
    refused = subprocess.run(
        [*derive, "--out", str(tmp_path / "no.osim"), *bad],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert refused.returncode == 2 and message in refused.stderr
    assert not (tmp_path / "no.osim").exists()
    return out


def check_import_and_opensim(
    osim: Path, model_file: Path, row: str, locked: tuple[str, ...] = ()
) -> None:
    """The import of ``osim`` (with the ``locked`` coordinates welded) equals
    ``model_file`` and every check row passes, ``row`` (the option's own) among them.
    Needs OpenSim."""
    from test_importer import _same

    from solver.check import check_model, format_rows
    from solver.importer import import_model
    from solver.model import model_to_dict

    fresh = json.loads(json.dumps(model_to_dict(import_model(osim, locked=locked))))
    assert _same(fresh, json.loads(model_file.read_text())) == []
    rows = check_model(model_file, osim)
    assert row in [r.quantity for r in rows]
    assert all(r.passed for r in rows), format_rows(rows)
