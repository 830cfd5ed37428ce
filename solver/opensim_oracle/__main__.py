"""Entry point: ``python -m solver.opensim_oracle TASK REQUEST.json RESULT.npz``."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any

import numpy as np


def _tasks() -> dict[str, Callable[[dict[str, Any]], dict[str, np.ndarray]]]:
    from solver.opensim_oracle import exports, forces, kinematics, moco

    return {**kinematics.TASKS, **forces.TASKS, **moco.TASKS, **exports.TASKS}


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(
            "usage: python -m solver.opensim_oracle TASK REQUEST.json RESULT.npz", file=sys.stderr
        )
        return 2
    task, request_path, result_path = argv
    tasks = _tasks()
    if task not in tasks:
        print(f"unknown oracle task {task!r}; known: {sorted(tasks)}", file=sys.stderr)
        return 2
    with open(request_path) as f:
        request = json.load(f)
    # Any: numpy's stub would check the arrays against savez's own ``allow_pickle: bool``.
    result: dict[str, Any] = tasks[task](request)
    np.savez(result_path, **result)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
