"""Fixed-step simulation: integrate M(q) q̈ = τ − C(q, q̇) q̇ − N(q) from an initial state.

Each step calls :func:`urdfdyn.dynamics.forward_dynamics` (Cholesky of the mass matrix, never
an explicit inverse). Two integrators:

- ``"rk4"``: the classical 4th-order Runge–Kutta method on the state x = (q, q̇);
- ``"semi_implicit_euler"``: q̇_{k+1} = q̇_k + dt q̈_k, then q_{k+1} = q_k + dt q̇_{k+1}
  (1st order; cheaper, one forward-dynamics call per step).

The time grid of :func:`simulate` is t_k = k dt, k = 0..N (no accumulated round-off: t is
computed as k·dt); :func:`simulate_sampled` integrates a torque table on its own grid t_k
(uniform or not, K substeps per interval), as ``urdfdyn forward`` does.

For :func:`simulate` the torque is either

- an array ``tau`` (N, nq): **zero-order hold**, row k acts on the whole interval
  [t_k, t_{k+1}) (every RK4 stage of step k uses row k); N, the number of steps, is
  ``len(tau)``; or
- a callable ``tau(t, q, qd) -> (nq,)``: a continuous-time torque law, evaluated at every
  RK4 stage (t_k, t_k + dt/2, t_k + dt) and at the samples, so a smooth law keeps RK4's 4th
  order; ``n_steps`` gives N.

>>> import urdfdyn, numpy as np
>>> m = urdfdyn.load_string('''<robot name="p"><link name="base"/>
...   <link name="bob"><inertial><origin xyz="0 0 -2"/><mass value="3"/>
...     <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
...   <joint name="swing" type="continuous"><parent link="base"/><child link="bob"/>
...     <axis xyz="1 0 0"/></joint></robot>''')
>>> traj = simulate(m, [0.0], [0.0], np.full((100, 1), 12.0), 0.01, gravity=(0, 0, 0))
>>> traj.t.shape, traj.q.shape, round(float(traj.q[-1, 0]), 12)   # θ = ½ (τ / m l²) t²
((101,), (101, 1), 0.5)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import GRAVITY, batch_states, forward_dynamics
from .errors import TrajectoryError
from .model import Model

Array = NDArray[np.float64]

TorqueLaw = Callable[[float, Array, Array], ArrayLike]
"""tau(t, q (nq,), qd (nq,)) -> (nq,) joint forces at time t and state (q, qd)."""

METHODS = ("rk4", "semi_implicit_euler")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated trajectory on the grid t_k = k dt, k = 0..N (read-only arrays).

    - ``t`` (N+1,): sample times, s;
    - ``q``, ``qd`` (N+1, nq): positions and velocities at t_k, in ``model.joint_names``
      order (row 0 is the initial state);
    - ``qdd`` (N+1, nq): forward dynamics at each sample, q̈_k = FD(q_k, q̇_k, τ_k), with τ_k
      the torque row k (the last row N reuses row N−1, the torque held until t_N) or
      ``tau(t_k, q_k, qd_k)`` for a torque law;
    - ``tau`` (N+1, nq): the τ_k used for ``qdd`` (so that ID(q, qd, qdd) = tau row by row).
    """

    t: Array
    q: Array
    qd: Array
    qdd: Array
    tau: Array


def simulate(
    model: Model,
    q0: ArrayLike,
    qd0: ArrayLike,
    tau: ArrayLike | TorqueLaw,
    dt: float,
    *,
    n_steps: int | None = None,
    method: str = "rk4",
    gravity: ArrayLike = GRAVITY,
) -> Trajectory:
    """Integrate the equations of motion from (q0, qd0) (nq,) each, with a fixed step ``dt``.

    ``tau``: (N, nq) torque rows, zero-order hold (row k on [t_k, t_{k+1})), or a callable
    ``tau(t, q, qd) -> (nq,)`` evaluated at every stage (then ``n_steps`` = N is required).
    ``method``: ``"rk4"`` or ``"semi_implicit_euler"`` (see the module docstring).
    ``gravity`` (3,): in the root link frame. Returns a :class:`Trajectory` of N+1 samples.

    Raises :class:`~urdfdyn.errors.TrajectoryError` for a bad shape, a non-finite value, a
    non-positive ``dt``, or a state that becomes non-finite (the step is too large), and
    :class:`~urdfdyn.errors.SingularMassMatrixError` if the mass matrix is singular.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0.0):
        raise TrajectoryError(f"dt must be a positive finite number, got {dt!r}")
    q0, qd0 = batch_states(model, q0=q0, qd0=qd0)
    if q0.shape != (model.nq,):
        raise TrajectoryError(f"q0, qd0: one state (nq,) = ({model.nq},) expected, got {q0.shape}")

    torque = _torque_source(model, tau, n_steps)
    N = torque.n_steps
    t = np.arange(N + 1) * dt  # t_k = k dt exactly, not a running sum
    q = np.empty((N + 1, model.nq))
    qd = np.empty((N + 1, model.nq))
    q[0], qd[0] = q0, qd0

    def accel(k: int, s: float, qs: Array, qds: Array) -> Array:
        """q̈ at time s = t_k + (stage offset) of step k."""
        return forward_dynamics(model, qs, qds, torque(k, s, qs, qds), gravity=gravity)

    for k in range(N):
        q[k + 1], qd[k + 1], _ = _step(partial(accel, k), t[k], q[k], qd[k], dt, method)
        if not (np.all(np.isfinite(q[k + 1])) and np.all(np.isfinite(qd[k + 1]))):
            raise TrajectoryError(
                f"simulation of '{model.name}' diverged at step {k + 1} (t = {t[k + 1]:g} s) "
                f"with {method}, dt = {dt:g}: reduce dt"
            )

    # Samples: τ_k (row k, the last row held at t_N; or the law at (t_k, q_k, q̇_k)), q̈_k.
    tau_s = torque.samples(t, q, qd)
    qdd = forward_dynamics(model, q, qd, tau_s, gravity=gravity)
    return Trajectory(*(_readonly(a) for a in (t, q, qd, qdd, tau_s)))


def simulate_sampled(
    model: Model,
    q0: ArrayLike,
    qd0: ArrayLike,
    t: ArrayLike,
    tau: ArrayLike,
    *,
    method: str = "rk4",
    substeps: int = 1,
    gravity: ArrayLike = GRAVITY,
) -> Trajectory:
    """Integrate a sampled torque table on its own time grid, from (q0, qd0) at t[0].

    ``t`` (N,): strictly increasing sample times (uniform or not), N ≥ 1; step k is
    [t_k, t_{k+1}). ``tau`` (N, nq): zero-order hold, row k acts on the whole step k (every
    stage of every substep); the last row acts after t_{N−1} and only enters q̈ there.
    ``substeps`` K ≥ 1: each step is integrated as K equal substeps of ``method`` (``"rk4"``
    or ``"semi_implicit_euler"``), the torque held. ``gravity`` (3,): in the root link frame.

    Returns a :class:`Trajectory` of the N samples: ``t`` (a copy), ``q``, ``qd`` (row 0 the
    initial state), ``qdd`` with q̈_k = FD(q_k, q̇_k, τ_k) (so ID(q, q̇, q̈) = ``tau`` row by
    row, up to rounding), ``tau``. With t_k = k dt and K = 1 the states are those of
    :func:`simulate` on the first N−1 rows (up to the rounding of t_{k+1} − t_k vs dt).

    Raises :class:`~urdfdyn.errors.TrajectoryError` for bad shapes, non-finite values, t not
    strictly increasing, or a state that becomes non-finite (the step is too large), and
    :class:`~urdfdyn.errors.SingularMassMatrixError` if the mass matrix is singular.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    substeps = int(substeps)
    q0, qd0 = batch_states(model, q0=q0, qd0=qd0)
    if q0.shape != (model.nq,):
        raise TrajectoryError(f"q0, qd0: one state (nq,) = ({model.nq},) expected, got {q0.shape}")
    t = np.array(t, dtype=float)
    if t.ndim != 1 or len(t) < 1 or not np.all(np.isfinite(t)):
        raise TrajectoryError(f"t: expected N ≥ 1 finite sample times (N,), got shape {t.shape}")
    (table,) = batch_states(model, tau=tau)
    if table.shape != (len(t), model.nq):
        raise TrajectoryError(
            f"tau: expected shape (N, nq) = ({len(t)}, {model.nq}) like t, got {table.shape}"
        )
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        k = int(bad[0])
        raise TrajectoryError(
            f"t must be strictly increasing: t[{k + 1}] = {float(t[k + 1])!r} ≤ "
            f"t[{k}] = {float(t[k])!r}"
        )
    N = len(t)
    table = np.array(table, dtype=float)  # a copy: the result does not alias the input
    q = np.empty((N, model.nq))
    qd = np.empty((N, model.nq))
    qdd = np.empty((N, model.nq))
    q[0], qd[0] = q0, qd0

    for k in range(N):
        # The torque of step k, held over [t_k, t_{k+1}).
        def accel(s: float, qs: Array, qds: Array, tau_k: Array = table[k]) -> Array:
            return forward_dynamics(model, qs, qds, tau_k, gravity=gravity)

        if k == N - 1:
            # Last sample: no step, only q̈ = FD(q, q̇, τ).
            qdd[k] = accel(t[k], q[k], qd[k])
            break
        # K substeps of h = (t_{k+1} − t_k) / K; the first one's q̈ is FD(q_k, q̇_k, τ_k).
        h = (t[k + 1] - t[k]) / substeps
        qs, qds = q[k], qd[k]
        try:
            # Overflow shows up as a non-finite state, or as a non-finite stage state that
            # forward_dynamics rejects (the only TrajectoryError it can raise here: the state
            # at t_k and the torque are finite): the step is too large, reported below.
            with np.errstate(over="ignore", invalid="ignore"):
                for j in range(substeps):
                    qs, qds, a = _step(accel, t[k] + j * h, qs, qds, h, method)
                    if j == 0:
                        qdd[k] = a
            finite = bool(np.all(np.isfinite(qs)) and np.all(np.isfinite(qds)))
        except TrajectoryError:
            finite = False
        if not finite:
            raise TrajectoryError(
                f"simulation of '{model.name}' diverged in the step from t = {float(t[k])!r} "
                f"to t = {float(t[k + 1])!r} s with {method}, {substeps} substep"
                f"{'s' if substeps > 1 else ''}: the state became non-finite (either the step "
                f"is too large: try more substeps, or the torque or the state is too large)"
            )
        q[k + 1], qd[k + 1] = qs, qds
    return Trajectory(*(_readonly(a) for a in (t, q, qd, qdd, table)))


Acceleration = Callable[[float, Array, Array], Array]
"""q̈(s, q, qd) at time s and state (q, qd) (forward dynamics with the step's torque)."""


def _step(
    accel: Acceleration, tk: float, qk: Array, qdk: Array, dt: float, method: str
) -> tuple[Array, Array, Array]:
    """One step of length ``dt`` from (qk, qdk) at time tk: (q_{k+1}, qd_{k+1}, q̈(tk, qk, qdk))."""
    if method == "rk4":
        # Classical RK4 on ẋ = (q̇, q̈(q, q̇)): four forward-dynamics calls per step.
        a1 = accel(tk, qk, qdk)
        q2, qd2 = qk + 0.5 * dt * qdk, qdk + 0.5 * dt * a1
        a2 = accel(tk + 0.5 * dt, q2, qd2)
        q3, qd3 = qk + 0.5 * dt * qd2, qdk + 0.5 * dt * a2
        a3 = accel(tk + 0.5 * dt, q3, qd3)
        q4, qd4 = qk + dt * qd3, qdk + dt * a3
        a4 = accel(tk + dt, q4, qd4)
        q_next = qk + dt / 6.0 * (qdk + 2.0 * qd2 + 2.0 * qd3 + qd4)
        qd_next = qdk + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_next, qd_next, a1
    # Semi-implicit (symplectic) Euler: velocity first, then position with the new one.
    a1 = accel(tk, qk, qdk)
    qd_next = qdk + dt * a1
    return qk + dt * qd_next, qd_next, a1


@dataclass(frozen=True)
class _TorqueSource:
    """τ for step k at time s and state (q, qd): a row of a table or a torque law."""

    n_steps: int
    table: Array | None
    law: TorqueLaw | None
    nq: int

    def __call__(self, k: int, s: float, q: Array, qd: Array) -> Array:
        if self.table is not None:
            return self.table[k]  # zero-order hold over [t_k, t_{k+1})
        return self._evaluate(s, q, qd)

    def _evaluate(self, s: float, q: Array, qd: Array) -> Array:
        assert self.law is not None
        out = np.asarray(self.law(s, q.copy(), qd.copy()), dtype=float)
        if out.shape != (self.nq,) or not np.all(np.isfinite(out)):
            raise TrajectoryError(
                f"tau({s:g}, q, qd) must return {self.nq} finite numbers, got "
                f"shape {out.shape}" + ("" if out.shape != (self.nq,) else f": {out}")
            )
        return out

    def samples(self, t: Array, q: Array, qd: Array) -> Array:
        """(N+1, nq) τ_k at every sample (the table's last row repeated for t_N)."""
        if self.table is not None:
            return np.concatenate([self.table, self.table[-1:]], axis=0)
        return np.array([self._evaluate(tk, qk, qdk) for tk, qk, qdk in zip(t, q, qd, strict=True)])


def _torque_source(model: Model, tau: ArrayLike | TorqueLaw, n_steps: int | None) -> _TorqueSource:
    if callable(tau):
        if n_steps is None or int(n_steps) != n_steps or n_steps < 1:
            raise TrajectoryError(
                f"a torque law tau(t, q, qd) needs n_steps, a positive integer; got {n_steps!r}"
            )
        return _TorqueSource(int(n_steps), None, tau, model.nq)
    (table,) = batch_states(model, tau=tau)
    if table.ndim != 2 or len(table) < 1:
        raise TrajectoryError(f"tau: expected shape (N, nq) with N ≥ 1, got {table.shape}")
    if n_steps is not None and n_steps != len(table):
        raise TrajectoryError(f"n_steps = {n_steps} but tau has {len(table)} rows")
    return _TorqueSource(len(table), np.ascontiguousarray(table), None, model.nq)


def _readonly(a: Array) -> Array:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a
