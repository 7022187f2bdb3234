"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
from robotdata import example_robot_data_dir


@pytest.fixture(scope="session")
def erd_dir() -> Path:
    d = example_robot_data_dir()
    if d is None:
        pytest.fail("example-robot-data is not installed: pip install '.[test]'")
    return d
