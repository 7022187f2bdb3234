"""``urdfdyn forward``, driven through subprocess like tests/test_cli.py: the round trip with
``urdfdyn inverse``, accuracy against the exact pendulum, and the error contract."""

from __future__ import annotations

import io
import math
import os
from pathlib import Path

import numpy as np
import pytest
from test_cli import PANDA, ROBOTS, one_error_line, run

import urdfdyn
from urdfdyn.simulate import simulate

PLANAR = ROBOTS / "planar_2dof.urdf"
PENDULUM = ROBOTS / "pendulum.urdf"
IN_PLANE = ("0", "-9.81", "0")  # gravity in the plane of planar_2dof (along -z it does nothing)

# The pendulum of robots/pendulum.urdf: (m l^2) theta'' + m g l sin(theta) = tau.
PEND_L = 0.742
PEND_G = 9.81


# --- helpers ---------------------------------------------------------------------------------


def read_table(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """Header and the numeric columns by name of a CSV, read independently of
    urdfdyn.trajectory (a column named 'note' is text and skipped)."""
    text = path.read_text(encoding="utf-8")
    header = [h.strip() for h in text.split("\n", 1)[0].split(",")]
    cols = [i for i, h in enumerate(header) if h != "note"]
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2, usecols=cols)
    return header, {header[c]: data[:, i] for i, c in enumerate(cols)}


def t_cells(path: Path) -> list[str]:
    header, *rows = path.read_text(encoding="utf-8").splitlines()
    i = header.split(",").index("t")
    return [r.split(",")[i] for r in rows]


def write_torques(path: Path, t, tau, names, order=None, extra=False) -> Path:
    """A torque CSV: t and tau_<name> in the column order ``order`` (indices into names)."""
    order = list(range(len(names))) if order is None else order
    header = [f"tau_{names[k]}" for k in order]
    header.insert(len(header) // 2, "t")
    if extra:
        header.append("note")
    lines = [",".join(header)]
    for i, ti in enumerate(np.asarray(t).tolist()):
        cells = [repr(float(tau[i][k])) for k in order]
        cells.insert(len(cells) // 2, repr(ti))
        if extra:
            cells.append("x")
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def state_arg(values) -> str:
    """Comma form of --q0/--qd0 (used as --q0=..., safe for negative first values)."""
    return ",".join(repr(float(v)) for v in values)


def assert_round_trip(tau_in: Path, back: Path, names, what: str) -> None:
    """tau of ``back`` (urdfdyn inverse output) equals tau of ``tau_in`` to 1e-9 relative to
    each column's scale; the t cells are the same text."""
    _, a = read_table(tau_in)
    header, b = read_table(back)
    assert header == ["t"] + [f"tau_{n}" for n in names], header
    assert t_cells(back) == t_cells(tau_in), f"{what}: t cells"
    for n in names:
        x, y = a[f"tau_{n}"], b[f"tau_{n}"]
        scale = max(float(np.max(np.abs(x))), 1e-12)
        err = float(np.max(np.abs(x - y))) / scale
        assert err <= 1e-9, f"{what}: tau_{n} after forward -> inverse, relative error {err:.3g}"


# --- the exact pendulum (reference for the accuracy tests) -----------------------------------


def _jacobi_sn(u: np.ndarray, m: float) -> tuple[np.ndarray, float]:
    """(sn(u | m), K(m)) by the arithmetic-geometric mean (Abramowitz & Stegun 16.4)."""
    a, b, c = [1.0], [math.sqrt(1.0 - m)], [math.sqrt(m)]
    while abs(c[-1]) > 1e-16:
        a.append((a[-1] + b[-1]) / 2.0)
        b.append(math.sqrt(a[-2] * b[-1]))
        c.append((a[-2] - b[-2]) / 2.0)
    n = len(a) - 1
    phi = (2.0**n) * a[n] * np.asarray(u, dtype=float)
    for k in range(n, 0, -1):
        phi = 0.5 * (phi + np.arcsin(c[k] / a[k] * np.sin(phi)))
    return np.sin(phi), math.pi / (2.0 * a[n])


def exact_pendulum(t: np.ndarray, theta0: float) -> np.ndarray:
    """theta(t) of theta'' = -(g/l) sin(theta) released from rest at theta0:
    sin(theta/2) = k sn(K - w t | k^2), k = sin(theta0/2), w = sqrt(g/l)."""
    k = math.sin(theta0 / 2.0)
    w = math.sqrt(PEND_G / PEND_L)
    _, K = _jacobi_sn(np.zeros(1), k * k)
    sn, _ = _jacobi_sn(K - w * np.asarray(t), k * k)
    return 2.0 * np.arcsin(k * sn)


def test_exact_pendulum_reference_itself():
    """The reference: theta(0) = theta0, theta(T/2) = -theta0, and it satisfies the ODE."""
    theta0 = 1.2
    k = math.sin(theta0 / 2)
    _, K = _jacobi_sn(np.zeros(1), k * k)
    period = 4 * K / math.sqrt(PEND_G / PEND_L)
    th = exact_pendulum(np.array([0.0, period / 2, period]), theta0)
    np.testing.assert_allclose(th, [theta0, -theta0, theta0], atol=1e-12, err_msg="theta(T/2)")
    # theta'' by the 4th-order central difference (truncation ~1e-10, rounding ~1e-8)
    h = 1e-3
    t = np.linspace(0.1, 1.0, 7)
    f = [exact_pendulum(t + i * h, theta0) for i in (-2, -1, 0, 1, 2)]
    acc = (-f[0] + 16 * f[1] - 30 * f[2] + 16 * f[3] - f[4]) / (12 * h**2)
    np.testing.assert_allclose(acc, -PEND_G / PEND_L * np.sin(f[2]), rtol=0, atol=1e-6,
                               err_msg="theta'' of the reference")


# --- round trip ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "method, substeps", [("rk4", "1"), ("rk4", "3"), ("semi_implicit_euler", "1")]
)
def test_round_trip_planar_2dof(tmp_path, method, substeps):
    """forward then inverse gives back the torques, on a non-uniform grid, columns in any
    order, an ignored column, in-plane gravity."""
    model = urdfdyn.load(PLANAR)
    rng = np.random.default_rng(1)
    n = 300
    t = np.cumsum(np.r_[0.25, rng.uniform(0.5e-3, 1.5e-3, n - 1)])  # starts at t = 0.25
    tau = np.column_stack([
        4.0 * np.sin(7.0 * t) + rng.normal(0, 0.5, n), 1.5 * np.cos(5.0 * t) + rng.normal(0, 0.2, n)
    ])
    tau_csv = write_torques(tmp_path / "tau.csv", t, tau, model.joint_names, [1, 0], extra=True)
    traj = tmp_path / "traj.csv"
    proc = run("forward", PLANAR, tau_csv, "--q0", "0.3", "-0.7", "--qd0=-0.2,1.1",
               "--gravity", *IN_PLANE, "--method", method, "--substeps", substeps, "-o", traj,
               check_rc=0)
    assert proc.out == ""
    assert proc.err.strip() == f"urdfdyn: {tau_csv}: ignoring column 'note'"
    header, cols = read_table(traj)
    names = model.joint_names
    assert header == ["t"] + [f"{p}{j}" for p in ("q_", "qd_", "qdd_") for j in names], header
    assert t_cells(traj) == t_cells(tau_csv), "t cells are copied as written"
    np.testing.assert_array_equal([cols[f"q_{j}"][0] for j in names], [0.3, -0.7], "q row 0")
    np.testing.assert_array_equal([cols[f"qd_{j}"][0] for j in names], [-0.2, 1.1], "qd row 0")
    back = tmp_path / "back.csv"
    run("inverse", PLANAR, traj, "--gravity", *IN_PLANE, "-o", back, check_rc=0)
    assert_round_trip(tau_csv, back, names, f"planar_2dof {method} x{substeps}")


def test_round_trip_panda_from_its_inverse_dynamics(tmp_path, panda_files_forward):
    """robots/panda_traj.csv -> inverse -> forward (from its first state, by name) -> inverse:
    the torques come back exactly, and the simulated motion follows the original one."""
    model = urdfdyn.load(PANDA)
    names = model.joint_names
    tau_csv = tmp_path / "tau.csv"
    run("inverse", PANDA, panda_files_forward, "-o", tau_csv, check_rc=0)
    _, ref = read_table(panda_files_forward)
    q0 = [f"{j}={float(ref[f'q_{j}'][0])!r}" for j in reversed(names)]
    qd0 = [f"{j}={float(ref[f'qd_{j}'][0])!r}" for j in names]
    traj = tmp_path / "traj.csv"
    run("forward", PANDA, tau_csv, "--q0", *q0, "--qd0", *qd0, "-o", traj, check_rc=0)
    back = tmp_path / "back.csv"
    run("inverse", PANDA, traj, "-o", back, check_rc=0)
    assert_round_trip(tau_csv, back, names, "panda (coupled mimic finger)")
    # The torque held over each 1 ms step instead of varying: the motion stays close.
    _, sim = read_table(traj)
    for j in names:
        dev = float(np.max(np.abs(sim[f"q_{j}"] - ref[f"q_{j}"])))
        assert dev < 1e-3, f"q_{j}: simulated vs original trajectory differ by {dev:.3g}"


@pytest.fixture(scope="module")
def panda_files_forward():
    path = ROBOTS / "panda_traj.csv"
    if not path.exists():
        pytest.skip("robots/panda_traj.csv is not generated (robots/make_panda_traj.py)")
    return path


# --- accuracy --------------------------------------------------------------------------------


def _release(tmp_path: Path, t: np.ndarray, theta0: float, *opts: str) -> np.ndarray:
    tau_csv = write_torques(tmp_path / "zero.csv", t, np.zeros((len(t), 1)), ["theta"])
    out = run("forward", PENDULUM, tau_csv, "--q0", repr(theta0), *opts, check_rc=0).out
    header, cols = read_table_text(out)
    assert header == ["t", "q_theta", "qd_theta", "qdd_theta"]
    return np.column_stack([cols["q_theta"], cols["qd_theta"], cols["qdd_theta"]])


def read_table_text(text: str) -> tuple[list[str], dict[str, np.ndarray]]:
    header = text.split("\n", 1)[0].split(",")
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    return header, {h: data[:, i] for i, h in enumerate(header)}


def test_pendulum_released_from_rest_matches_the_exact_solution(tmp_path):
    """RK4 at the 2 ms sample step over three periods against the elliptic-function solution;
    4 substeps are about 4^4 times more accurate; qdd is the pendulum equation."""
    theta0 = 2.0  # far from linear: the period is 1.35 times the small-angle one
    t = np.arange(2001) * 2e-3  # 4 s, about 3 periods
    exact = exact_pendulum(t, theta0)
    s1 = _release(tmp_path, t, theta0)
    err1 = float(np.max(np.abs(s1[:, 0] - exact)))
    assert err1 < 1e-9, f"rk4, 1 substep: theta error {err1:.3g}"
    s4 = _release(tmp_path, t, theta0, "--substeps", "4")
    err4 = float(np.max(np.abs(s4[:, 0] - exact)))
    assert err4 < err1 / 100, f"rk4, 4 substeps: theta error {err4:.3g} vs {err1:.3g}"
    np.testing.assert_allclose(s1[:, 2], -PEND_G / PEND_L * np.sin(s1[:, 0]), rtol=0,
                               atol=1e-12, err_msg="qdd = -(g/l) sin(theta)")
    # The same steps as the library's fixed-step simulate() on the uniform grid.
    model = urdfdyn.load(PENDULUM)
    lib = simulate(model, [theta0], [0.0], np.zeros((len(t) - 1, 1)), 2e-3)
    np.testing.assert_allclose(s1[:, 0], lib.q[:, 0], rtol=0, atol=1e-12,
                               err_msg="theta: CLI vs urdfdyn.simulate.simulate")
    np.testing.assert_allclose(s1[:, 1], lib.qd[:, 0], rtol=0, atol=1e-11,
                               err_msg="theta': CLI vs urdfdyn.simulate.simulate")


def test_pendulum_on_a_non_uniform_grid(tmp_path):
    """Steps of 0.5 to 3 ms in random order: still the exact solution to RK4 accuracy."""
    rng = np.random.default_rng(3)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5e-3, 3e-3, 1500)])
    s = _release(tmp_path, t, 1.0)
    err = float(np.max(np.abs(s[:, 0] - exact_pendulum(t, 1.0))))
    assert err < 1e-9, f"theta error on a non-uniform grid: {err:.3g}"


def test_semi_implicit_euler_energy_stays_bounded(tmp_path):
    """Symplectic Euler: first order in theta, but the energy oscillates without drift."""
    theta0 = 1.0
    t = np.arange(4001) * 1e-3
    s = _release(tmp_path, t, theta0, "--method", "semi_implicit_euler")
    # energy per unit m l^2: theta'^2 / 2 - (g/l) cos(theta)
    w2 = PEND_G / PEND_L
    energy = 0.5 * s[:, 1] ** 2 - w2 * np.cos(s[:, 0])
    swing = w2 * (1 - math.cos(theta0))  # the kinetic energy exchanged
    drift = np.abs(energy - energy[0]) / swing
    assert float(np.max(drift)) < 5e-3, f"energy error {np.max(drift):.3g} of the swing"
    first, last = float(np.max(drift[:1000])), float(np.max(drift[-1000:]))
    assert last < 1.5 * first, f"energy drifts: {first:.3g} in the first s, {last:.3g} in the last"
    err = float(np.max(np.abs(s[:, 0] - exact_pendulum(t, theta0))))
    assert 5e-4 < err < 5e-3, f"semi-implicit Euler theta error {err:.3g} (first order)"


# --- errors ----------------------------------------------------------------------------------

PLANAR_NAMES = ("joint1", "joint2")


def _tau_text(header=("t", "tau_joint1", "tau_joint2"), rows=None) -> str:
    rows = [[f"{i / 100!r}", "0.5", "-0.25"] for i in range(5)] if rows is None else rows
    return ",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows)


def _edit(row: int, col: int, value: str):
    def make():
        rows = [[f"{i / 100!r}", "0.5", "-0.25"] for i in range(5)]
        rows[row][col] = value
        return _tau_text(rows=rows)
    return make


CSV_ERRORS = {
    "empty file": (lambda: "", ["the file is empty"]),
    "header only": (lambda: _tau_text(rows=[]), ["no data rows"]),
    "one row": (lambda: _tau_text(rows=[["0", "1", "2"]]), ["1 data row", "at least 2"]),
    "no t": (
        lambda: _tau_text(("tau_joint1", "tau_joint2"), [["1", "2"], ["3", "4"]]),
        ["line 1: missing column 't'"],
    ),
    "missing tau": (
        lambda: _tau_text(("t", "tau_joint2"), [["0", "1"], ["1", "2"]]),
        ["line 1: missing column 'tau_joint1'"],
    ),
    "duplicate": (
        lambda: _tau_text(("t", "tau_joint1", "tau_joint2", "tau_joint1"),
                          [["0", "1", "2", "3"], ["1", "2", "3", "4"]]),
        ["line 1: duplicate column 'tau_joint1' (columns 2 and 4)"],
    ),
    "unknown joint": (
        lambda: _tau_text(("t", "tau_joint1", "tau_joint2", "tau_joint3"),
                          [["0", "1", "2", "3"], ["1", "2", "3", "4"]]),
        ["line 1, column 'tau_joint3': no joint named 'joint3'"],
    ),
    "fixed joint": (
        lambda: _tau_text(("t", "tau_joint1", "tau_joint2", "tau_tool0_joint"),
                          [["0", "1", "2", "3"], ["1", "2", "3", "4"]]),
        ["column 'tau_tool0_joint'", "fixed"],
    ),
    "nan": (_edit(2, 1, "nan"), ["line 4, column 'tau_joint1': 'nan' is not a finite number"]),
    "empty cell": (_edit(3, 2, ""), ["line 5, column 'tau_joint2': empty cell"]),
    "not a number": (_edit(1, 2, "abc"), ["line 3, column 'tau_joint2': 'abc' is not a number"]),
    "nan t": (_edit(1, 0, "NaN"), ["line 3, column 't': 'NaN' is not a finite number"]),
    "t repeated": (
        _edit(3, 0, "0.02"), ["line 5, column 't': t = 0.02 is not greater than t = 0.02 on line 4"]
    ),
    "t decreasing": (
        _edit(4, 0, "0.001"), ["line 6, column 't': t = 0.001 is not greater than t = 0.03"]
    ),
    "ragged": (
        lambda: _tau_text().replace("\n0.02,", "\n0.02,9,", 1), ["line 4: 4 fields, expected 3"]
    ),
    "blank line inside": (lambda: _tau_text().replace("\n0.02,", "\n\n0.02,", 1), ["line 4"]),
}


def _check_no_output(tmp_path: Path, args, needles) -> str:
    out_dir = tmp_path / "out"
    out_dir.mkdir(exist_ok=True)
    out = out_dir / "OUT.csv"
    out.write_bytes(b"precious\n")
    before = os.stat(out).st_mtime_ns
    proc = run("forward", *args, "-o", out)
    line = one_error_line(proc, *needles)
    assert line.startswith("urdfdyn: error: "), line
    assert proc.out == ""
    assert sorted(os.listdir(out_dir)) == ["OUT.csv"], "a temporary file was left behind"
    assert out.read_bytes() == b"precious\n" and os.stat(out).st_mtime_ns == before
    # without -o: nothing on stdout either (everything is checked before writing)
    proc = run("forward", *args)
    one_error_line(proc, *needles)
    assert proc.out == ""
    return line


@pytest.mark.parametrize("case", list(CSV_ERRORS))
def test_torque_csv_errors(tmp_path, case):
    make, needles = CSV_ERRORS[case]
    csv = tmp_path / "tau.csv"
    csv.write_text(make(), encoding="utf-8")
    line = _check_no_output(tmp_path, [PLANAR, csv, "--q0", "0", "0"], [csv, *needles])
    assert line.startswith(f"urdfdyn: error: {csv}: "), line


def test_mimic_torque_column_is_an_error(tmp_path):
    names = urdfdyn.load(PANDA).joint_names
    header = ["t", *(f"tau_{j}" for j in names), "tau_panda_finger_joint2"]
    rows = [[repr(i / 1000)] + ["0"] * (len(names) + 1) for i in range(3)]
    csv = tmp_path / "tau.csv"
    csv.write_text(_tau_text(header, rows), encoding="utf-8")
    _check_no_output(tmp_path, [PANDA, csv, "--q0", *["0"] * 8],
                     [csv, "column 'tau_panda_finger_joint2'", "mimic of 'panda_finger_joint1'"])


STATE_ERRORS = {
    "q0 too few": (["--q0", "0.1"], ["--q0: expected 2 values", "(joint1, joint2)", "got 1"]),
    "q0 too many": (["--q0", "0.1,0.2,0.3"], ["--q0: expected 2 values", "got 3"]),
    "q0 not a number": (["--q0", "0.1", "x"], ["--q0: value 2 ('joint2'): 'x' is not a number"]),
    "q0 nan": (["--q0", "nan", "0"], ["--q0", "'nan' is not a finite number"]),
    "q0 mixed": (["--q0", "joint1=0.1", "0.2"], ["--q0: give either 2 plain values", "not a mix"]),
    "q0 unknown name": (
        ["--q0", "joint1=0.1", "elbow=0.2"], ["--q0: no coordinate named 'elbow'", "joint1, joint2"]
    ),
    "q0 name twice": (["--q0", "joint1=0.1", "joint1=0.2"], ["--q0: 'joint1' given twice"]),
    "q0 name missing": (["--q0", "joint2=0.1"], ["--q0: missing 'joint1'"]),
    "q0 empty value": (["--q0", "0.1,,0.2"], ["--q0: empty value"]),
    "qd0 count": (["--q0", "0", "0", "--qd0", "1"], ["--qd0: expected 2 values", "got 1"]),
    "qd0 bad value": (["--q0", "0", "0", "--qd0", "joint1=1", "joint2=inf"],
                      ["--qd0: 'joint2': 'inf' is not a finite number"]),
    "substeps": (["--q0", "0", "0", "--substeps", "0"], ["--substeps: must be at least 1"]),
    "gravity nan": (["--q0", "0", "0", "--gravity", "0", "nan", "0"], ["--gravity"]),
}


@pytest.mark.parametrize("case", list(STATE_ERRORS))
def test_option_errors(tmp_path, case):
    opts, needles = STATE_ERRORS[case]
    csv = tmp_path / "tau.csv"
    csv.write_text(_tau_text(), encoding="utf-8")
    _check_no_output(tmp_path, [PLANAR, csv, *opts], needles)


def test_mimic_joint_in_q0_is_named(tmp_path):
    csv = tmp_path / "tau.csv"
    names = urdfdyn.load(PANDA).joint_names
    header = ["t", *(f"tau_{j}" for j in names)]
    csv.write_text(_tau_text(header, [[repr(i / 1000)] + ["0"] * 8 for i in range(3)]))
    q0 = [f"{j}=0" for j in names] + ["panda_finger_joint2=0"]
    _check_no_output(tmp_path, [PANDA, csv, "--q0", *q0],
                     ["--q0: joint 'panda_finger_joint2' is a coupled mimic of "
                      "'panda_finger_joint1'"])


def test_divergence_is_an_error_without_output(tmp_path):
    """A step far too large for the torque: the state overflows; nothing is written."""
    rows = [[repr(float(i)), "1e150", "-1e150"] for i in range(40)]
    csv = tmp_path / "tau.csv"
    csv.write_text(_tau_text(rows=rows), encoding="utf-8")
    _check_no_output(tmp_path, [PLANAR, csv, "--q0", "0", "0"],
                     [csv, "diverged in the step from t =", "--substeps"])


def test_missing_files_and_missing_q0(tmp_path):
    csv = tmp_path / "tau.csv"
    csv.write_text(_tau_text(), encoding="utf-8")
    one_error_line(run("forward", tmp_path / "none.urdf", csv, "--q0", "0", "0"), "no such file")
    one_error_line(run("forward", PLANAR, tmp_path / "none.csv", "--q0", "0", "0"),
                   "none.csv", "no such file")
    one_error_line(run("forward", PLANAR, csv, "--q0", "0", "0", "-o", tmp_path / "no" / "o.csv"),
                   "does not exist")
    proc = run("forward", PLANAR, csv)  # argparse: usage line and the error
    assert proc.returncode == 2 and "--q0" in proc.err and "Traceback" not in proc.err


def test_forward_help_documents_the_contract():
    text = run("forward", "--help", check_rc=0).out
    for needle in ("tau_J", "strictly increasing", "uniform or", "at least 2 rows",
                   "Zero-order hold", "NAME=VALUE", "--substeps", "semi_implicit_euler",
                   "q_J, qd_J, qdd_J", "FD(q_k, qd_k, tau_k)", "urdfdyn inverse ROBOT.urdf OUT.csv",
                   "repr(float)", "--gravity", "line 1"):
        assert needle in text, needle
    assert "urdfdyn forward" in run("--help", check_rc=0).out


def test_q0_forms_agree_and_stdout_equals_file(tmp_path):
    """Positional (spaces or commas) and NAME=VALUE forms give the same bytes; -o and stdout
    too; the output does not depend on the block size of the integration."""
    rng = np.random.default_rng(5)
    n = 2500  # more than two blocks of urdfdyn_cli.forward.BLOCK_ROWS
    t = np.arange(n) * 1e-3
    tau = rng.normal(0.0, 1.0, (n, 2))
    csv = write_torques(tmp_path / "tau.csv", t, tau, PLANAR_NAMES)
    a = run("forward", PLANAR, csv, "--q0", "0.25", "-0.5", "--qd0", "1", "0", check_rc=0).out
    b = run("forward", PLANAR, csv, "--q0=0.25,-0.5", "--qd0", "joint2=0", "joint1=1.0",
            check_rc=0).out
    assert a == b
    out = tmp_path / "o.csv"
    run("forward", PLANAR, csv, "--q0", "joint2=-0.5,joint1=0.25", "--qd0", "1,0", "-o", out,
        check_rc=0)
    assert out.read_text(encoding="utf-8") == a
    # one call of the library over the whole table, no blocks
    from urdfdyn.simulate import simulate_sampled

    model = urdfdyn.load(PLANAR)
    sim = simulate_sampled(model, [0.25, -0.5], [1.0, 0.0], t, tau)
    _, cols = read_table(out)
    for lv, arr in (("q_", sim.q), ("qd_", sim.qd), ("qdd_", sim.qdd)):
        got = np.column_stack([cols[lv + j] for j in PLANAR_NAMES])
        np.testing.assert_array_equal(got, arr, err_msg=f"{lv}*: CLI blocks vs one call")
