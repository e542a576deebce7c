"""Test-suite configuration: tests marked ``slow`` run only when asked for.

``make test`` (and CI) runs the default selection; ``pytest -m slow`` runs the
long ones (full training, the 10^6-step soak, big sweeps).
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="slow: opt in with `pytest -m slow`")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
