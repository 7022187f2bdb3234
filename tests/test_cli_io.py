"""Where the ``urdfdyn`` executable reads from and writes to: ``-o`` on symlinks, FIFOs and
devices; inputs from pipes and ``-``; huge inputs whose results overflow; the text and JSON
of ``validate`` when a quantity does not apply. Driven through subprocess like test_cli.py."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import stat
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest
from robotdata import example_robot_data_dir
from test_cli import ROBOTS, _exe, one_error_line, run

import urdfdyn
from urdfdyn import trajectory

PLANAR = ROBOTS / "planar_2dof.urdf"
TRAJ = "t,q_joint1,q_joint2\n0,0,0\n0.1,0.1,0.2\n0.2,0.3,0.1\n0.3,0.4,0.0\n"
TORQUES = "t,tau_joint1,tau_joint2\n0,0,0\n0.1,1,0\n0.2,0,1\n"


@pytest.fixture
def traj(tmp_path: Path) -> Path:
    p = tmp_path / "traj.csv"
    p.write_text(TRAJ, encoding="utf-8")
    return p


@pytest.fixture
def reference(traj: Path) -> str:
    """The torques of TRAJ written to stdout (a pipe): what every -o target must receive."""
    return run("inverse", PLANAR, traj, check_rc=0).out


def run_with_pipe(data: str, *args, stdin=None) -> subprocess.CompletedProcess:
    """Run urdfdyn with a pipe's read end as /dev/fd/N (``args`` use '{fd}'), as bash's
    ``<(cmd)`` does; ``data`` is written from a thread."""
    r, w = os.pipe()

    def feed() -> None:
        with os.fdopen(w, "wb") as f:
            try:
                f.write(data.encode("utf-8"))
            except BrokenPipeError:
                pass

    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    try:
        argv = [str(a).replace("{fd}", f"/dev/fd/{r}") for a in args]
        proc = subprocess.run(
            [_exe(), *argv], capture_output=True, pass_fds=(r,), timeout=120, input=stdin
        )
    finally:
        os.close(r)
        writer.join(timeout=10)
    proc.out = proc.stdout.decode("utf-8")
    proc.err = proc.stderr.decode("utf-8")
    return proc


# --- 1. -o: symlinks, FIFOs, devices, empty names --------------------------------------------


def test_output_through_a_symlink_writes_its_target(tmp_path, traj, reference):
    (tmp_path / "data").mkdir()
    target = tmp_path / "data" / "real.csv"
    target.write_text("old\n", encoding="utf-8")
    target.chmod(0o640)
    link = tmp_path / "link.csv"
    link.symlink_to(os.path.join("data", "real.csv"))
    run("inverse", PLANAR, traj, "-o", link, check_rc=0)
    assert link.is_symlink(), "-o replaced the symlink instead of writing its target"
    assert target.read_text(encoding="utf-8") == reference, "the symlink's target content"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640, "the target keeps its permissions"
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["real.csv"], "temp files"


def test_output_through_a_dangling_symlink_creates_its_target(tmp_path, traj, reference):
    link = tmp_path / "link.csv"
    link.symlink_to("new.csv")
    run("inverse", PLANAR, traj, "-o", link, check_rc=0)
    assert link.is_symlink()
    assert (tmp_path / "new.csv").read_text(encoding="utf-8") == reference


def test_failed_run_leaves_a_symlink_target_untouched(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old\n", encoding="utf-8")
    link = tmp_path / "link.csv"
    link.symlink_to("real.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q_joint1,q_joint2\n0,0,0\n0.1,abc,0\n0.2,0,0\n", encoding="utf-8")
    one_error_line(run("inverse", PLANAR, bad, "-o", link), "line 3", "q_joint1")
    assert link.is_symlink() and target.read_text(encoding="utf-8") == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "link.csv", "real.csv"]


@pytest.mark.parametrize("command", ["inverse", "forward"])
def test_output_to_a_fifo_is_written_into_it(tmp_path, traj, command):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []

    def read() -> None:
        with open(fifo, "rb") as f:
            got.append(f.read())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if command == "inverse":
        args = ("inverse", PLANAR, traj)
    else:
        (tmp_path / "tau.csv").write_text(TORQUES, encoding="utf-8")
        args = ("forward", PLANAR, tmp_path / "tau.csv", "--q0", "0", "0")
    run(*args, "-o", fifo, check_rc=0)
    reader.join(timeout=30)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode), "-o replaced the FIFO by a regular file"
    assert got and got[0].decode("utf-8") == run(*args, check_rc=0).out, "what the FIFO got"


def test_output_to_dev_null(traj):
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    # Guard: an implementation that would rename a file over /dev/null (which, run as root,
    # replaces the device) fails here, before the executable is run.
    target, atomic = trajectory._output_target("/dev/null")
    assert (target, atomic) == ("/dev/null", False), "/dev/null must be written directly"
    proc = run("inverse", PLANAR, traj, "-o", "/dev/null", check_rc=0)
    assert proc.out == "" and proc.err == ""
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode), "/dev/null is no longer a device"
    assert not [p for p in os.listdir("/dev") if p.startswith(".null.")], "temp file in /dev"


@pytest.mark.parametrize("command", ["inverse", "forward"])
def test_empty_output_name_is_an_error_naming_the_option(tmp_path, traj, command):
    (tmp_path / "tau.csv").write_text(TORQUES, encoding="utf-8")
    args = (("inverse", PLANAR, traj) if command == "inverse"
            else ("forward", PLANAR, tmp_path / "tau.csv", "--q0", "0", "0"))
    line = one_error_line(run(*args, "-o", "", cwd=tmp_path), "-o/--output", "empty")
    assert ".tmp" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tau.csv", "traj.csv"]


def test_atomic_output_rejects_an_empty_name():
    with pytest.raises(urdfdyn.TrajectoryError, match="empty"):
        with trajectory.atomic_output(""):
            pass


# --- 2. inputs from pipes and '-' ------------------------------------------------------------


@pytest.mark.parametrize("how", ["dash", "dev_stdin", "fd"])
def test_inverse_reads_a_pipe(how, reference):
    if how == "fd":
        proc = run_with_pipe(TRAJ, "inverse", PLANAR, "{fd}")
    else:
        name = "-" if how == "dash" else "/dev/stdin"
        proc = run("inverse", PLANAR, name, input=TRAJ.encode("utf-8"))
    assert proc.returncode == 0, proc.err
    assert proc.out == reference, "torques of the trajectory read from a pipe"


def test_inverse_pipe_with_small_chunks_and_closed_chain():
    crank = (ROBOTS / "four_bar_crank.csv").read_text(encoding="utf-8")
    args = ("inverse", ROBOTS / "four_bar.urdf", "--constraints", ROBOTS / "four_bar.json",
            "--chunk-rows", "7")
    ref = run(*args[:2], ROBOTS / "four_bar_crank.csv", *args[2:], check_rc=0).out
    proc = run(*args[:2], "-", *args[2:], input=crank.encode("utf-8"))
    assert proc.returncode == 0, proc.err
    assert proc.out == ref


def test_errors_from_a_pipe_name_the_input():
    bad = "t,q_joint1,q_joint2\n0,0,0\n0.1,x,0\n0.2,0,0\n"
    line = one_error_line(run("inverse", PLANAR, "-", input=bad.encode()), "<stdin>", "line 3")
    assert "stdout" not in line
    proc = run_with_pipe(bad, "inverse", PLANAR, "{fd}")
    one_error_line(proc, "/dev/fd/", "line 3", "'x' is not a number")


def test_forward_reads_a_pipe(tmp_path):
    (tmp_path / "tau.csv").write_text(TORQUES, encoding="utf-8")
    ref = run("forward", PLANAR, tmp_path / "tau.csv", "--q0", "0", "0", check_rc=0).out
    proc = run_with_pipe(TORQUES, "forward", PLANAR, "{fd}", "--q0", "0", "0")
    assert proc.returncode == 0, proc.err
    assert proc.out == ref
    proc = run("forward", PLANAR, "-", "--q0", "0", "0", input=TORQUES.encode())
    assert proc.returncode == 0, proc.err
    assert proc.out == ref


def test_urdf_from_a_pipe():
    urdf = PLANAR.read_text(encoding="utf-8")
    proc = run_with_pipe(urdf, "info", "{fd}")
    assert proc.returncode == 0, proc.err
    assert "DoF 2" in proc.out


def test_validate_reads_a_pipe(traj):
    pytest.importorskip("pinocchio")
    ref = run("validate", PLANAR, traj, "--json", check_rc=0)
    proc = run("validate", PLANAR, "-", "--json", input=TRAJ.encode())
    assert proc.returncode == 0, proc.err
    a, b = json.loads(ref.out), json.loads(proc.out)
    assert a["quantities"] == b["quantities"]


def test_read_trajectory_from_a_file_descriptor(traj):
    model = urdfdyn.load(PLANAR)
    ref = trajectory.read_trajectory(traj, model)
    r, w = os.pipe()
    os.write(w, TRAJ.encode())
    os.close(w)
    try:
        got = trajectory.read_trajectory(f"/dev/fd/{r}", model, chunk_rows=2)
    finally:
        os.close(r)
    for name in ("q", "qd", "qdd"):
        assert np.array_equal(getattr(got, name), getattr(ref, name)), name
    assert got.layout.path == f"/dev/fd/{r}"


# --- 4. huge inputs: no non-finite cell is ever written --------------------------------------


@pytest.mark.parametrize("text, line", [
    ("t,q_joint1,q_joint2\n0,0,0\n0.1,0,0\n0.2,0,0\n0.3,1e200,0\n0.4,0,0\n", 4),
    ("q_joint1,q_joint2,qd_joint1,qd_joint2,qdd_joint1,qdd_joint2\n"
     "0,0,0,0,0,0\n0,0,1e200,0,0,0\n", 3),
    # The derivatives themselves overflow (the one-sided formula of row 1 reaches row 3).
    ("t,q_joint1,q_joint2\n0,0,0\n0.1,0,0\n0.2,-1.7e308,0\n0.3,1.7e308,0\n0.4,0,0\n", 2),
])
def test_inverse_huge_inputs_are_an_error(tmp_path, text, line):
    p = tmp_path / "huge.csv"
    p.write_text(text, encoding="utf-8")
    out = tmp_path / "out.csv"
    err = one_error_line(run("inverse", PLANAR, p, "-o", out), "huge.csv", f"line {line}:",
                         "not finite")
    assert "RuntimeWarning" not in err
    assert not out.exists(), "no partial -o file"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["huge.csv"]


@pytest.mark.parametrize("row", [1, 2])
def test_forward_huge_torque_is_an_error(tmp_path, row):
    rows = [["0", "0", "0"], ["0.1", "0", "0"], ["0.2", "0", "0"]]
    # Row 1: the step after it diverges; row 2 (the last): its qdd overflows.
    rows[row][1] = "1e300" if row == 1 else "1.7e308"
    p = tmp_path / "tau.csv"
    p.write_text("t,tau_joint1,tau_joint2\n" + "".join(",".join(r) + "\n" for r in rows))
    out = tmp_path / "out.csv"
    err = one_error_line(run("forward", PLANAR, p, "--q0", "0", "0", "-o", out), "tau.csv",
                         "non-finite", "--substeps", "torque", "t = 0.")
    assert "RuntimeWarning" not in err
    assert not out.exists()


def test_read_trajectory_derived_overflow_names_the_line(tmp_path):
    p = tmp_path / "huge.csv"
    p.write_text("t,q_joint1,q_joint2\n0,0,0\n0.1,0,0\n0.2,0,0\n0.3,0,-1.7e308\n"
                 "0.4,0,1.7e308\n0.5,0,0\n0.6,0,0\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning either
        with pytest.raises(urdfdyn.TrajectoryError,
                           match=r"huge\.csv: line 2: the derived qdd_joint2 is not finite"):
            trajectory.read_trajectory(p, urdfdyn.load(PLANAR), chunk_rows=2)


# --- 3. validate: quantities that do not apply, alignment, strict JSON -----------------------


def _romeo() -> Path:
    pytest.importorskip("pinocchio")
    d = example_robot_data_dir()
    p = None if d is None else d / "romeo_description" / "urdf" / "romeo.urdf"
    if p is None or not p.exists():
        pytest.skip("example-robot-data's romeo.urdf is not installed")
    return p


def test_validate_text_says_not_applicable():
    proc = run("validate", _romeo(), "--states", "3", check_rc=0)
    row = next(line for line in proc.out.splitlines() if "forward_dynamics" in line)
    assert "nan" not in row.lower(), row
    assert "n/a" in row and "not positive definite" in row and "LHand" in row, row


def test_validate_json_has_null_not_nan():
    proc = run("validate", _romeo(), "--states", "3", "--json", check_rc=0)

    def refuse(name: str) -> float:
        raise AssertionError(f"invalid JSON constant {name}")

    d = json.loads(proc.out, parse_constant=refuse)
    fd = next(q for q in d["quantities"] if q["name"] == "forward_dynamics")
    assert fd["max_abs"] is None and fd["max_rel"] is None
    assert "not positive definite" in fd["note"]
    other = next(q for q in d["quantities"] if q["name"] == "inverse_dynamics")
    assert isinstance(other["max_abs"], float) and math.isfinite(other["max_abs"])


def test_validate_table_is_aligned_with_projected_rows():
    pytest.importorskip("pinocchio")
    proc = run("validate", ROBOTS / "panda.urdf", "--states", "2", check_rc=0)
    lines = proc.out.splitlines()
    header = next(i for i, line in enumerate(lines) if "max abs diff" in line)
    table = lines[header + 1:-1]
    assert any("(projected)" in line for line in table), proc.out
    col = lines[header].index("result")
    ends = (lines[header].index("max abs diff") + len("max abs diff"),
            lines[header].index("max rel diff") + len("max rel diff"))
    for line in table:
        assert line[col:col + 4] in ("PASS", "FAIL"), (line, proc.out)
        assert line[ends[0] - 1] != " " and line[ends[1] - 1] != " ", line


# --- 6, 7. --chunk-rows 0, the shipped crank trajectory -------------------------------------


def test_chunk_rows_zero_is_an_error(traj):
    one_error_line(run("inverse", PLANAR, traj, "--chunk-rows", "0"), "--chunk-rows", "0")


def test_four_bar_crank_csv_is_the_generators_output():
    spec = importlib.util.spec_from_file_location(
        "urdfdyn_test_make_closed_chains", ROBOTS / "make_closed_chains.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    shipped = (ROBOTS / "four_bar_crank.csv").read_text(encoding="utf-8")
    assert shipped == module.four_bar_crank(), "robots/four_bar_crank.csv is stale"
    q = np.loadtxt(ROBOTS / "four_bar_crank.csv", delimiter=",", skiprows=1)
    assert q.shape == (201, 2) and q[-1, 1] == pytest.approx(2 * np.pi), "one crank turn"


def test_readme_four_bar_example_output():
    readme = (ROBOTS.parent / "README.md").read_text(encoding="utf-8")
    cmd = ("urdfdyn inverse robots/four_bar.urdf robots/four_bar_crank.csv "
           "--constraints robots/four_bar.json")
    assert "$ " + cmd in readme
    shown = readme.split("$ " + cmd + "\n", 1)[1].split("...", 1)[0]
    proc = run(*cmd.split()[1:], cwd=ROBOTS.parent, check_rc=0)
    # The header and times as shown; τ to 1e-12 (the last digit printed depends on the BLAS
    # kernels of the machine: an AVX2 and an AVX-512 OpenBLAS differ there).
    shown_lines, out_lines = shown.splitlines(), proc.out.splitlines()
    assert out_lines[0] == shown_lines[0], ("header", shown_lines[0], out_lines[0])
    assert len(shown_lines) > 2, "the README shows rows of the output"
    assert len(out_lines) >= len(shown_lines), ("fewer rows than the README shows", out_lines)
    for k, (a, b) in enumerate(zip(shown_lines[1:], out_lines[1:len(shown_lines)], strict=True),
                               start=2):
        (t_a, tau_a), (t_b, tau_b) = a.split(","), b.split(",")
        assert t_a == t_b, f"line {k}: t {t_b}, README {t_a}"
        assert float(tau_b) == pytest.approx(float(tau_a), rel=1e-12, abs=1e-12), (
            f"line {k}: tau_crank {tau_b}, README {tau_a}"
        )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__]))
