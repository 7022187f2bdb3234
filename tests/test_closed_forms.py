"""Inverse dynamics of the notes' example robots against their closed forms (SPEC.md section 7).

The URDFs are generated from random parameters by the templates in ``notes_robots.py`` (the
same templates produced the files shipped in ``robots/``), loaded with
``urdfdyn.load_string`` and probed only through ``urdfdyn.inverse_dynamics``:

- M(q) column i = tau(q, 0, e_i) with zero gravity;
- C(q, qd) qd = tau(q, qd, 0) - tau(q, 0, 0) with zero gravity;
- gravity torque = tau(q, 0, 0) with gravity;
- and the full tau(q, qd, qdd) = M qdd + C qd + N.

Each test runs twice: in the plain form of the robot, and in a "variant" form in which every
link frame and inertial frame is rotated and the robot is mounted on a root link ``world``
through a fixed joint with a random pose (gravity is rotated with it), which leaves the
joint-space dynamics unchanged. Every test also runs against Pinocchio (skipped if ``pin`` is
not installed) to show that the templates and the closed forms themselves are right.
"""

from __future__ import annotations

import math
from pathlib import Path

import notes_robots as nr  # tests/ is on pythonpath (pyproject.toml)
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
ROBOTS = HERE.parent / "robots"
TOL = 1e-12  # relative to the natural scale of the compared quantity
N_STATES = 25


# --------------------------------------------------------------------------- backends


class UrdfdynDyn:
    def __init__(self, xml: str, source: str = "generated.urdf", path: Path | None = None):
        import urdfdyn

        if path is None:
            self.model = urdfdyn.load_string(xml, source=source)
        else:
            self.model = urdfdyn.load(path)
        self.joint_names = tuple(self.model.joint_names)
        self.nq = self.model.nq
        self._id = urdfdyn.inverse_dynamics

    def tau(self, q, qd, qdd, gravity=(0.0, 0.0, 0.0)):
        out = np.asarray(self._id(self.model, q, qd, qdd, gravity=tuple(gravity)))
        assert out.shape == np.shape(q)
        return out


class PinocchioDyn:
    def __init__(self, xml: str, source: str = "generated.urdf", path: Path | None = None):
        pin = pytest.importorskip("pinocchio")
        del source
        if path is not None:
            xml = path.read_text(encoding="utf-8")
        self.pin = pin
        self.model = pin.buildModelFromXML(xml)
        self.data = self.model.createData()
        self.joint_names = tuple(self.model.names[1:])
        self.nq = self.model.nv
        # continuous joints are (cos, sin) pairs in Pinocchio's configuration vector
        self._unbounded = [j.nq == 2 and j.nv == 1 for j in self.model.joints[1:]]

    def _pin_q(self, q):
        parts = []
        for i, unbounded in enumerate(self._unbounded):
            parts.append([math.cos(q[i]), math.sin(q[i])] if unbounded else [q[i]])
        return np.concatenate(parts)

    def tau(self, q, qd, qdd, gravity=(0.0, 0.0, 0.0)):
        self.model.gravity.linear = np.asarray(gravity, dtype=float)
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        return np.array(
            [
                self.pin.rnea(self.model, self.data, self._pin_q(a), b, c).copy()
                for a, b, c in zip(q, qd, qdd, strict=True)
            ]
        )


BACKENDS = {"urdfdyn": UrdfdynDyn, "pinocchio": PinocchioDyn}


@pytest.fixture(params=["urdfdyn", "pinocchio"])
def backend(request):
    return BACKENDS[request.param]


# --------------------------------------------------------------------------- helpers


def assert_close(actual, expected, what: str, scale: float | None = None, tol: float = TOL):
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    if scale is None:
        scale = float(np.max(np.abs(expected)))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= tol * scale, (
        f"{what}: max abs error {err:.3e}, relative to scale {scale:.3e}: {err / scale:.3e}"
        f" (tolerance {tol:.0e})\nexpected[:3]=\n{expected[:3]}\nactual[:3]=\n{actual[:3]}"
    )


def mass_matrices(dyn, q):
    """(N, nq, nq) via tau(q, 0, e_i) without gravity."""
    n, nq = q.shape
    cols = []
    for i in range(nq):
        e = np.zeros((n, nq))
        e[:, i] = 1.0
        cols.append(dyn.tau(q, np.zeros((n, nq)), e))
    return np.stack(cols, axis=2)


def coriolis_vector(dyn, q, qd):
    """C(q, qd) qd = tau(q, qd, 0) - tau(q, 0, 0) without gravity."""
    z = np.zeros_like(q)
    return dyn.tau(q, qd, z) - dyn.tau(q, z, z)


def random_states(rng, n, nq, qmax=math.pi, qdmax=3.0, qddmax=10.0):
    return (
        rng.uniform(-qmax, qmax, (n, nq)),
        rng.uniform(-qdmax, qdmax, (n, nq)),
        rng.uniform(-qddmax, qddmax, (n, nq)),
    )


def gravity_of(variant, g):
    """Gravity in the root frame when it is (0, 0, -g) in base_link."""
    R = variant.mount_rotation() if variant is not None else np.eye(3)
    return R @ np.array([0.0, 0.0, -g])


def variant_or_none(rng, use_variant, link_names):
    return nr.random_variant(rng, link_names) if use_variant else None


CASES = [(seed, v) for seed in range(3) for v in (False, True)]
CASE_IDS = [f"seed{s}-{'variant' if v else 'plain'}" for s, v in CASES]


# --------------------------------------------------------------------------- random parameters


def random_pendulum(rng, seed):
    return nr.PendulumParams(
        m=rng.uniform(0.3, 5.0),
        l=rng.uniform(0.2, 1.5),
        Ic=0.0 if seed == 0 else rng.uniform(1e-4, 0.05),
        pivot_height=rng.uniform(0.5, 2.0),
    )


def random_planar(rng):
    l1, l2 = rng.uniform(0.2, 0.8, 2)
    Ix1, Iy1, Iz1 = nr.random_principal_moments(rng, 1e-3, 0.05)
    Ix2, Iy2, Iz2 = nr.random_principal_moments(rng, 1e-3, 0.05)
    return nr.Planar2Params(
        l1=l1,
        l2=l2,
        r1=rng.uniform(0.2, 0.8) * l1,
        r2=rng.uniform(0.2, 0.8) * l2,
        m1=rng.uniform(0.5, 5.0),
        m2=rng.uniform(0.5, 5.0),
        Iz1=Iz1,
        Iz2=Iz2,
        Ix1=Ix1,
        Iy1=Iy1,
        Ix2=Ix2,
        Iy2=Iy2,
    )


def random_elbow(rng):
    l0, l1, l2 = rng.uniform(0.2, 0.7, 3)
    moments = [nr.random_principal_moments(rng, 2e-3, 0.06) for _ in range(3)]
    return nr.ElbowParams(
        l0=l0,
        l1=l1,
        l2=l2,
        r0=rng.uniform(0.2, 0.8) * l0,
        r1=rng.uniform(0.2, 0.8) * l1,
        r2=rng.uniform(0.2, 0.8) * l2,
        m1=rng.uniform(1.0, 8.0),
        m2=rng.uniform(1.0, 6.0),
        m3=rng.uniform(0.5, 4.0),
        Ix=tuple(float(m[0]) for m in moments),
        Iy=tuple(float(m[1]) for m in moments),
        Iz=tuple(float(m[2]) for m in moments),
    )


def random_spherical(rng):
    return nr.SphericalParams(
        m=rng.uniform(0.2, 5.0), l=rng.uniform(0.2, 1.5), pivot_height=rng.uniform(0.5, 2.5)
    )


# --------------------------------------------------------------------------- simple pendulum


def check_pendulum(dyn, p, rng, variant=None):
    assert dyn.joint_names == ("theta",)
    g = rng.uniform(9.78, 9.83)
    q, qd, qdd = random_states(rng, N_STATES, 1, qmax=2 * math.pi)
    tau = dyn.tau(q, qd, qdd, gravity_of(variant, g))
    expected = nr.pendulum_closed_form(p, q, qd, qdd, g)
    scale = (p.m * p.l**2 + p.Ic) * 10.0 + p.m * g * p.l
    assert_close(tau, expected, "pendulum tau", scale)
    # qd alone must do nothing on a single revolute joint
    assert_close(coriolis_vector(dyn, q, qd), np.zeros_like(q), "pendulum C qd", scale)


@pytest.mark.parametrize(("seed", "use_variant"), CASES, ids=CASE_IDS)
def test_pendulum(backend, seed, use_variant):
    rng = np.random.default_rng(100 + seed)
    p = random_pendulum(rng, seed)
    variant = variant_or_none(rng, use_variant, ["bob"])
    dyn = backend(nr.pendulum_urdf(p, variant), source="pendulum_random.urdf")
    check_pendulum(dyn, p, rng, variant)


def test_pendulum_single_state_shape():
    import urdfdyn

    p = nr.PendulumParams(m=1.1, l=0.7)
    model = urdfdyn.load_string(nr.pendulum_urdf(p), source="pendulum.urdf")
    q, qd, qdd = np.array([0.3]), np.array([0.2]), np.array([-1.7])
    tau = np.asarray(urdfdyn.inverse_dynamics(model, q, qd, qdd, gravity=(0, 0, -9.81)))
    assert tau.shape == (1,)
    assert_close(
        tau[None],
        nr.pendulum_closed_form(p, q[None], qd[None], qdd[None], 9.81),
        "pendulum tau (single state)",
    )


# --------------------------------------------------------------------------- planar 2-DoF arm


def check_planar(dyn, p, rng, variant=None):
    """p: the parameters the closed form must use (composite link 2 when a tool is fixed)."""
    assert dyn.joint_names == ("joint1", "joint2")
    q, qd, qdd = random_states(rng, N_STATES, 2)
    M = planar_M = nr.planar_2dof_M(p, q)
    Mscale = float(np.max(np.abs(planar_M)))
    assert_close(mass_matrices(dyn, q), M, "planar M", Mscale)

    Cqd = np.einsum("nij,nj->ni", nr.planar_2dof_C(p, q, qd), qd)
    cscale = Mscale * 9.0  # |qd|^2 scale
    assert_close(coriolis_vector(dyn, q, qd), Cqd, "planar C qd", cscale)

    # the closed-form C also equals the Christoffel matrix here: check the oracle itself
    beta = p.m2 * p.l1 * p.r2
    dM = np.zeros((len(q), 2, 2, 2))
    s2 = np.sin(q[:, 1])
    dM[:, 0, 0, 1] = -2 * beta * s2
    dM[:, 0, 1, 1] = dM[:, 1, 0, 1] = -beta * s2
    assert_close(nr.christoffel_coriolis(dM, qd), Cqd, "planar C (oracle self-check)", cscale)

    g = rng.uniform(9.78, 9.83)
    R = variant.mount_rotation() if variant is not None else np.eye(3)
    # gravity perpendicular to the plane: no joint torque
    tau = dyn.tau(q, qd, qdd, R @ np.array([0.0, 0.0, -g]))
    expected = np.einsum("nij,nj->ni", M, qdd) + Cqd
    scale = Mscale * 10.0 + cscale
    assert_close(tau, expected, "planar tau, gravity perpendicular to the plane", scale)
    # gravity in the plane, along -y of base_link
    tau = dyn.tau(q, qd, qdd, R @ np.array([0.0, -g, 0.0]))
    N = nr.planar_2dof_N_inplane(p, q, g)
    scale += float(np.max(np.abs(N)))
    assert_close(tau, expected + N, "planar tau, gravity in the plane", scale)


@pytest.mark.parametrize(("seed", "use_variant"), CASES, ids=CASE_IDS)
def test_planar_2dof(backend, seed, use_variant):
    rng = np.random.default_rng(200 + seed)
    p = random_planar(rng)
    if not use_variant:
        dyn = backend(nr.planar_2dof_urdf(p), source="planar_random.urdf")
        check_planar(dyn, p, rng)
        return
    # variant: rotated frames, mount, full inertia tensors whose out-of-plane parts (all but
    # Izz) do not matter, out-of-plane com offsets, and a tool body lumped into link 2.
    variant = nr.random_variant(rng, ["link1", "link2", "tool0"])
    extra = {}
    for name, iz in (("link1", "Iz1"), ("link2", "Iz2")):
        R = nr.random_rotation(rng)
        T = R @ np.diag(nr.random_principal_moments(rng, 1e-3, 0.05)) @ R.T
        T = 0.5 * (T + T.T)
        setattr(p, iz, float(T[2, 2]))
        extra[name] = T - np.diag([0.0, 0.0, T[2, 2]])
        setattr(p, "Ix" + iz[-1], 0.0)
        setattr(p, "Iy" + iz[-1], 0.0)
    tool = (rng.uniform(0.1, 1.5), rng.uniform(1e-4, 5e-3))
    xml = nr.planar_2dof_urdf(
        p, variant, extra_inertia=extra, com_z=tuple(rng.uniform(-0.05, 0.05, 2)), tool=tool
    )
    dyn = backend(xml, source="planar_random.urdf")
    check_planar(dyn, nr.planar_2dof_with_tool(p, *tool), rng, variant)


# --------------------------------------------------------------------------- 3-DoF elbow arm


def check_elbow(dyn, p, rng, variant=None):
    assert dyn.joint_names == ("joint1", "joint2", "joint3")
    q, qd, qdd = random_states(rng, N_STATES, 3)
    M = nr.elbow_M(p, q)
    Mscale = float(np.max(np.abs(M)))
    Mu = mass_matrices(dyn, q)
    for i in range(3):
        for j in range(3):
            assert_close(Mu[:, i, j], M[:, i, j], f"elbow M[{i + 1}{j + 1}]", Mscale)

    g = rng.uniform(9.78, 9.83)
    grav = gravity_of(variant, g)
    z = np.zeros_like(q)
    N = nr.elbow_N(p, q, g)
    Nscale = float(np.max(np.abs(N)))
    assert_close(dyn.tau(q, z, z, grav), N, "elbow gravity torque dV/dtheta", Nscale)

    # Coriolis from the Christoffel symbols of the closed-form M (analytic dM/dtheta)
    c = nr.christoffel_coriolis(nr.elbow_dM(p, q), qd)
    cscale = Mscale * 9.0
    assert_close(
        coriolis_vector(dyn, q, qd), c, "elbow C qd (Christoffel of closed-form M)", cscale
    )

    tau = dyn.tau(q, qd, qdd, grav)
    expected = np.einsum("nij,nj->ni", M, qdd) + c + N
    assert_close(tau, expected, "elbow tau", Mscale * 10.0 + cscale + Nscale)


def test_elbow_dM_oracle():
    """The analytic dM/dtheta of the oracle against central differences of the closed-form M."""
    rng = np.random.default_rng(7)
    p = random_elbow(rng)
    q = rng.uniform(-math.pi, math.pi, (10, 3))
    h = 1e-6
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = h
        fd = (nr.elbow_M(p, q + dq) - nr.elbow_M(p, q - dq)) / (2 * h)
        assert_close(nr.elbow_dM(p, q)[..., k], fd, f"dM/dtheta{k + 1}", tol=1e-7)


@pytest.mark.parametrize(("seed", "use_variant"), CASES, ids=CASE_IDS)
def test_elbow_3dof(backend, seed, use_variant):
    rng = np.random.default_rng(300 + seed)
    p = random_elbow(rng)
    variant = variant_or_none(rng, use_variant, ["link1", "link2", "link3", "tool0"])
    dyn = backend(nr.elbow_3dof_urdf(p, variant), source="elbow_random.urdf")
    check_elbow(dyn, p, rng, variant)


# --------------------------------------------------------------------------- spherical pendulum


def check_spherical(dyn, p, rng, variant=None):
    assert dyn.joint_names == ("phi", "theta")
    ml2 = p.m * p.l**2
    n = N_STATES
    q, qd, qdd = random_states(rng, n, 2)
    # notes' order (theta, phi) from URDF order (phi, theta)
    th, ph = q[:, 1], q[:, 0]
    thd, phd = qd[:, 1], qd[:, 0]
    thdd, phdd = qdd[:, 1], qdd[:, 0]
    s, c = np.sin(th), np.cos(th)

    M = np.zeros((n, 2, 2))  # URDF order: M[phi, phi] = m l^2 s^2, M[theta, theta] = m l^2
    M[:, 0, 0] = ml2 * s**2
    M[:, 1, 1] = ml2
    assert_close(mass_matrices(dyn, q), M, "spherical M", ml2)

    cor = np.stack([2 * ml2 * s * c * thd * phd, -ml2 * s * c * phd**2], 1)
    assert_close(coriolis_vector(dyn, q, qd), cor, "spherical Coriolis terms", ml2 * 9.0)

    g = rng.uniform(9.78, 9.83)
    grav = gravity_of(variant, g)
    z = np.zeros_like(q)
    N = np.stack([np.zeros(n), p.m * g * p.l * s], 1)
    assert_close(dyn.tau(q, z, z, grav), N, "spherical gravity", p.m * g * p.l)

    tau_th, tau_ph = nr.spherical_closed_form(p, th, ph, thd, phd, thdd, phdd, g)
    expected = np.stack([tau_ph, tau_th], 1)
    assert_close(dyn.tau(q, qd, qdd, grav), expected, "spherical tau", ml2 * 19.0 + p.m * g * p.l)


@pytest.mark.parametrize(("seed", "use_variant"), CASES, ids=CASE_IDS)
def test_spherical_pendulum(backend, seed, use_variant):
    rng = np.random.default_rng(400 + seed)
    p = random_spherical(rng)
    variant = variant_or_none(rng, use_variant, ["gimbal", "bob"])
    dyn = backend(nr.spherical_pendulum_urdf(p, variant), source="spherical_random.urdf")
    check_spherical(dyn, p, rng, variant)


# --------------------------------------------------------------------------- shipped files

SHIPPED_CHECKS = {
    "pendulum": check_pendulum,
    "planar_2dof": check_planar,
    "elbow_3dof": check_elbow,
    "spherical_pendulum": check_spherical,
}


@pytest.mark.parametrize("name", sorted(SHIPPED_CHECKS))
def test_shipped_file_is_template_output(name):
    text = (ROBOTS / f"{name}.urdf").read_text(encoding="utf-8")
    assert text == nr.shipped_text(name), (
        f"robots/{name}.urdf differs from its template; run python tests/notes_robots.py"
    )


@pytest.mark.parametrize("name", sorted(SHIPPED_CHECKS))
def test_shipped_file_closed_form(backend, name):
    rng = np.random.default_rng(500 + sorted(SHIPPED_CHECKS).index(name))
    path = ROBOTS / f"{name}.urdf"
    from_file = backend(None, path=path)
    SHIPPED_CHECKS[name](from_file, nr.SHIPPED[name], rng)
    # loading the file and loading the template text give the same torques
    from_text = backend(nr.shipped_text(name), source=f"{name}.urdf")
    q, qd, qdd = random_states(rng, 10, from_file.nq)
    grav = (0.0, 0.0, -9.81)
    np.testing.assert_array_equal(from_file.tau(q, qd, qdd, grav), from_text.tau(q, qd, qdd, grav))
