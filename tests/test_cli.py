"""The ``urdfdyn`` executable, driven through subprocess exactly as a user runs it."""

from __future__ import annotations

import html
import io
import json
import os
import pty
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from robotdata import panda_traj_generator

import urdfdyn

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "robots"
PANDA = ROBOTS / "panda.urdf"


# --- helpers ---------------------------------------------------------------------------------


def _exe() -> str:
    found = shutil.which("urdfdyn")
    beside = Path(sys.executable).parent / "urdfdyn"
    if beside.exists():
        return str(beside)
    if found:
        return found
    pytest.fail("the urdfdyn executable is not installed: pip install -e .")


def run(*args, cwd=None, env=None, check_rc=None, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [_exe(), *map(str, args)], capture_output=True, cwd=cwd, env=env, timeout=600, **kw
    )
    proc.out = proc.stdout.decode("utf-8")
    proc.err = proc.stderr.decode("utf-8")
    if check_rc is not None:
        assert proc.returncode == check_rc, (proc.returncode, proc.err)
    return proc




@pytest.fixture(scope="session")
def panda_files(tmp_path_factory) -> tuple[Path, Path]:
    """robots/panda_traj.csv and panda_traj_q_only.csv (generated if not shipped yet)."""
    full, q_only = ROBOTS / "panda_traj.csv", ROBOTS / "panda_traj_q_only.csv"
    if full.exists() and q_only.exists():
        return full, q_only
    d = tmp_path_factory.mktemp("panda")
    a, b = panda_traj_generator().csv_texts()
    (d / "panda_traj.csv").write_text(a, encoding="utf-8")
    (d / "panda_traj_q_only.csv").write_text(b, encoding="utf-8")
    return d / "panda_traj.csv", d / "panda_traj_q_only.csv"


@pytest.fixture(scope="session")
def panda_model():
    return urdfdyn.load(PANDA)


def read_out(text: str) -> tuple[list[str], np.ndarray]:
    header = text.split("\n", 1)[0].split(",")
    return header, np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)


def read_in(path: Path, model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, qd, qdd) of a full trajectory CSV, read independently of urdfdyn.trajectory."""
    header = path.read_text(encoding="utf-8").split("\n", 1)[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    col = {name.strip(): i for i, name in enumerate(header)}
    pick = [[col[f"{p}{j}"] for j in model.joint_names] for p in ("q_", "qd_", "qdd_")]
    return data[:, col["t"]], data[:, pick[0]], data[:, pick[1]], data[:, pick[2]]


def pinocchio_tau(urdf: Path, names, q, qd, qdd, gravity=None) -> np.ndarray:
    """tau from pinocchio.rnea row by row, matching coordinates by joint name; continuous
    joints take (cos, sin); mimic joints are coupled by Pinocchio (mimic=True)."""
    pin = pytest.importorskip("pinocchio")
    m = pin.buildModelFromUrdf(str(urdf), mimic=True)
    if gravity is not None:
        m.gravity.linear = np.asarray(gravity, dtype=float)
    d = m.createData()
    joints = [m.joints[m.getJointId(n)] for n in names]
    assert all(m.existJointName(n) for n in names)
    idx_q = [j.idx_q for j in joints]
    idx_v = [j.idx_v for j in joints]
    unit = [j.nq == 2 for j in joints]
    tau = np.empty_like(q)
    for k in range(len(q)):
        Q = pin.neutral(m)
        V = np.zeros(m.nv)
        A = np.zeros(m.nv)
        for c in range(len(names)):
            if unit[c]:
                Q[idx_q[c]], Q[idx_q[c] + 1] = np.cos(q[k, c]), np.sin(q[k, c])
            else:
                Q[idx_q[c]] = q[k, c]
            V[idx_v[c]] = qd[k, c]
            A[idx_v[c]] = qdd[k, c]
        tau[k] = pin.rnea(m, d, Q, V, A)[idx_v]
    return tau


def write_csv(path: Path, header, rows, newline="\n") -> Path:
    text = ",".join(header) + "\n" + "".join(",".join(map(repr, r)) + "\n" for r in rows)
    path.write_bytes(text.replace("\n", newline).encode("utf-8"))
    return path


def panda_q_only(path: Path, t: np.ndarray) -> tuple[Path, np.ndarray, np.ndarray, np.ndarray]:
    """A q-only Panda trajectory at times t with the analytic (q, qd, qdd)."""
    gen = panda_traj_generator()
    s = [gen.sample(float(x)) for x in t]
    q, qd, qdd = (np.array([x[i] for x in s]) for i in range(3))
    header = ["t"] + [f"q_{n}" for n in gen.COORDINATES]
    write_csv(path, header, np.hstack([t[:, None], q]).tolist())
    return path, q, qd, qdd


def one_error_line(proc, *needles) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.err)
    assert "Traceback" not in proc.err
    lines = proc.err.splitlines()
    assert len(lines) == 1, proc.err
    for n in needles:
        assert str(n) in lines[0], (n, lines[0])
    return lines[0]


# --- inverse: correctness --------------------------------------------------------------------


def test_inverse_matches_pinocchio_rnea(panda_files, panda_model, tmp_path):
    full, _ = panda_files
    proc = run("inverse", PANDA, full, check_rc=0)
    assert proc.err == ""
    header, out = read_out(proc.out)
    assert header == ["t"] + [f"tau_{n}" for n in panda_model.joint_names]
    t, q, qd, qdd = read_in(full, panda_model)
    expected = pinocchio_tau(PANDA, panda_model.joint_names, q, qd, qdd)
    assert out.shape == (len(t), 1 + panda_model.nq)
    np.testing.assert_array_equal(out[:, 0], t)
    assert np.all(np.abs(out[:, 1:] - expected) <= 1e-9 * (1 + np.abs(expected)))
    # -o writes the same bytes
    run("inverse", PANDA, full, "-o", tmp_path / "tau.csv", check_rc=0)
    assert (tmp_path / "tau.csv").read_text(encoding="utf-8") == proc.out
    assert sorted(os.listdir(tmp_path)) == ["tau.csv"]


def test_inverse_gravity_option(panda_files, panda_model):
    full, _ = panda_files
    _, q, qd, qdd = read_in(full, panda_model)
    proc = run("inverse", PANDA, full, "--gravity", "1.5", "-2", "0.25", check_rc=0)
    expected = pinocchio_tau(PANDA, panda_model.joint_names, q, qd, qdd, gravity=(1.5, -2, 0.25))
    got = read_out(proc.out)[1][:, 1:]
    assert np.all(np.abs(got - expected) <= 1e-9 * (1 + np.abs(expected)))
    default = run("inverse", PANDA, full, check_rc=0).out
    assert run("inverse", PANDA, full, "--gravity", "0", "0", "-9.81", check_rc=0).out == default


def test_continuous_joint_past_pi_matches_pinocchio(tmp_path):
    urdf = ROBOTS / "spherical_pendulum.urdf"
    model = urdfdyn.load(urdf)
    rng = np.random.default_rng(3)
    n = 20
    q = rng.uniform(-9, 9, (n, model.nq))  # continuous angles far beyond ±pi, not wrapped
    qd, qdd = rng.normal(size=(2, n, model.nq))
    header = [f"{p}{j}" for p in ("q_", "qd_", "qdd_") for j in model.joint_names]
    csv = write_csv(tmp_path / "s.csv", header, np.hstack([q, qd, qdd]).tolist())
    proc = run("inverse", urdf, csv, check_rc=0)
    hdr, out = read_out(proc.out)
    assert hdr == [f"tau_{j}" for j in model.joint_names]  # no t column in, none out
    expected = pinocchio_tau(urdf, model.joint_names, q, qd, qdd)
    assert np.all(np.abs(out - expected) <= 1e-9 * (1 + np.abs(expected)))


def test_differentiation_path_against_analytic_derivatives(tmp_path, panda_model):
    rng = np.random.default_rng(7)
    n = 400
    h = 1e-3
    t = np.arange(n) * h + rng.uniform(-0.3, 0.3, n) * h  # non-uniform, increasing
    csv, q, qd, qdd = panda_q_only(tmp_path / "q.csv", t)
    proc = run("inverse", PANDA, csv, check_rc=0)
    _, out = read_out(proc.out)
    tau = out[:, 1:]
    exact = urdfdyn.inverse_dynamics(panda_model, q, qd, qdd)
    scale = np.abs(exact).max()
    inner = slice(5, -5)
    assert np.abs(tau - exact)[inner].max() <= 1e-3 * scale
    assert np.abs(tau - exact).max() <= 2e-2 * scale  # the one-sided ends, still close
    # the t cells are echoed as written
    written = [line.split(",", 1)[0] for line in csv.read_text().splitlines()[1:]]
    assert [line.split(",", 1)[0] for line in proc.out.splitlines()[1:]] == written


@pytest.mark.parametrize("given", ["qd", "qdd"])
def test_one_group_derived(tmp_path, panda_model, given):
    """qd given → qdd derived from it; qdd given → qd derived from q."""
    rng = np.random.default_rng(1)
    n = 300
    t = np.cumsum(rng.uniform(0.7e-3, 1.3e-3, n))
    _, q, qd, qdd = panda_q_only(tmp_path / "q.csv", t)
    extra = qd if given == "qd" else qdd
    header = ["t"] + [f"q_{j}" for j in panda_model.joint_names]
    header += [f"{given}_{j}" for j in panda_model.joint_names]
    csv = write_csv(tmp_path / "g.csv", header, np.hstack([t[:, None], q, extra]).tolist())
    _, out = read_out(run("inverse", PANDA, csv, check_rc=0).out)
    exact = urdfdyn.inverse_dynamics(panda_model, q, qd, qdd)
    assert np.abs(out[:, 1:] - exact)[5:-5].max() <= 1e-3 * np.abs(exact).max()


def test_chunk_size_does_not_change_a_bit(tmp_path):
    rng = np.random.default_rng(11)
    n = 157
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    csv, *_ = panda_q_only(tmp_path / "q.csv", t)
    ref = run("inverse", PANDA, csv, check_rc=0).out
    for chunk_rows in (1, 2, 3, 5, 16, 50, 156, 157):
        assert run("inverse", PANDA, csv, "--chunk-rows", chunk_rows, check_rc=0).out == ref


def test_column_order_and_format_independence(panda_files, tmp_path):
    full, _ = panda_files
    ref = run("inverse", PANDA, full, check_rc=0).out
    lines = full.read_text(encoding="utf-8").splitlines()
    cells = [line.split(",") for line in lines]
    rng = np.random.default_rng(5)
    perm = rng.permutation(len(cells[0]))
    shuffled = ["note"] + [cells[0][i] for i in perm] + ["time_ms"]
    rows = [["x"] + [r[i] for i in perm] + ["0"] for r in cells[1:]]
    text = "\r\n".join([" , ".join(shuffled)] + ["  ,".join(r) + " " for r in rows]) + "\r\n"
    (tmp_path / "shuffled.csv").write_bytes(text.encode("utf-8"))
    proc = run("inverse", PANDA, tmp_path / "shuffled.csv", check_rc=0)
    assert proc.out == ref
    assert proc.err.splitlines() == [
        f"urdfdyn: {tmp_path / 'shuffled.csv'}: ignoring columns 'note', 'time_ms'"
    ]


AWKWARD_URDF = """<?xml version="1.0"?>
<robot name="awkward">
  <link name="base"><inertial><mass value="2"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1"
    iyz="0" izz="0.1"/></inertial></link>
  {links}
  {joints}
</robot>
"""


def awkward_urdf(path: Path, names, types) -> Path:
    links, joints = [], []
    parent = "base"
    for k, (name, jtype) in enumerate(zip(names, types, strict=True)):
        child = f"link{k}"
        links.append(
            f'<link name="{child}"><inertial><origin xyz="0.1 0.02 -0.05"/>'
            f'<mass value="{1.0 + 0.3 * k}"/><inertia ixx="0.02" ixy="0.001" ixz="0" '
            f'iyy="0.03" iyz="0" izz="0.025"/></inertial></link>'
        )
        axis = ["0 0 1", "1 0 0", "0 1 0"][k % 3]
        limit = '<limit lower="-2" upper="2" effort="10" velocity="3"/>'
        if jtype == "continuous":
            limit = '<limit effort="10" velocity="3"/>'
        joints.append(
            f'<joint name="{html.escape(name)}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0.2 0 0.1" rpy="0.1 0 0.2"/>'
            f'<axis xyz="{axis}"/>{limit}</joint>'
        )
        parent = child
    links.append('<link name="tool_link"/>')
    joints.append(
        f'<joint name="tool" type="fixed"><parent link="{parent}"/><child link="tool_link"/>'
        "</joint>"
    )
    path.write_text(
        AWKWARD_URDF.format(links="\n  ".join(links), joints="\n  ".join(joints)),
        encoding="utf-8",
    )
    return path


AWKWARD = ["d_1", "q_2", "a-b.c", "ellbogen_ü", "qd_x", "x", "with space"]
AWKWARD_TYPES = ["revolute", "prismatic", "continuous", "revolute", "revolute", "revolute",
                 "revolute"]


def test_awkward_joint_names(tmp_path):
    urdf = awkward_urdf(tmp_path / "awk.urdf", AWKWARD, AWKWARD_TYPES)
    model = urdfdyn.load(urdf)
    assert sorted(model.joint_names) == sorted(AWKWARD)
    rng = np.random.default_rng(2)
    n = 10
    q, qd, qdd = rng.normal(size=(3, n, model.nq))
    # Reverse the order of the joints against the model to make sure names decide.
    header = ["t"] + [f"{p}{j}" for j in reversed(model.joint_names) for p in ("qdd_", "q_", "qd_")]
    cols = {"t": np.arange(n) * 0.01}
    for k, j in enumerate(model.joint_names):
        cols[f"q_{j}"], cols[f"qd_{j}"], cols[f"qdd_{j}"] = q[:, k], qd[:, k], qdd[:, k]
    rows = np.stack([cols[h] for h in header], axis=1).tolist()
    csv = write_csv(tmp_path / "awk.csv", header, rows)
    env = dict(os.environ, LC_ALL="C", LANG="C", PYTHONIOENCODING="")
    proc = run("inverse", urdf, csv, env=env, check_rc=0)
    hdr, out = read_out(proc.out)
    assert hdr == ["t"] + [f"tau_{j}" for j in model.joint_names]
    expected = urdfdyn.inverse_dynamics(model, q, qd, qdd)
    assert np.array_equal(out[:, 1:], expected)
    oracle = pinocchio_tau(urdf, model.joint_names, q, qd, qdd)
    assert np.all(np.abs(out[:, 1:] - oracle) <= 1e-9 * (1 + np.abs(oracle)))
    # a misspelt one is caught, with a suggestion
    bad = tmp_path / "bad.csv"
    bad.write_text(csv.read_text(encoding="utf-8").replace("q_ellbogen_ü", "q_ellbogen_u", 1),
                   encoding="utf-8")
    one_error_line(run("inverse", urdf, bad, env=env), bad, "column 'q_ellbogen_u'",
                   "did you mean 'q_ellbogen_ü'")


def test_joint_name_with_comma_is_quoted(tmp_path):
    urdf = awkward_urdf(tmp_path / "c.urdf", ["a,b", 'say "hi"'], ["revolute", "revolute"])
    model = urdfdyn.load(urdf)
    header = ["t", '"q_a,b"', '"q_say ""hi"""', '"qd_a,b"', '"qd_say ""hi"""', '"qdd_a,b"',
              '"qdd_say ""hi"""']
    csv = tmp_path / "c.csv"
    csv.write_text(",".join(header) + "\n0,0.1,0.2,0.3,0.4,0.5,0.6\n", encoding="utf-8")
    proc = run("inverse", urdf, csv, check_rc=0)
    assert proc.out.splitlines()[0] == 't,"tau_a,b","tau_say ""hi"""'
    by_name = dict(zip(["a,b", 'say "hi"'], [(0.1, 0.3, 0.5), (0.2, 0.4, 0.6)], strict=True))
    q, qd, qdd = (np.array([[by_name[j][i] for j in model.joint_names]]) for i in range(3))
    expected = urdfdyn.inverse_dynamics(model, q, qd, qdd)[0]
    assert proc.out.splitlines()[1] == ",".join(["0"] + [repr(float(x)) for x in expected])


# --- inverse: errors -------------------------------------------------------------------------

PANDA_JOINTS = (
    "panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5",
    "panda_joint6", "panda_joint7", "panda_finger_joint1",
)


def _q_only(rows: int = 5, t=None) -> tuple[list[str], list[list[str]]]:
    header = ["t"] + [f"q_{j}" for j in PANDA_JOINTS]
    t = [i / 1000 for i in range(rows)] if t is None else t
    return header, [[repr(x)] + ["0.1"] * 8 for x in t]


def _text(header, rows) -> str:
    return ",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows)


def _edit(row: int, col: int, value: str):
    def make():
        header, rows = _q_only()
        rows[row][col] = value
        return _text(header, rows)
    return make


ERROR_CASES = {
    "empty file": (lambda: "", ["the file is empty"]),
    "header only": (lambda: _text(_q_only()[0], []), ["no data rows"]),
    "blank lines only": (lambda: "\n\n", ["empty"]),
    "ragged short": (
        lambda: _text(_q_only()[0], [*_q_only()[1][:2], ["0.5", "1"]]),
        ["line 4: 2 fields, expected 9"],
    ),
    "ragged long": (
        lambda: _text(*_q_only()).replace("\n0.002,", "\n0.002,7,", 1),
        ["line 4: 10 fields, expected 9"],
    ),
    "empty cell": (_edit(1, 3, ""), ["line 3, column 'q_panda_joint3': empty cell"]),
    "non-numeric": (_edit(2, 1, "abc"), ["line 4, column 'q_panda_joint1': 'abc' is not a number"]),
    "nan": (
        _edit(0, 8, "NaN"), ["line 2, column 'q_panda_finger_joint1': 'NaN' is not a finite number"]
    ),
    "inf": (_edit(4, 2, "inf"), ["line 6, column 'q_panda_joint2': 'inf' is not a finite number"]),
    "-inf": (_edit(4, 2, "-inf"), ["line 6, column 'q_panda_joint2': '-inf'"]),
    "blank line inside": (
        lambda: _text(*_q_only()).replace("\n0.003,", "\n\n0.003,", 1), ["line 5: empty line"]
    ),
    "duplicate column": (
        lambda: _text(_q_only()[0] + ["q_panda_joint2"], [[*r, "1"] for r in _q_only()[1]]),
        ["line 1: duplicate column 'q_panda_joint2' (columns 3 and 10)"],
    ),
    "missing joint": (
        lambda: _text(_q_only()[0][:-1], [r[:-1] for r in _q_only()[1]]),
        ["line 1: missing column 'q_panda_finger_joint1'"],
    ),
    "partial qd group": (
        lambda: _text(_q_only()[0] + ["qd_panda_joint1"], [[*r, "0"] for r in _q_only()[1]]),
        ["qd_* columns must be given for every joint or none", "'qd_panda_joint2'"],
    ),
    "unknown joint": (
        lambda: _text(_q_only()[0] + ["qdd_elbow"], [[*r, "0"] for r in _q_only()[1]]),
        ["line 1, column 'qdd_elbow': no joint named 'elbow'"],
    ),
    "fixed joint": (
        lambda: _text(_q_only()[0] + ["q_panda_joint8"], [[*r, "0"] for r in _q_only()[1]]),
        ["column 'q_panda_joint8': joint 'panda_joint8' is fixed"],
    ),
    "mimic joint": (
        lambda: _text(
            [*_q_only()[0], "q_panda_finger_joint2"], [[*r, "0"] for r in _q_only()[1]]
        ),
        ["column 'q_panda_finger_joint2'", "mimic of 'panda_finger_joint1'"],
    ),
    "t not increasing": (
        lambda: _text(*_q_only(6, [0.0, 0.001, 0.002, 0.002, 0.004, 0.005])),
        ["line 5, column 't': t = 0.002 is not greater than t = 0.002 on line 4"],
    ),
    "t decreasing": (
        lambda: _text(*_q_only(6, [0.0, 0.001, 0.002, 0.003, 0.001, 0.005])),
        ["line 6, column 't'"],
    ),
    "too few rows": (lambda: _text(*_q_only(2)), ["2 data rows", "needs at least 3"]),
    "no t to differentiate": (
        lambda: _text(_q_only()[0][1:], [r[1:] for r in _q_only()[1]]),
        ["line 1: no 't' column"],
    ),
    "not utf-8": (lambda: _text(*_q_only()).replace("0.001,", "0.001\udce9,", 1), ["line 3"]),
}


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_inverse_errors(tmp_path, case):
    make, needles = ERROR_CASES[case]
    csv = tmp_path / "traj.csv"
    csv.write_bytes(make().encode("utf-8", "surrogateescape"))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "OUT.csv"
    out.write_bytes(b"precious\r\n")
    before = os.stat(out)
    proc = run("inverse", PANDA, csv, "-o", out)
    line = one_error_line(proc, csv, *needles)
    assert line.startswith("urdfdyn: error: ")
    assert proc.out == ""
    assert sorted(os.listdir(out_dir)) == ["OUT.csv"]  # no temp file left
    assert out.read_bytes() == b"precious\r\n" and os.stat(out).st_mtime_ns == before.st_mtime_ns
    if case in ("empty file", "non-numeric", "mimic joint", "too few rows"):
        # without -o: nothing but the error either (these fail before any row is written)
        proc = run("inverse", PANDA, csv)
        one_error_line(proc, csv, *needles)
        assert proc.out == ""


def test_error_late_in_the_file_leaves_no_output(tmp_path):
    header, rows = _q_only(1000)
    rows[950][4] = "x1"
    csv = tmp_path / "traj.csv"
    csv.write_text(_text(header, rows))
    out = tmp_path / "OUT.csv"
    proc = run("inverse", PANDA, csv, "-o", out, "--chunk-rows", "64")
    one_error_line(proc, csv, "line 952, column 'q_panda_joint4': 'x1' is not a number")
    assert os.listdir(tmp_path) == ["traj.csv"]
    # on stdout the rows before the bad chunk may have been written; the status says it failed
    proc = run("inverse", PANDA, csv, "--chunk-rows", "64")
    one_error_line(proc, csv, "line 952")


def test_bad_urdf_and_missing_files(tmp_path, panda_files):
    full, _ = panda_files
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="r"><link name="a"></robot>')
    one_error_line(run("inverse", bad, full), bad)
    cyc = ROOT / "tests" / "urdfs" / "cycle.urdf"
    if cyc.exists():
        one_error_line(run("inverse", cyc, full), "cycle.urdf")
    one_error_line(run("inverse", tmp_path / "none.urdf", full), "none.urdf", "no such file")
    one_error_line(run("inverse", PANDA, tmp_path / "none.csv"), "none.csv", "no such file")
    one_error_line(run("inverse", PANDA, tmp_path), tmp_path, "directory")
    missing_dir = tmp_path / "nodir" / "out.csv"
    one_error_line(run("inverse", PANDA, full, "-o", missing_dir), "nodir", "does not exist")
    assert not (tmp_path / "nodir").exists()
    one_error_line(run("inverse", PANDA, full, "--gravity", "0", "nan", "0"), "--gravity")
    for sub in ("info", "validate"):
        one_error_line(run(sub, bad), bad)
        one_error_line(run(sub, tmp_path / "none.urdf"), "none.urdf")


def _long_q_only(path: Path, n: int) -> Path:
    t = np.arange(n) / 1000.0
    q = 0.1 * np.sin(np.outer(t, np.arange(1, 9)))
    np.savetxt(path, np.hstack([t[:, None], q]), delimiter=",", fmt="%.17g",
               header=",".join(["t"] + [f"q_{j}" for j in PANDA_JOINTS]), comments="")
    return path


def test_broken_pipe_is_quiet(tmp_path):
    csv = _long_q_only(tmp_path / "long.csv", 20000)
    p = subprocess.Popen([_exe(), "inverse", str(PANDA), str(csv)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.readline()
    p.stdout.close()
    err = p.stderr.read().decode()
    rc = p.wait(timeout=120)
    assert err == "" and rc == 141


def test_keyboard_interrupt(tmp_path):
    csv = _long_q_only(tmp_path / "long.csv", 20000)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    p = subprocess.Popen(
        [_exe(), "inverse", str(PANDA), str(csv), "-o", str(out_dir / "OUT.csv"),
         "--chunk-rows", "4"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        # SIGINT at its default in the child: a shell's background job (pytest ... &) ignores
        # it, and an ignored signal stays ignored across exec (Python then installs no
        # KeyboardInterrupt handler).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not os.listdir(out_dir) and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.01)
    assert p.poll() is None, "finished before it could be interrupted"
    time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, f"exit status {p.returncode}, stderr {err.decode()!r}"
    assert "Traceback" not in err.decode() and len(err.decode().splitlines()) == 1
    assert os.listdir(out_dir) == []  # temp file removed, no OUT.csv


def test_progress_bar_only_on_a_terminal(panda_files):
    full, _ = panda_files
    assert run("inverse", PANDA, full, check_rc=0).err == ""
    master, slave = pty.openpty()
    p = subprocess.Popen([_exe(), "inverse", str(PANDA), str(full)], stdout=subprocess.PIPE,
                         stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    out = p.stdout.read()
    assert p.wait(timeout=60) == 0
    os.close(master)
    tty = b"".join(chunks).decode()
    assert "200 rows" in tty and "%" in tty and "MB" in tty
    assert out.decode() == run("inverse", PANDA, full).out


# --- validate --------------------------------------------------------------------------------


def test_validate_passes(panda_files):
    pytest.importorskip("pinocchio")
    full, q_only = panda_files
    proc = run("validate", PANDA, check_rc=0)
    assert "inverse_dynamics" in proc.out and "PASS" in proc.out and "FAIL" not in proc.out
    assert "50 states" in proc.out
    proc = run("validate", PANDA, full, check_rc=0)
    assert "200 states" in proc.out
    run("validate", PANDA, q_only, check_rc=0)
    run("validate", PANDA, "--no-mimic", "--states", "7", "--seed", "3", check_rc=0)
    run("validate", ROBOTS / "pendulum.urdf", check_rc=0)
    d = json.loads(run("validate", PANDA, "--json", check_rc=0).out)
    assert d["passed"] is True and d["quantities"][0]["name"] == "inverse_dynamics"
    assert d["quantities"][0]["max_rel"] <= 1e-9


def test_validate_fails_on_a_perturbed_model(tmp_path):
    pytest.importorskip("pinocchio")
    text = PANDA.read_text(encoding="utf-8")
    assert '<mass value="4.970684"/>' in text
    perturbed = tmp_path / "panda_heavier.urdf"
    perturbed.write_text(text.replace('<mass value="4.970684"/>', '<mass value="5.1"/>', 1),
                         encoding="utf-8")
    proc = run("validate", perturbed, "--oracle-urdf", PANDA)
    assert proc.returncode == 1, proc.err
    assert "FAIL" in proc.out
    d = json.loads(run("validate", perturbed, "--oracle-urdf", PANDA, "--json").out)
    assert d["passed"] is False and d["oracle_path"] == str(PANDA)
    # the same files, the other way round, and each against itself
    assert run("validate", PANDA, "--oracle-urdf", perturbed).returncode == 1
    run("validate", perturbed, check_rc=0)


def test_validate_errors(tmp_path):
    pytest.importorskip("pinocchio")
    one_error_line(run("validate", PANDA, tmp_path / "none.csv"), "none.csv")
    csv = tmp_path / "bad.csv"
    csv.write_text(_text(*_q_only(2)))
    one_error_line(run("validate", PANDA, csv), csv, "2 data rows")
    one_error_line(run("validate", PANDA, "--oracle-urdf", tmp_path / "x.urdf"), "x.urdf")


def test_validate_without_pinocchio(tmp_path):
    fake = tmp_path / "fake" / "pinocchio"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('no pinocchio here')\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "fake"))
    proc = run("validate", PANDA, env=env)
    one_error_line(proc, "pip install 'urdfdyn[pin]'")
    # inverse and info do not need it
    run("info", PANDA, env=env, check_rc=0)


# --- info, version, help ---------------------------------------------------------------------


def test_info_text(panda_model):
    proc = run("info", PANDA, check_rc=0)
    out = proc.out
    for needle in ("DoF 8", "Joints (q order):", "Coupled mimic joints", "panda_finger_joint2",
                   "Links:", "total mass", "Tree:", "panda_joint8 (fixed) -> panda_link8",
                   "panda_hand_tcp_joint (fixed)", "└── ", "Warnings:"):
        assert needle in out, needle
    tree = out.split("Tree:\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert len(tree) == len(panda_model.links)  # one line per link, fixed ones included
    assert tree[0].strip().startswith(panda_model.root_link)
    depth = {line.split("-> ")[-1].split()[0]: len(line) - len(line.lstrip(" │├└─"))
             for line in tree[1:]}
    assert depth["panda_link2"] > depth["panda_link1"]
    assert depth["panda_leftfinger"] == depth["panda_rightfinger"] == depth["panda_hand_tcp"]


def test_info_json(panda_model):
    d = json.loads(run("info", PANDA, "--json", check_rc=0).out)
    assert d["dof"] == 8 and [j["name"] for j in d["joints"]] == list(panda_model.joint_names)
    j4 = d["joints"][3]
    assert j4["type"] == "revolute" and j4["parent_link"] == "panda_link3"
    assert j4["lower"] == -3.0718 and j4["upper"] == -0.0698 and j4["axis"] == [0, 0, 1]
    (m,) = d["coupled_mimic_joints"]
    assert (m["name"], m["mimics"], m["multiplier"], m["offset"]) == (
        "panda_finger_joint2", "panda_finger_joint1", 1.0, 0.0)
    assert len(d["links"]) == 13
    assert d["total_mass"] == pytest.approx(sum(link["mass"] for link in d["links"]))
    assert d["total_mass"] == pytest.approx(panda_model.total_mass)
    assert len(d["urdf_joints"]) == 12 and isinstance(d["tree"], list)
    assert d["warnings"] == []
    # continuous joints: unbounded limits are null (JSON has no Infinity)
    p = json.loads(run("info", ROBOTS / "pendulum.urdf", "--json", check_rc=0).out)
    assert p["joints"][0]["type"] == "continuous" and p["joints"][0]["lower"] is None


def test_info_shows_loading_warnings():
    urdf = ROOT / "tests" / "urdfs" / "triangle_violation.urdf"
    if not urdf.exists():
        pytest.skip("no URDF with a warning")
    with pytest.warns(urdfdyn.UrdfWarning):
        model = urdfdyn.load(urdf)
    proc = run("info", urdf, check_rc=0)
    assert model.warnings and model.warnings[0] in proc.out
    assert json.loads(run("info", urdf, "--json", check_rc=0).out)["warnings"] == list(
        model.warnings)


def test_info_unicode_names_in_c_locale(tmp_path):
    urdf = awkward_urdf(tmp_path / "awk.urdf", AWKWARD, AWKWARD_TYPES)
    env = dict(os.environ, LC_ALL="C", LANG="C", PYTHONIOENCODING="")
    assert "ellbogen_ü" in run("info", urdf, env=env, check_rc=0).out
    d = json.loads(run("info", urdf, "--json", env=env, check_rc=0).out)
    assert "ellbogen_ü" in [j["name"] for j in d["joints"]]


def test_version_and_help():
    assert run("--version", check_rc=0).out.strip() == f"urdfdyn {urdfdyn.__version__}"
    top = run("--help", check_rc=0).out
    assert all(w in top for w in ("inverse", "info", "validate"))
    inv = run("inverse", "--help", check_rc=0).out
    for needle in ("q_J", "qd_J, qdd_J", "strictly", "at least 3 rows", "repr(float)",
                   "--gravity", "-o OUT.csv", "line 1", "ignored"):
        assert needle in inv, needle
    val = run("validate", "--help", check_rc=0).out
    assert "--states" in val and "--no-mimic" in val and "pip install 'urdfdyn[pin]'" in val
    assert "--json" in run("info", "--help", check_rc=0).out
    assert run().returncode == 2  # no command
