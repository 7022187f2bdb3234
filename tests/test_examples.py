"""Each script in examples/ runs to completion (its own assertions pass) in a few seconds."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = {
    "planar_pendulum.py": ([], "max |λ − closed form|"),
    "spherical_pendulum.py": ([], "lambda vs (m/l^2)(g.x + |x'|^2)"),
    "rolling_disk.py": ([], "not involutive"),
    "four_bar.py": ([], "max |qdd - prescribed|"),
    "parallel_3x2.py": ([], "max |qdd - prescribed|"),
    # headless: the PNG needs matplotlib (the bench extra); the test must not
    "hybrid_force_control.py": (["--no-plot"], "force error"),
}


def test_every_example_is_listed():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(SCRIPTS)


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_example_runs(script):
    args, expected = SCRIPTS[script]
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout}\n{proc.stderr}"
    assert expected in proc.stdout, f"{script}: expected {expected!r} in its output"
    assert "wrote" not in proc.stdout  # --no-plot writes nothing
