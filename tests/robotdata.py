"""Where example-robot-data's URDFs are installed (it has no Python module)."""

from __future__ import annotations

import importlib.util
import site
import sys
import sysconfig
from pathlib import Path
from types import ModuleType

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


def loadable_example_robots(mimic: bool = True) -> list:
    """A pytest parameter (the model, id the file name) for every example-robot-data URDF
    that urdfdyn loads, its warnings silenced (the refused URDFs are asserted in
    test_pinocchio_oracle)."""
    import warnings

    import pytest

    import urdfdyn

    params = []
    for path in example_robot_urdfs():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
                params.append(pytest.param(urdfdyn.load(path, mimic=mimic), id=path.name))
        except urdfdyn.UrdfError:
            continue
    return params


def panda_traj_generator() -> ModuleType:
    """robots/make_panda_traj.py (the script that writes the Panda trajectories), imported
    once."""
    name = "urdfdyn_robots_make_panda_traj"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROBOTS / "make_panda_traj.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]
