"""Where a study's output comes from: the commit the script ran on.

Every script under ``studies/`` records it in its JSON, so that a figure in the README
can be traced to the code that produced it.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def git_commit() -> str:
    """The commit of the working tree the scripts run in, ``-dirty`` when tracked files are
    modified, ``unknown`` outside a git checkout."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


def start_run() -> str:
    """Set a run up: log lines to stdout with their time, Optuna's own lines quiet; return
    the commit it starts on (the tree may change while it runs)."""
    import logging
    import sys

    import optuna

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", stream=sys.stdout)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return git_commit()


def header(commit: str) -> dict[str, Any]:
    """What every study's summary starts with: the commit, the date, the machine."""
    return {
        "commit": commit,
        "date": time.strftime("%Y-%m-%d"),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }


def write_summary(path: Path, summary: Mapping[str, Any]) -> Path:
    """A study's summary as JSON (NaN where nothing was scored)."""
    path.write_text(json.dumps(summary, indent=1, default=float) + "\n")
    return path
