from __future__ import annotations

import importlib.util

import pytest

from solver.model import Model, load_model


def opensim_available() -> bool:
    return importlib.util.find_spec("opensim") is not None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # The cross-checks need the opensim extra; CI installs it, so there they always run.
    if opensim_available():
        return
    skip = pytest.mark.skip(reason="needs the opensim extra: pip install 'gaittune[opensim]'")
    for item in items:
        if "opensim" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def model() -> Model:
    return load_model()
