"""The regression comparison with Pinocchio (needs the ``pin`` extra).

One implementation serves the test suite's oracle tests and ``urdfdyn validate``. A URDF is
loaded in both libraries, the coordinates are matched **by joint name** (Pinocchio's
continuous joints take (cos θ, sin θ), its mimic joints are coupled with ``mimic=True``),
and every quantity is evaluated on the same states. The error measure of every quantity is

    max_rel = max over entries of |ours − pinocchio| / (1 + |pinocchio|)

and a quantity passes when ``max_rel <= tolerance`` (1e-9 by default).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import dynamics, kinematics, lagrangian, spatial
from .errors import SingularMassMatrixError
from .model import Model
from .urdf import load

Array = NDArray[np.float64]

TOLERANCE = 1e-9


class PinocchioUnavailable(ImportError):  # noqa: N818 (named in the CLI contract)
    """Pinocchio is not installed."""

    def __init__(self) -> None:
        super().__init__(
            "the comparison with Pinocchio needs it installed: pip install 'urdfdyn[pin]'"
        )


def import_pinocchio() -> Any:
    """Import pinocchio or raise :class:`PinocchioUnavailable`."""
    try:
        import pinocchio
    except ImportError:
        raise PinocchioUnavailable() from None
    return pinocchio


@dataclass(frozen=True)
class QuantityResult:
    """Agreement of one quantity over all states."""

    name: str
    max_abs: float
    max_rel: float
    passed: bool
    note: str = ""  # why a quantity does not apply (e.g. a singular mass matrix)


@dataclass
class Report:
    """The comparison of one URDF."""

    source: str
    mimic: bool
    n_states: int
    tolerance: float
    nq: int
    coupling: str = "none"
    quantities: list[QuantityResult] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.quantities)

    def to_dict(self) -> dict[str, Any]:
        """The report as a JSON-able dict (a quantity that does not apply has null diffs)."""
        d = asdict(self)
        for r in d["quantities"]:
            for key in ("max_abs", "max_rel"):
                if not math.isfinite(r[key]):
                    r[key] = None
        d["passed"] = self.passed
        return d

    def table(self) -> list[str]:
        """The per-quantity lines of the text report: a header, then one aligned line per
        quantity (its diffs, PASS/FAIL, and why it does not apply when it does not)."""
        width = max([24] + [len(r.name) for r in self.quantities])

        def num(x: float) -> str:
            return f"{x:>14.3e}" if math.isfinite(x) else f"{'n/a':>14}"

        lines = [f"  {'quantity':<{width}} {'max abs diff':>14} {'max rel diff':>14}  result"]
        for r in self.quantities:
            result = "PASS" if r.passed else "FAIL"
            if r.note:
                why = r.note[len("n/a: "):] if r.note.startswith("n/a: ") else r.note
                result += f" (not applicable: {why})"
            lines.append(f"  {r.name:<{width}} {num(r.max_abs)} {num(r.max_rel)}  {result}")
        return lines

    def __str__(self) -> str:
        lines = [
            f"{self.source}: nq = {self.nq}, {self.n_states} states, mimic "
            f"{'coupled' if self.mimic else 'independent'} (oracle coupling: {self.coupling}), "
            f"tolerance {self.tolerance:g}",
            *self.table(),
        ]
        lines.append("PASS" if self.passed else "FAIL")
        return "\n".join(lines)


class PinocchioOracle:
    """Pinocchio's model of a URDF, with the map between its coordinates and urdfdyn's.

    Pinocchio loads mimic joints coupled (``mimic=True``) where it can. Where it cannot (it
    rejects a mimic joint that comes before its driving joint in its own joint order, e.g.
    the full Talos), the oracle loads them independent and urdfdyn's coupling
    θ = S q + offset is applied around it (``self.coupling == "projected"``); that checks
    the dynamics of every joint, and the coupling against the URDF's numbers.
    """

    def __init__(
        self,
        model: Model,
        path: str | os.PathLike[str],
        *,
        mimic: bool = True,
        project: bool = False,
    ):
        pin = import_pinocchio()
        self.pin = pin
        self.model = model
        self.path = path
        self.coupling = "pinocchio" if mimic else "none"
        try:
            if project:
                raise ValueError("mimic coupling projected on request")
            self.pin_model = pin.buildModelFromUrdf(str(path), mimic=mimic)
        except ValueError as e:
            if not (mimic and "mimic" in str(e)):
                raise
            self.pin_model = pin.buildModelFromUrdf(str(path), mimic=False)
            self.coupling = "projected"
        self.pin_data = self.pin_model.createData()
        if self.coupling == "projected":
            names = [j.name for j in model.joints]
            self.S, self.offset = model.coordinate_matrix, model.joint_offset
        else:
            names = list(model.joint_names)
            self.S, self.offset = np.eye(model.nq), np.zeros(model.nq)
        named_joints = zip(self.pin_model.names, self.pin_model.joints, strict=True)
        pin_names = [
            name
            for name, joint in list(named_joints)[1:]  # [0] is the universe
            if joint.nv > 0 and "Mimic" not in joint.shortname()
        ]
        if sorted(pin_names) != sorted(names):
            raise AssertionError(
                f"{path}: the coordinates differ: urdfdyn has {sorted(names)}, "
                f"Pinocchio has {sorted(pin_names)}"
            )
        joints = [self.pin_model.joints[self.pin_model.getJointId(n)] for n in names]
        self.idx_q = np.array([j.idx_q for j in joints], dtype=int)
        self.idx_v = np.array([j.idx_v for j in joints], dtype=int)
        self.unit_complex = np.array([j.nq == 2 for j in joints], dtype=bool)

    def q(self, q: Array) -> Array:
        """Pinocchio configuration (nq_pin,) of one urdfdyn state q (nq,)."""
        theta = self.S @ q + self.offset
        Q = np.zeros(self.pin_model.nq)
        Q[self.idx_q] = np.where(self.unit_complex, np.cos(theta), theta)
        Q[self.idx_q[self.unit_complex] + 1] = np.sin(theta[self.unit_complex])
        return Q

    def v(self, qd: Array) -> Array:
        """Pinocchio velocity (or acceleration) vector of one urdfdyn vector."""
        V = np.zeros(self.pin_model.nv)
        V[self.idx_v] = self.S @ qd
        return V

    def vector(self, x: Array) -> Array:
        """urdfdyn's (nq,) force vector from a Pinocchio (nv,) one."""
        return np.asarray(x)[self.idx_v] @ self.S

    def matrix(self, X: Array) -> Array:
        """urdfdyn's (nq, nq) matrix from a Pinocchio (nv, nv) one: Sᵀ X S."""
        return self.S.T @ np.asarray(X)[np.ix_(self.idx_v, self.idx_v)] @ self.S

    def projected(self) -> PinocchioOracle:
        """The same comparison with the coupling applied by urdfdyn around an independent
        Pinocchio model: for the algorithms Pinocchio does not run on mimic joints."""
        if self.coupling in ("projected", "none"):
            return self
        oracle = PinocchioOracle(self.model, self.path, mimic=True, project=True)
        oracle.pin_model.gravity = self.pin_model.gravity
        return oracle

    def set_gravity(self, gravity: Array) -> None:
        self.pin_model.gravity.linear = np.asarray(gravity, dtype=float)

    def rnea(self, q: Array, qd: Array, qdd: Array) -> Array:
        pin, m, d = self.pin, self.pin_model, self.pin_data
        return self.vector(pin.rnea(m, d, self.q(q), self.v(qd), self.v(qdd)))


def random_states(model: Model, n_states: int, seed: int = 0) -> tuple[Array, Array, Array]:
    """``n_states`` random states (q, qd, qdd), each (n_states, nq): positions uniform within
    the limits (continuous joints within ±2π, so past ±π), velocities and accelerations
    standard normal."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(model.lower), model.lower, -2 * np.pi)
    upper = np.where(np.isfinite(model.upper), model.upper, 2 * np.pi)
    q = rng.uniform(lower, upper, size=(n_states, model.nq))
    qd = rng.normal(size=(n_states, model.nq))
    qdd = rng.normal(size=(n_states, model.nq))
    return q, qd, qdd


def relative_error(
    ours: Array, reference: Array, scale: Array | None = None
) -> tuple[float, float]:
    """(max |ours − ref|, max |ours − ref| / scale) over all entries (0, 0 if empty); the
    scale is 1 + |ref| elementwise unless given."""
    diff = np.abs(np.asarray(ours) - np.asarray(reference))
    if diff.size == 0:
        return 0.0, 0.0
    scale = 1.0 + np.abs(reference) if scale is None else scale
    return float(diff.max()), float((diff / scale).max())


Quantity = Callable[[Model, PinocchioOracle, Array, Array, Array, Array], tuple[Array, ...]]


def _per_state(f: Callable[..., Array], *arrays: Array) -> Array:
    return np.array([f(*state) for state in zip(*arrays, strict=True)])


def _inverse_dynamics(model, oracle, q, qd, qdd, gravity):
    ours = dynamics.inverse_dynamics(model, q, qd, qdd, gravity=gravity)
    return ours, _per_state(oracle.rnea, q, qd, qdd).reshape(ours.shape)


def tool_wrench_frames(model: Model) -> list[str]:
    """Frames that get a tool wrench in the comparison: the last link of q order's last
    joint, and the last link of the file (often a tool, sensor or fixed frame)."""
    frames = [model.joints[-1].child_link] if model.joints else []
    return list(dict.fromkeys([*frames, model.links[-1].name]))


def _inverse_dynamics_tool_wrenches(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    rng = np.random.default_rng(1)
    wrenches = {f: rng.normal(size=(len(q), 6)) for f in tool_wrench_frames(model)}
    ours = dynamics.inverse_dynamics(model, q, qd, qdd, gravity=gravity, tool_wrenches=wrenches)

    def rnea_fext(k, q_, qd_, qdd_):
        # Pinocchio's fext: the wrench ON each joint's body, in the joint frame: −Adᵀ_{h⁻¹} F_t.
        fext = [pin.Force.Zero() for _ in range(pm.njoints)]
        for frame, F in wrenches.items():
            link = model.link(frame)
            if link.body >= 0:
                F_joint = -spatial.Ad_inv_T_wrench(link.pose, F[k])
                joint_id = pm.getJointId(model.joints[link.body].name)
                fext[joint_id] = fext[joint_id] + pin.Force(F_joint[:3], F_joint[3:])
        return oracle.vector(pin.rnea(pm, pd, oracle.q(q_), oracle.v(qd_), oracle.v(qdd_), fext))

    return ours, _per_state(rnea_fext, np.arange(len(q)), q, qd, qdd).reshape(ours.shape)


def _mass_matrix(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    return lagrangian.mass_matrix(model, q), _per_state(
        lambda x: oracle.matrix(pin.crba(pm, pd, oracle.q(x))), q
    )


def _coriolis_matrix(model, oracle, q, qd, qdd, gravity):
    """Pinocchio 4.1's computeCoriolisMatrix is inconsistent on models with mimic joints
    (its C qd differs from its own rnea(q, qd, 0) and Ṁ − 2C is not skew, on the Panda), so
    with coupled mimic joints the coupling is projected around its independent model."""
    if oracle.coupling == "pinocchio" and model.n_joints > model.nq:
        oracle = oracle.projected()
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    return lagrangian.coriolis_matrix(model, q, qd), _per_state(
        lambda x, v: oracle.matrix(pin.computeCoriolisMatrix(pm, pd, oracle.q(x), oracle.v(v))),
        q,
        qd,
    )


def _gravity(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    ours = dynamics.gravity_forces(model, q, gravity=gravity)
    theirs = _per_state(
        lambda x: oracle.vector(pin.computeGeneralizedGravity(pm, pd, oracle.q(x))), q
    )
    return ours, theirs.reshape(ours.shape)


def _nonlinear_effects(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    ours = dynamics.nonlinear_effects(model, q, qd, gravity=gravity)
    theirs = _per_state(
        lambda x, v: oracle.vector(pin.nonLinearEffects(pm, pd, oracle.q(x), oracle.v(v))), q, qd
    )
    return ours, theirs.reshape(ours.shape)


def _forward_dynamics(model, oracle, q, qd, qdd, gravity):
    """qdd from τ (the given qdd reused as a torque sample) against Pinocchio's ``aba``
    (with a projected coupling: its crba and nonLinearEffects solved in the coordinates).

    Both are compared through Pinocchio's mass matrix, M_pin qdd, i.e. in units of joint
    force: a difference δ of accelerations shows as M δ. On ill-conditioned robots (iCub:
    cond(M) ≈ 6e7) two backward-stable solvers differ by cond(M)·ε in qdd itself, while
    M δ stays at ε relative to the scale of the terms of M qdd (iCub reaches
    |qdd| ≈ 1e10 rad/s² on its lightest links); this measure checks the accelerations to the
    precision the problem has.
    """
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    tau = qdd
    ours = dynamics.forward_dynamics(model, q, qd, tau, gravity=gravity)

    def aba(x, v, t):
        if oracle.coupling != "projected":
            return oracle.vector(pin.aba(pm, pd, oracle.q(x), oracle.v(v), oracle.v(t)))
        # θ = S q + offset: M_q = Sᵀ M S, bias_q = Sᵀ bias(θ, S qd), M_q qdd = τ − bias_q.
        M = oracle.matrix(pin.crba(pm, pd, oracle.q(x)))
        bias = oracle.vector(pin.nonLinearEffects(pm, pd, oracle.q(x), oracle.v(v)))
        return np.linalg.solve(M, t - bias)

    theirs = _per_state(aba, q, qd, tau).reshape(ours.shape)
    M_pin = _mass_matrix(model, oracle, q, qd, qdd, gravity)[1]
    # The scale of the terms of M qdd, per sample: 1 + ‖M‖∞ ‖qdd‖∞ (a backward-error scale).
    scale = 1.0 + np.abs(M_pin).sum(-1).max(-1, initial=0.0) * np.abs(theirs).max(-1, initial=0.0)
    return (
        (M_pin @ ours[..., None])[..., 0],
        (M_pin @ theirs[..., None])[..., 0],
        np.broadcast_to(scale[..., None], ours.shape),
    )


def _frame_placements(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    frames = [link.name for link in model.links]
    ids = [pm.getFrameId(f, pin.BODY) for f in frames]

    def placements(x):
        pin.framesForwardKinematics(pm, pd, oracle.q(x))
        return np.array([pd.oMf[i].homogeneous for i in ids])

    return kinematics.frame_poses(model, q, frames), _per_state(placements, q)


def _frame_jacobians(body: bool):
    def quantity(model, oracle, q, qd, qdd, gravity):
        pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
        frames = [link.name for link in model.links]
        ids = [pm.getFrameId(f, pin.BODY) for f in frames]
        ref = pin.LOCAL if body else pin.WORLD

        def jacobians(x):
            if pm.nv == 0:  # Pinocchio's computeJointJacobians crashes on an empty model
                return np.zeros((len(ids), 6, 0))
            Q = oracle.q(x)
            pin.computeJointJacobians(pm, pd, Q)
            pin.updateFramePlacements(pm, pd)
            return np.array(
                [
                    np.asarray(pin.getFrameJacobian(pm, pd, i, ref)).reshape(6, -1)[:, oracle.idx_v]
                    @ oracle.S
                    for i in ids
                ]
            )

        return kinematics.jacobians(model, q, frames, body=body), _per_state(jacobians, q)

    return quantity


def _kinetic_energy(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    return lagrangian.kinetic_energy(model, q, qd), _per_state(
        lambda x, v: pin.computeKineticEnergy(pm, pd, oracle.q(x), oracle.v(v)), q, qd
    )


def _potential_energy(model, oracle, q, qd, qdd, gravity):
    pin, pm, pd = oracle.pin, oracle.pin_model, oracle.pin_data
    return lagrangian.potential_energy(model, q, gravity=gravity), _per_state(
        lambda x: pin.computePotentialEnergy(pm, pd, oracle.q(x)), q
    )


QUANTITIES: dict[str, Quantity] = {
    "inverse_dynamics": _inverse_dynamics,
    "inverse_dynamics_fext": _inverse_dynamics_tool_wrenches,
    "mass_matrix": _mass_matrix,
    "coriolis_matrix": _coriolis_matrix,
    "gravity": _gravity,
    "nonlinear_effects": _nonlinear_effects,
    "forward_dynamics": _forward_dynamics,
    "frame_placements": _frame_placements,
    "jacobian_local": _frame_jacobians(body=True),
    "jacobian_world": _frame_jacobians(body=False),
    "kinetic_energy": _kinetic_energy,
    "potential_energy": _potential_energy,
}
"""Every compared quantity: name -> f(model, oracle, q, qd, qdd, gravity) -> (ours, theirs)
or (ours, theirs, scale),
with Pinocchio's function: rnea, rnea with fext, crba, computeCoriolisMatrix,
computeGeneralizedGravity, nonLinearEffects, aba, framesForwardKinematics, getFrameJacobian
(LOCAL and WORLD), computeKineticEnergy, computePotentialEnergy."""


def compare_with_pinocchio(
    path: str | os.PathLike[str],
    *,
    mimic: bool = True,
    n_states: int = 50,
    seed: int = 0,
    q: Array | None = None,
    qd: Array | None = None,
    qdd: Array | None = None,
    gravity: Array = dynamics.GRAVITY,
    tolerance: float = TOLERANCE,
    quantities: list[str] | None = None,
    oracle_path: str | os.PathLike[str] | None = None,
) -> Report:
    """Compare urdfdyn with Pinocchio on the URDF at ``path``.

    States are ``q, qd, qdd`` (N, nq) if given (urdfdyn's coordinate order; missing ``qd`` or
    ``qdd`` are zero), else ``n_states`` random ones. ``oracle_path`` makes Pinocchio load
    another file than urdfdyn (to show that the comparison can fail).
    """
    model = load(path, mimic=mimic)
    oracle = PinocchioOracle(model, oracle_path or path, mimic=mimic)
    oracle.set_gravity(np.asarray(gravity, dtype=float))
    if q is None:
        q, qd, qdd = random_states(model, n_states, seed)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.zeros_like(q) if qd is None else np.atleast_2d(np.asarray(qd, dtype=float))
    qdd = np.zeros_like(q) if qdd is None else np.atleast_2d(np.asarray(qdd, dtype=float))
    report = Report(str(path), mimic, len(q), tolerance, model.nq, oracle.coupling)
    for name in quantities or list(QUANTITIES):
        try:
            result = QUANTITIES[name](model, oracle, q, qd, qdd, gravity)
        except RuntimeError as e:  # "This algorithm does not support Joint Mimic type"
            if "Mimic" not in str(e):
                raise
            result = QUANTITIES[name](model, oracle.projected(), q, qd, qdd, gravity)
            name = f"{name} (projected)"
        except SingularMassMatrixError as e:
            report.quantities.append(QuantityResult(name, np.nan, np.nan, True, f"n/a: {e}"))
            continue
        max_abs, max_rel = relative_error(*result)
        report.quantities.append(QuantityResult(name, max_abs, max_rel, max_rel <= tolerance))
    return report
