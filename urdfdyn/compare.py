"""The regression comparison with Pinocchio (needs the ``pin`` extra).

One implementation serves the test suite's oracle tests and ``urdfdyn validate``. A URDF is
loaded in both libraries, the coordinates are matched **by joint name** (Pinocchio's
continuous joints take (cos θ, sin θ), its mimic joints are coupled with ``mimic=True``),
and every quantity is evaluated on the same states. The error measure of every quantity is

    max_rel = max over entries of |ours − pinocchio| / (1 + |pinocchio|)

and a quantity passes when ``max_rel <= tolerance`` (1e-9 by default).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import dynamics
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
        d = asdict(self)
        d["passed"] = self.passed
        return d

    def __str__(self) -> str:
        lines = [
            f"{self.source}: nq = {self.nq}, {self.n_states} states, mimic "
            f"{'coupled' if self.mimic else 'independent'} (oracle coupling: {self.coupling}), "
            f"tolerance {self.tolerance:g}",
            f"  {'quantity':<24} {'max abs diff':>14} {'max rel diff':>14}  result",
        ]
        for r in self.quantities:
            lines.append(
                f"  {r.name:<24} {r.max_abs:>14.3e} {r.max_rel:>14.3e}  "
                f"{'PASS' if r.passed else 'FAIL'}"
            )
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

    def __init__(self, model: Model, path: str | os.PathLike[str], *, mimic: bool = True):
        pin = import_pinocchio()
        self.pin = pin
        self.model = model
        self.coupling = "pinocchio" if mimic else "none"
        try:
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


def relative_error(ours: Array, reference: Array) -> tuple[float, float]:
    """(max |ours − ref|, max |ours − ref| / (1 + |ref|)) over all entries (0, 0 if empty)."""
    diff = np.abs(np.asarray(ours) - np.asarray(reference))
    if diff.size == 0:
        return 0.0, 0.0
    return float(diff.max()), float((diff / (1.0 + np.abs(reference))).max())


Quantity = Callable[[Model, PinocchioOracle, Array, Array, Array, Array], tuple[Array, Array]]


def _inverse_dynamics(model, oracle, q, qd, qdd, gravity):
    ours = dynamics.inverse_dynamics(model, q, qd, qdd, gravity=gravity)
    theirs = np.array([oracle.rnea(*s) for s in zip(q, qd, qdd, strict=True)]).reshape(ours.shape)
    return ours, theirs


QUANTITIES: dict[str, Quantity] = {
    "inverse_dynamics": _inverse_dynamics,
}
"""Every compared quantity: name -> f(model, oracle, q, qd, qdd, gravity) -> (ours, theirs)."""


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
        ours, theirs = QUANTITIES[name](model, oracle, q, qd, qdd, gravity)
        max_abs, max_rel = relative_error(ours, theirs)
        report.quantities.append(QuantityResult(name, max_abs, max_rel, max_rel <= tolerance))
    return report
