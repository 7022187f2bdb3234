"""Where example-robot-data's URDFs are installed (it has no Python module)."""

from __future__ import annotations

import site
import sysconfig
from pathlib import Path

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def example_robot_data_dir() -> Path | None:
    """The robots/ folder that example-robot-data installs (it has no Python module)."""
    roots = [sysconfig.get_paths()["purelib"], *site.getsitepackages()]
    for root in roots:
        d = Path(root) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    return None


def example_robot_urdfs() -> list[Path]:
    d = example_robot_data_dir()
    return sorted(d.rglob("*.urdf")) if d else []
