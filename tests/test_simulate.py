"""The simulator (``urdfdyn.simulate``): energy conservation, the pendulum's period, and
reproducing a reference trajectory from its inverse-dynamics torques.

Energy drift is measured as max_t |E(t) − E(0)| / max_t T(t): relative to the kinetic energy
exchanged, not to |E| (whose value depends on the arbitrary zero of the potential).
"""

from __future__ import annotations

import re
import warnings
from functools import cache

import numpy as np
import pytest
from robotdata import ROBOTS, example_robot_data_dir

import urdfdyn
from urdfdyn import dynamics, lagrangian
from urdfdyn.simulate import Trajectory, simulate, simulate_sampled

# The Panda mounted on a ceiling (gravity along +z of its base): q = 0, the arm straight
# along +z, is then a stable equilibrium and the arm swings without whipping its wrist.
CEILING = (0.0, 0.0, 9.81)


@cache
def _panda() -> urdfdyn.Model:
    d = example_robot_data_dir()
    if d is None:
        pytest.fail("example-robot-data is not installed: pip install '.[test]'")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", urdfdyn.UrdfWarning)
        return urdfdyn.load(d / "panda_description/urdf/panda.urdf")  # mimic coupled, nq = 8


def _swing_start(model: urdfdyn.Model) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-0.4, 0.4, model.nq)
    qd0 = rng.normal(0.0, 0.3, model.nq)
    q0[-1], qd0[-1] = 0.02, 0.0  # the (coupled) finger, half open, at rest
    return q0, qd0


def _energy_drift(model, traj: Trajectory, gravity) -> float:
    T = lagrangian.kinetic_energy(model, traj.q, traj.qd)
    E = T + lagrangian.potential_energy(model, traj.q, gravity=gravity)
    return float(np.abs(E - E[0]).max() / T.max())


@cache
def _swing(method: str, dt: float, seconds: float = 2.0) -> tuple[Trajectory, float]:
    model = _panda()
    q0, qd0 = _swing_start(model)
    n = round(seconds / dt)
    traj = simulate(model, q0, qd0, np.zeros((n, model.nq)), dt, method=method,
                    gravity=CEILING)
    return traj, _energy_drift(model, traj, CEILING)


def test_rk4_conserves_energy():
    """Unforced, undamped Panda (7-DoF arm + coupled finger), 2 s at dt = 5 ms: the drift is
    ~3e-7 (2e-8 at 2.5 ms: 4th order)."""
    traj, drift = _swing("rk4", 5e-3)
    assert traj.q.shape == (401, 8) and traj.t[-1] == pytest.approx(2.0, abs=1e-12)
    assert np.abs(traj.q - traj.q[0]).max() > 0.3, "the arm barely moved: vacuous test"
    assert drift <= 1e-6, f"panda RK4 dt=5ms: energy drift {drift:.3g} > 1e-6 over 2 s"


def test_semi_implicit_euler_energy_bounded_but_larger():
    """Semi-implicit Euler is 1st order: drift ~3.5e-2 at dt = 5 ms over 2 s, ≫ RK4's."""
    _, drift = _swing("semi_implicit_euler", 5e-3)
    _, drift_rk4 = _swing("rk4", 5e-3)
    assert drift <= 0.1, f"panda semi-implicit Euler: energy drift {drift:.3g} > 0.1"
    assert drift > 100 * drift_rk4, (drift, drift_rk4)


def test_trajectory_samples_are_consistent():
    """qdd at each sample is the forward dynamics of the sample's torque: ID(q, qd, qdd) = τ."""
    model = _panda()
    traj, _ = _swing("rk4", 5e-3)
    tau = dynamics.inverse_dynamics(model, traj.q, traj.qd, traj.qdd, gravity=CEILING)
    assert np.abs(tau - traj.tau).max() <= 1e-9
    assert np.array_equal(traj.t, np.arange(401) * 5e-3)
    with pytest.raises(ValueError):
        traj.q[0, 0] = 1.0  # read-only


# --------------------------------------------------------------------------- pendulum


def test_pendulum_small_oscillation_period():
    """robots/pendulum.urdf from θ₀ = 0.01 rad: the period is 2π √(l/g)(1 + θ₀²/16 + …)."""
    path = ROBOTS / "pendulum.urdf"
    text = path.read_text()
    length = float(re.search(r"\bl\s*=\s*([0-9.]+)\s*m\b", text).group(1))  # 0.742 m
    model = urdfdyn.load(path)
    g, theta0, dt = 9.81, 0.01, 5e-3
    T0 = 2 * np.pi * np.sqrt(length / g)
    n = round(3.2 * T0 / dt)
    traj = simulate(model, [theta0], [0.0], np.zeros((n, 1)), dt)
    # Upward zero crossings of θ, located by the cubic Hermite interpolant of (θ, θ̇).
    th, thd = traj.q[:, 0], traj.qd[:, 0]
    ks = np.flatnonzero((th[:-1] < 0) & (th[1:] >= 0))
    crossings = [_hermite_root(traj.t[k], dt, th[k], th[k + 1], thd[k], thd[k + 1])
                 for k in ks]
    assert len(crossings) >= 3
    period = float(np.mean(np.diff(crossings)))
    expected = T0 * (1 + theta0**2 / 16)
    assert abs(period / T0 - 1) <= 1e-4, f"pendulum period {period} vs 2π√(l/g) = {T0}"
    assert abs(period / expected - 1) <= 1e-7, (
        f"pendulum period {period} vs {expected} (with the θ₀²/16 correction)"
    )


def _hermite_root(t0: float, h: float, y0: float, y1: float, d0: float, d1: float) -> float:
    """Root in [t0, t0 + h] of the cubic Hermite interpolant, by Newton from the secant."""
    s = y0 / (y0 - y1)
    for _ in range(20):
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        f = h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1
        df = ((6 * s**2 - 6 * s) * (y0 - y1) + (3 * s**2 - 4 * s + 1) * h * d0
              + (3 * s**2 - 2 * s) * h * d1)
        s -= f / df
    return t0 + s * h


# --------------------------------------------------------------------------- reference


def _reference(model: urdfdyn.Model):
    """A smooth reference q(t) = c + a sin(ω t + φ) per coordinate, and its derivatives."""
    rng = np.random.default_rng(1)
    c = rng.uniform(-0.5, 0.5, model.nq)
    a = rng.uniform(0.2, 0.5, model.nq)
    w = rng.uniform(1.0, 3.0, model.nq)
    phi = rng.uniform(0, 2 * np.pi, model.nq)
    c[-1], a[-1] = 0.02, 0.01  # the finger stays within its stroke

    def ref(t):
        t = np.asarray(t, dtype=float)[..., None]
        s, co = np.sin(w * t + phi), np.cos(w * t + phi)
        return c + a * s, a * w * co, -a * w**2 * s

    return ref


def test_inverse_dynamics_torques_reproduce_the_reference():
    """τ(t) = ID(q_ref(t), q̇_ref(t), q̈_ref(t)) fed open-loop to RK4 reproduces q_ref: as a
    torque law (evaluated at the stages) the error is 4th order, 1.6e-7 rad (8.4e-7 rad/s) at
    dt = 5 ms over 1 s. As a zero-order-hold table, row k = τ(t_k + dt/2) (the interval's
    midpoint) gives a 2nd-order error, 5.0e-4 rad; row k = τ(t_k) would be 1st order, 0.099 rad."""
    model = _panda()
    ref = _reference(model)
    dt, n = 5e-3, 200
    t = np.arange(n + 1) * dt
    q_ref, qd_ref, _ = ref(t)

    def law(s, q, qd):
        return dynamics.inverse_dynamics(model, *ref(s))

    traj = simulate(model, q_ref[0], qd_ref[0], law, dt, n_steps=n)
    err_q = np.abs(traj.q - q_ref).max()
    err_qd = np.abs(traj.qd - qd_ref).max()
    assert err_q <= 1e-6 and err_qd <= 5e-6, (
        f"panda RK4 torque law: |q − q_ref| = {err_q:.3g}, |qd − qd_ref| = {err_qd:.3g}"
    )

    table = dynamics.inverse_dynamics(model, *ref(t[:-1] + dt / 2))  # (n, nq), held
    zoh = simulate(model, q_ref[0], qd_ref[0], table, dt)
    err_zoh = np.abs(zoh.q - q_ref).max()
    assert err_zoh <= 2e-3, f"panda RK4 zero-order hold (midpoints): |q − q_ref| = {err_zoh:.3g}"
    assert err_zoh > 100 * err_q


# --------------------------------------------------------------------------- errors


def test_bad_arguments():
    model = _panda()
    q0, qd0 = _swing_start(model)
    zeros = np.zeros((3, model.nq))
    with pytest.raises(urdfdyn.TrajectoryError, match="dt"):
        simulate(model, q0, qd0, zeros, 0.0)
    with pytest.raises(urdfdyn.TrajectoryError, match="tau"):
        simulate(model, q0, qd0, np.zeros((3, model.nq + 1)), 1e-3)
    with pytest.raises(urdfdyn.TrajectoryError, match="n_steps"):
        simulate(model, q0, qd0, lambda t, q, qd: np.zeros(model.nq), 1e-3)
    with pytest.raises(urdfdyn.TrajectoryError, match="finite"):
        simulate(model, q0, qd0, lambda t, q, qd: np.full(model.nq, np.nan), 1e-3, n_steps=2)
    with pytest.raises(ValueError, match="method"):
        simulate(model, q0, qd0, zeros, 1e-3, method="euler")


# --------------------------------------------------------------------------- sampled tables


def _sampled_case():
    model = _panda()
    q0, qd0 = _swing_start(model)
    rng = np.random.default_rng(4)
    n = 60
    tau = rng.normal(0.0, 2.0, (n, model.nq))
    tau[:, -1] = rng.normal(0.0, 0.05, n)  # the light finger
    return model, q0, qd0, tau


@pytest.mark.parametrize("method", ["rk4", "semi_implicit_euler"])
def test_sampled_on_a_uniform_grid_is_simulate(method):
    """simulate_sampled on t_k = k dt takes the steps of simulate on the first N−1 rows;
    qdd is FD(q_k, q̇_k, τ_k) at every row, the last row's torque included."""
    model, q0, qd0, tau = _sampled_case()
    dt = 2e-3
    t = 0.5 + np.arange(len(tau)) * dt  # the grid need not start at 0
    got = simulate_sampled(model, q0, qd0, t, tau, method=method, gravity=CEILING)
    ref = simulate(model, q0, qd0, tau[:-1], dt, method=method, gravity=CEILING)
    scale = 1 + np.abs(ref.qd).max()
    assert np.abs(got.q - ref.q).max() <= 1e-12 * scale, "q: sampled vs simulate"
    assert np.abs(got.qd - ref.qd).max() <= 1e-11 * scale, "qd: sampled vs simulate"
    assert np.array_equal(got.t, t) and np.array_equal(got.tau, tau)
    back = dynamics.inverse_dynamics(model, got.q, got.qd, got.qdd, gravity=CEILING)
    err = np.abs(back - tau).max() / np.abs(tau).max()
    assert err <= 1e-9, f"ID(q, qd, qdd) vs the torque rows: relative {err:.3g}"
    tau[0, 0] += 1.0
    assert got.tau[0, 0] != tau[0, 0], "the result aliases the input torque array"


def test_sampled_substeps_and_non_uniform_grid():
    """K substeps of an interval are K steps of simulate with the row repeated K times, on a
    non-uniform grid too (each interval its own step)."""
    model, q0, qd0, tau = _sampled_case()
    t = np.array([0.0, 1e-3, 4e-3, 4.5e-3])
    got = simulate_sampled(model, q0, qd0, t, tau[:4], substeps=3, gravity=CEILING)
    q, qd = q0, qd0
    for k in range(3):
        dt = (t[k + 1] - t[k]) / 3
        ref = simulate(model, q, qd, np.repeat(tau[k:k + 1], 3, axis=0), dt, gravity=CEILING)
        q, qd = ref.q[-1], ref.qd[-1]
        assert np.abs(got.q[k + 1] - q).max() <= 1e-13, f"q after interval {k} (3 substeps)"
        assert np.abs(got.qd[k + 1] - qd).max() <= 1e-12, f"qd after interval {k}"
        q, qd = got.q[k + 1], got.qd[k + 1]


def test_sampled_in_pieces_is_bit_identical():
    """Integrating rows [0, 31] then [31, N) from the state at row 31 changes no bit (the CLI
    integrates in blocks)."""
    model, q0, qd0, tau = _sampled_case()
    t = np.cumsum(np.r_[0.0, np.random.default_rng(2).uniform(1e-3, 3e-3, len(tau) - 1)])
    whole = simulate_sampled(model, q0, qd0, t, tau, gravity=CEILING)
    a = simulate_sampled(model, q0, qd0, t[:32], tau[:32], gravity=CEILING)
    b = simulate_sampled(model, a.q[-1], a.qd[-1], t[31:], tau[31:], gravity=CEILING)
    for name in ("q", "qd", "qdd"):
        joined = np.concatenate([getattr(a, name)[:-1], getattr(b, name)])
        assert np.array_equal(joined, getattr(whole, name)), name


def test_sampled_bad_arguments():
    model, q0, qd0, tau = _sampled_case()
    t = np.arange(len(tau)) * 1e-3
    with pytest.raises(urdfdyn.TrajectoryError, match=r"strictly increasing: t\[3\] = 0.002"):
        simulate_sampled(model, q0, qd0, np.r_[t[:3], t[2:-1]], tau)
    with pytest.raises(urdfdyn.TrajectoryError, match="like t"):
        simulate_sampled(model, q0, qd0, t[:-1], tau)
    with pytest.raises(ValueError, match="substeps"):
        simulate_sampled(model, q0, qd0, t, tau, substeps=0)
    with pytest.raises(ValueError, match="method"):
        simulate_sampled(model, q0, qd0, t, tau, method="euler")
    with pytest.raises(urdfdyn.TrajectoryError, match=r"diverged in the step from t = 0\.0 to"):
        simulate_sampled(model, q0, qd0, t * 1e3, np.full_like(tau, 1e200))
