"""Closed-chain inverse dynamics (urdfdyn.closed_chain): the four-bar linkage and the notes'
redundantly actuated parallel manipulator shipped in robots/, the constraint-file loader, the
CLI's --constraints, and the examples."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import urdfdyn
from urdfdyn.closed_chain import (
    ClosedChain,
    ClosedChainError,
    ClosureRows,
    ConstraintFileError,
    actuator_forces,
    closed_chain_inverse_dynamics,
    closure_residual,
    internal_force_basis,
    load_closed_chain,
    parse_closed_chain,
    solve_motion,
    solve_positions,
    solve_velocities,
)
from urdfdyn.constraints import LoopClosure, constrained_forward_dynamics
from urdfdyn.lagrangian import kinetic_energy, potential_energy
from urdfdyn.trajectory import gradient

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "robots"


def rel(a, b) -> float:
    """max |a − b| relative to the scale of b."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def four_bar():
    model = urdfdyn.load(ROBOTS / "four_bar.urdf")
    return load_closed_chain(ROBOTS / "four_bar.json", model)


@pytest.fixture(scope="module")
def parallel():
    model = urdfdyn.load(ROBOTS / "parallel_3x2.urdf")
    return load_closed_chain(ROBOTS / "parallel_3x2.json", model)


def crank_motion(t):
    """A full turn of the crank in 2 s with a ripple: θ1, θ̇1, θ̈1 (N, 1)."""
    t = np.asarray(t, dtype=float)
    q = np.pi * t + 0.3 * np.sin(3 * t)
    qd = np.pi + 0.9 * np.cos(3 * t)
    qdd = -2.7 * np.sin(3 * t)
    return q[:, None], qd[:, None], qdd[:, None]


def chain1_motion(chain, t):
    """θ1, θ2 of the parallel robot around its assembly configuration (N, 2) each."""
    t = np.asarray(t, dtype=float)[:, None]
    q0 = chain.q_guess[chain.independent_index]
    w, a = np.array([2.0, 3.0]), np.array([0.15, 0.1])
    return q0 + a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t)


@pytest.fixture(scope="module")
def four_bar_solution(four_bar):
    t = np.linspace(0.0, 2.0, 401)
    return t, closed_chain_inverse_dynamics(four_bar, *crank_motion(t))


@pytest.fixture(scope="module")
def parallel_solution(parallel):
    t = np.linspace(0.0, 3.0, 301)
    return t, closed_chain_inverse_dynamics(parallel, *chain1_motion(parallel, t))


# --- The mechanism as described -------------------------------------------------------------


def test_files_describe_the_mechanisms(four_bar, parallel):
    assert four_bar.independent == ("crank",) and four_bar.actuated == ("crank",)
    assert four_bar.dependent == ("coupler", "rocker") and four_bar.n_rows == 2
    assert parallel.actuated == ("theta1", "theta3", "theta5")
    assert parallel.dependent == ("theta3", "theta4", "theta5", "theta6")
    assert parallel.n_rows == 4 and parallel.dof == 2


@pytest.mark.parametrize("name", ["four_bar", "parallel"])
def test_solved_motion_satisfies_the_closures(name, request):
    chain = request.getfixturevalue(name)
    t, sol = request.getfixturevalue(f"{name}_solution")
    h, _ = closure_residual(chain, sol.q)
    assert np.max(np.abs(h)) <= 1e-12, "position-level closure residual h(q)"
    A, drift = chain.constraint.A_and_drift(sol.q, sol.qd)
    # A q̇ = 0 and A q̈ + Ȧ q̇ = 0, relative to the size of their terms
    Aqd = (A @ sol.qd[..., None])[..., 0]
    scale_v = np.max(np.abs(A)) * np.max(np.abs(sol.qd))
    assert np.max(np.abs(Aqd)) <= 1e-12 * scale_v, "velocity-level A qd"
    acc = (A @ sol.qdd[..., None])[..., 0] + drift
    scale_a = np.max(np.abs(A)) * np.max(np.abs(sol.qdd)) + np.max(np.abs(drift))
    assert np.max(np.abs(acc)) <= 1e-12 * scale_a, "acceleration-level A qdd + Adot qd"
    # The independent coordinates are the prescribed ones, exactly
    ind = chain.independent_index
    motion = crank_motion(t) if name == "four_bar" else chain1_motion(chain, t)
    for level, (given, solved) in enumerate(zip(motion, (sol.q, sol.qd, sol.qdd), strict=True)):
        assert np.array_equal(solved[:, ind], given), f"independent coordinates, level {level}"


def test_closure_jacobian_is_the_constraint_matrix(parallel, parallel_solution):
    _, sol = parallel_solution
    _, J = closure_residual(parallel, sol.q)
    assert rel(J, parallel.constraint.A(sol.q)) <= 1e-13, "Newton Jacobian vs A(q)"


def test_the_four_bar_stays_on_one_assembly_branch(four_bar, four_bar_solution):
    # Every coupler-rocker pin above the ground line (the assembly of initial_guess), and
    # the rocker oscillating: a crank-rocker, not a jump to the mirrored assembly.
    _, sol = four_bar_solution
    rocker = sol.q[:, 2]
    assert np.all(np.sin(rocker) > 0), "rocker pin above the ground line"
    assert np.max(np.abs(np.diff(sol.q[:, 1:], axis=0))) < 0.1, "continuity of the solution"


@pytest.mark.parametrize("name", ["four_bar", "parallel"])
def test_batched_continuation_equals_sample_by_sample(name, request):
    chain = request.getfixturevalue(name)
    _, sol = request.getfixturevalue(f"{name}_solution")
    qi = sol.q[:, chain.independent_index]
    one_by_one = solve_positions(chain, qi, max_batch=1)
    assert np.max(np.abs(one_by_one - sol.q)) <= 1e-11, "batched vs sequential continuation"


def test_per_sample_guesses_select_the_assembly(four_bar, four_bar_solution):
    _, sol = four_bar_solution
    qi = sol.q[:, :1]
    # Guesses near the solution: batched Newton finds the same configurations.
    near = solve_positions(four_bar, qi, q_guess=sol.q + 0.05)
    assert np.max(np.abs(near - sol.q)) <= 1e-11, "per-sample guesses"
    # The mirrored assembly (pin below the ground line) from a mirrored guess.
    mirror = solve_positions(four_bar, qi[0], q_guess=[0.0, -0.95, -1.9])
    h, _ = closure_residual(four_bar, mirror)
    assert np.max(np.abs(h)) <= 1e-12 and np.sin(mirror[2]) < 0, "mirrored assembly"


# --- Actuator forces -------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["four_bar", "parallel"])
def test_torques_give_back_the_motion(name, request):
    chain = request.getfixturevalue(name)
    _, sol = request.getfixturevalue(f"{name}_solution")
    passive = np.setdiff1d(np.arange(chain.model.nq), chain.actuated_index)
    assert np.all(sol.tau[:, passive] == 0.0), "unactuated joints' torques are zero"
    assert np.array_equal(sol.tau[:, chain.actuated_index], sol.u), "tau = S_a^T u"
    qdd, lam = constrained_forward_dynamics(chain.model, sol.q, sol.qd, sol.tau, chain.constraint)
    assert rel(qdd, sol.qdd) <= 1e-9, "constrained forward dynamics of the torques: qdd"
    assert rel(lam, sol.lam) <= 1e-9, "constrained forward dynamics of the torques: lambda"


def test_four_bar_torque_by_virtual_power(four_bar):
    """u θ̇1 = d/dt (T + V): the crank's power against the energy of the tree (constraint
    forces do no work), d/dt by an 8th-order central difference in time of T + V evaluated on
    the solved motion at t ± j·h (T from the body twists, V from the centres of mass)."""
    h = 1e-3
    stencil = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
    ts = np.linspace(0.05, 1.95, 12)
    times = (ts[:, None] + h * np.arange(-4, 5)).ravel()
    q, qd, qdd = solve_motion(four_bar, *crank_motion(times))
    energy = kinetic_energy(four_bar.model, q, qd) + potential_energy(four_bar.model, q)
    power_fd = (energy.reshape(len(ts), 9) @ stencil) / h
    mid = slice(4, None, 9)
    u = actuator_forces(four_bar, q[mid], qd[mid], qdd[mid]).u[:, 0]
    power = u * qd[mid, 0]
    assert rel(power, power_fd) <= 1e-9, "crank power u*thetadot1 vs d/dt(T + V)"


def test_parallel_minimum_norm_and_internal_forces(parallel, parallel_solution):
    _, sol = parallel_solution
    basis = internal_force_basis(parallel, sol.q)
    assert basis.shape == (len(sol.q), 3, 1)
    # The internal forces move nothing: W n = 0 with W = Z^T S_a^T
    qd_test = solve_velocities(parallel, sol.q, np.ones((len(sol.q), 2)))
    work = np.einsum("na,na->n", basis[..., 0], qd_test[:, parallel.actuated_index])
    assert np.max(np.abs(work)) <= 1e-12, "internal forces do no work on admissible motions"
    # u is orthogonal to the internal forces, so u + c n has norm² |u|² + c² > |u|²
    u = sol.u
    assert np.max(np.abs(np.einsum("na,na->n", u, basis[..., 0]))) <= 1e-12 * np.max(
        np.abs(u)
    ), "minimum-norm u is orthogonal to the null space"
    rng = np.random.default_rng(5)
    for c in rng.normal(size=5) * np.max(np.abs(u)):
        other = u + c * basis[..., 0]
        assert np.all(np.linalg.norm(other, axis=1) > np.linalg.norm(u, axis=1)), "other u"
    # An internal-force term: u changes, the motion does not
    f = actuator_forces(parallel, sol.q, sol.qd, sol.qdd, internal=[2.0, -1.0, 3.0])
    assert np.min(np.linalg.norm(f.u - u, axis=1)) > 0.1, "internal term changes u"
    qdd, lam = constrained_forward_dynamics(parallel.model, sol.q, sol.qd, f.tau,
                                            parallel.constraint)
    assert rel(qdd, sol.qdd) <= 1e-9, "internal term leaves the motion unchanged"
    assert rel(lam, f.lam) <= 1e-9, "multipliers of the internal term"
    assert rel(f.lam, sol.lam) > 1e-3, "internal term changes the multipliers"
    # Feeding the full equation: M qdd + C qd + N + A^T lam = S_a^T u
    b = urdfdyn.inverse_dynamics(parallel.model, sol.q, sol.qd, sol.qdd)
    A = parallel.constraint.A(sol.q)
    lhs = b + (np.swapaxes(A, -1, -2) @ f.lam[..., None])[..., 0]
    assert rel(lhs, f.tau) <= 1e-12, "equation of motion with the multipliers"


def test_one_sample_in_one_sample_out(parallel, parallel_solution):
    _, sol = parallel_solution
    one = closed_chain_inverse_dynamics(parallel, sol.q[7, :2], sol.qd[7, :2], sol.qdd[7, :2],
                                        q_guess=sol.q[7])
    assert one.q.shape == (6,) and one.u.shape == (3,) and one.lam.shape == (4,)
    assert np.max(np.abs(one.q - sol.q[7])) <= 1e-12 and rel(one.u, sol.u[7]) <= 1e-12
    with pytest.raises(ClosedChainError, match="qd_independent: 2 samples for configurations"):
        solve_velocities(parallel, sol.q[:3], np.zeros((2, 2)))


def test_exactly_actuated_has_no_internal_forces(four_bar, four_bar_solution):
    _, sol = four_bar_solution
    f = actuator_forces(four_bar, sol.q, sol.qd, sol.qdd, internal=[5.0])
    assert f.internal_basis.shape == (len(sol.q), 1, 0)
    assert np.array_equal(f.u, sol.u), "an internal term is ignored when exactly actuated"


# --- Redundant rows and 6-D closures ---------------------------------------------------------


def test_full_point_closure_of_the_planar_four_bar(four_bar, four_bar_solution):
    """The 3-D point closure with its identically zero y row: the SVD solves handle the
    redundant row and give the same motion and torque (λ_y = 0, minimum norm)."""
    _, sol = four_bar_solution
    c = four_bar.closures[0].closure
    full = ClosedChain(four_bar.model, (c,), ("crank",), ("crank",), four_bar.q_guess)
    assert full.n_rows == 3
    other = closed_chain_inverse_dynamics(full, sol.q[:, :1], sol.qd[:, :1], sol.qdd[:, :1])
    assert np.max(np.abs(other.q - sol.q)) <= 1e-11, "q with the redundant row"
    assert rel(other.u, sol.u) <= 1e-9, "u with the redundant row"
    assert rel(other.lam[:, [0, 2]], sol.lam) <= 1e-9, "in-plane multipliers"
    assert np.max(np.abs(other.lam[:, 1])) <= 1e-9 * np.max(np.abs(sol.lam)), "lambda_y"


PIN_AND_END = """  <link name="pin"/>
  <joint name="pin" type="continuous"><parent link="rocker"/><child link="pin"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 -1 0"/></joint>
  <link name="coupler_end"/>
  <joint name="coupler_end" type="fixed"><parent link="coupler"/><child link="coupler_end"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/></joint>
</robot>"""


def test_six_d_closure_matches_the_point_closure(four_bar):
    """The same four-bar cut differently: the pin joint kept in the tree (a massless link
    'pin' on the rocker) and the coupler's end welded to it by a 6-D closure (6 rows, 3 of
    them redundant in the plane). The motion of crank, coupler, rocker and the crank torque
    equal those of the 3-D point closure."""
    urdf = (ROBOTS / "four_bar.urdf").read_text().replace("</robot>", PIN_AND_END)
    model = urdfdyn.load_string(urdf)
    guess = {"coupler": 0.95, "rocker": 1.9, "pin": -0.95}
    six = parse_closed_chain(
        {"actuated": ["crank"], "independent": ["crank"], "initial_guess": guess,
         "loop_closures": [{"frame_a": "coupler_end", "frame_b": "pin", "dims": 6,
                            "origin": {"rpy": [0, 0, 0]}}]}, model, "six.json")
    assert six.n_rows == 6
    t = np.linspace(0, 2, 101)
    a = closed_chain_inverse_dynamics(six, *crank_motion(t))
    b = closed_chain_inverse_dynamics(four_bar, *crank_motion(t))
    h, _ = closure_residual(six, a.q)
    assert np.max(np.abs(h)) <= 1e-12, "6-D closure residual"
    assert np.max(np.abs(a.q[:, :3] - b.q)) <= 1e-11, "motion, 6-D vs 3-D closure"
    # pin = the coupler's absolute angle minus the rocker's: the frames stay aligned
    assert np.max(np.abs(a.q[:, 0] + a.q[:, 1] - a.q[:, 2] - a.q[:, 3])) <= 1e-11
    assert rel(a.u, b.u) <= 1e-9, "crank torque, 6-D vs 3-D closure"


# --- Errors ------------------------------------------------------------------------------------


def test_newton_failure_names_the_sample(parallel, parallel_solution):
    _, sol = parallel_solution
    qi = sol.q[:6, :2].copy()
    qi[3, 1] = 0.0  # chain 1 stretched: its end 0.5 m from its base, out of chain 2's reach
    with pytest.raises(ClosedChainError, match=r"^sample 3: ") as info:
        solve_positions(parallel, qi)
    assert info.value.sample == 3
    assert "\n" not in str(info.value)


def test_singular_dependent_jacobian_names_the_sample(four_bar):
    # The rocker prescribed, at the crank-rocker's extended dead point (crank and coupler
    # collinear): the crank angle is not determined to first order by the rocker's.
    a, b, c, d = 0.1, 0.35, 0.3, 0.4
    phi = np.arccos(((a + b) ** 2 + d**2 - c**2) / (2 * (a + b) * d))
    pin = (a + b) * np.array([np.cos(phi), np.sin(phi)])
    rocker = np.arctan2(pin[1], pin[0] - d)
    chain = ClosedChain(four_bar.model, four_bar.closures, ("crank",), ("rocker",))
    q = np.array([[0.3, 0.2, 1.8], [phi, 0.0, rocker]])
    with pytest.raises(ClosedChainError, match=r"^sample 1: velocity solve: .*singular"):
        solve_velocities(chain, q, [[1.0], [1.0]])


def test_actuation_singularity_is_named(four_bar):
    # The rocker actuated and the crank prescribed: at the dead point the rocker's motor
    # cannot move the crank.
    a, b, c, d = 0.1, 0.35, 0.3, 0.4
    phi = np.arccos(((a + b) ** 2 + d**2 - c**2) / (2 * (a + b) * d))
    chain = ClosedChain(four_bar.model, four_bar.closures, ("rocker",), ("crank",),
                        four_bar.q_guess)
    q = solve_positions(chain, [[phi - 0.5], [phi]])
    assert abs(q[1, 1]) < 1e-6, "the dead point: crank and coupler collinear"
    qd = solve_velocities(chain, q, [[1.0], [1.0]])
    with pytest.raises(ClosedChainError, match=r"^sample 1: under-actuated here"):
        actuator_forces(chain, q, qd, np.zeros_like(q))


def test_static_description_errors(four_bar):
    model, closures = four_bar.model, four_bar.closures
    with pytest.raises(ClosedChainError, match="under-actuated: 0 actuated joints for 1"):
        ClosedChain(model, closures, (), ("crank",))
    with pytest.raises(ClosedChainError, match="2 closure rows cannot determine 3 dependent"):
        ClosedChain(model, closures, ("crank",), ())
    with pytest.raises(ClosedChainError, match="no coordinate named 'crnk'"):
        ClosedChain(model, closures, ("crnk",), ("crank",))
    with pytest.raises(ValueError, match="rows can only be selected on a dims=3"):
        ClosureRows(LoopClosure(model, "crank", "rocker", 6, target=np.eye(4)), [0])
    with pytest.raises(ClosedChainError, match=r"q_independent: expected shape \(N, 1\)"):
        solve_positions(four_bar, np.zeros((3, 2)))


GOOD = {
    "loop_closures": [{"frame_a": "coupler", "point_a": [0.35, 0, 0], "frame_b": "rocker",
                       "point_b": [0.3, 0, 0], "dims": 3, "axes": ["x", "z"]}],
    "actuated": ["crank"],
    "independent": ["crank"],
    "initial_guess": {"coupler": 0.95, "rocker": 1.9},
}


def _with(path_key, value):
    data = json.loads(json.dumps(GOOD))
    *path, last = path_key
    node = data
    for p in path:
        node = node[p]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return data


LOADER_ERRORS = [
    (_with(["actuated"], KeyError), r"c\.json: missing key 'actuated'$"),
    (_with(["independent"], KeyError), r"c\.json: missing key 'independent'$"),
    (_with(["loop_closures"], KeyError), r"c\.json: missing key 'loop_closures'$"),
    (_with(["loop_closure"], 1), r"c\.json: unknown key 'loop_closure' \(did you mean "
                                 r"'loop_closures'\?\)$"),
    (_with(["loop_closures"], []), r"'loop_closures': must be a non-empty list$"),
    (_with(["loop_closures", 0, "frame_a"], KeyError),
     r"c\.json: loop_closures\[0\]: missing key 'frame_a'$"),
    (_with(["loop_closures", 0, "dims"], KeyError), r"loop_closures\[0\]: missing key 'dims'$"),
    (_with(["loop_closures", 0, "frame_b"], "rockr"),
     r"loop_closures\[0\]\.frame_b: no link named 'rockr' \(did you mean 'rocker'\?\)$"),
    (_with(["loop_closures", 0, "frame_b"], 3), r"loop_closures\[0\]\.frame_b: must be a link"),
    (_with(["loop_closures", 0, "frame_b"], "coupler"),
     r"loop_closures\[0\]: frame_a and frame_b are the same link$"),
    (_with(["loop_closures", 0, "dims"], 4), r"loop_closures\[0\]\.dims: must be 3 or 6, got 4$"),
    (_with(["loop_closures", 0, "dims"], True), r"loop_closures\[0\]\.dims: must be 3 or 6"),
    (_with(["loop_closures", 0, "point_a"], [0.35, 0]),
     r"loop_closures\[0\]\.point_a: must be a list of 3 finite numbers, got \[0\.35, 0\]$"),
    (_with(["loop_closures", 0, "point_b"], [0, "x", 0]),
     r"loop_closures\[0\]\.point_b: must be a list of 3 finite numbers"),
    (_with(["loop_closures", 0, "axes"], ["x", "w"]), r"loop_closures\[0\]\.axes: must be a "),
    (_with(["loop_closures", 0, "axes"], ["x", "x"]), r"loop_closures\[0\]\.axes: must be a "),
    (_with(["loop_closures", 0, "axis"], ["x"]),
     r"loop_closures\[0\]: unknown key 'axis' \(did you mean 'axes'\?\)$"),
    (_with(["loop_closures", 0, "origin"], {"xyz": [0, 0, 0]}),
     r"loop_closures\[0\]\.origin: only for dims 6"),
    (_with(["loop_closures", 0], {"frame_a": "coupler", "frame_b": "rocker", "dims": 6,
                                  "axes": ["x"]}), r"loop_closures\[0\]\.axes: only for dims 3"),
    (_with(["loop_closures", 0], {"frame_a": "coupler", "frame_b": "rocker", "dims": 6,
                                  "origin": {"xyz": [0, 0]}}),
     r"loop_closures\[0\]\.origin\.xyz: must be a list of 3 finite numbers"),
    (_with(["loop_closures", 0], {"frame_a": "coupler", "frame_b": "rocker", "dims": 6,
                                  "origin": {"pos": [0, 0, 0]}}),
     r"loop_closures\[0\]\.origin: must be an object with keys"),
    (_with(["loop_closures", 0], "pin"), r"loop_closures\[0\]: must be an object$"),
    (_with(["loop_closures", 0, "name"], 7), r"loop_closures\[0\]\.name: must be a string$"),
    (_with(["actuated"], ["crnk"]),
     r"c\.json: 'actuated': no joint named 'crnk' \(did you mean 'crank'\?\)$"),
    (_with(["actuated"], "crank"), r"'actuated': must be a list of joint names$"),
    (_with(["actuated"], ["crank", "crank"]), r"'actuated': joint 'crank' is listed twice$"),
    (_with(["independent"], ["rockr"]), r"'independent': no joint named 'rockr'"),
    (_with(["independent"], []), r"'independent': must name at least one joint$"),
    (_with(["independent"], ["crank", "rocker"]),
     r"c\.json: under-actuated: 1 actuated joint for 2 degrees of freedom"),
    (_with(["actuated"], []), r"c\.json: under-actuated: 0 actuated joints for 1"),
    (_with(["independent"], ["coupler"]) | {"loop_closures": [
        {"frame_a": "coupler", "frame_b": "rocker", "dims": 3, "axes": ["x"]}]},
     r"c\.json: 1 closure row cannot determine 2 dependent coordinates"),
    (_with(["initial_guess"], {"rockr": 1.0}), r"'initial_guess': no joint named 'rockr'"),
    (_with(["initial_guess"], {"rocker": "up"}),
     r"'initial_guess'\.rocker: must be a finite number, got \"up\"$"),
    (_with(["initial_guess"], [1.0]), r"'initial_guess': must be an object"),
    (_with(["description"], 5), r"'description': must be a string$"),
    ([GOOD], r"c\.json: the top level must be a JSON object$"),
]


@pytest.mark.parametrize("data, message", LOADER_ERRORS)
def test_loader_errors(four_bar, tmp_path, data, message):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ConstraintFileError, match=message) as info:
        load_closed_chain(path, four_bar.model)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_loader_file_errors(four_bar, tmp_path):
    model = four_bar.model
    with pytest.raises(ConstraintFileError, match=r"nope\.json: no such file$"):
        load_closed_chain(tmp_path / "nope.json", model)
    with pytest.raises(ConstraintFileError, match="is a directory"):
        load_closed_chain(tmp_path, model)
    bad = tmp_path / "bad.json"
    bad.write_text('{\n  "actuated": ["crank"],\n  "independent": ["crank"]\n  "x": 1}')
    with pytest.raises(ConstraintFileError,
                       match=r"bad\.json: line 4, column 3: not valid JSON \(Expecting ','"):
        load_closed_chain(bad, model)
    bad.write_bytes(b'{"a": "\xff"}')
    with pytest.raises(ConstraintFileError, match=r"bad\.json: not valid UTF-8"):
        load_closed_chain(bad, model)
    # Fixed and mimic joints are named as such
    urdf = (ROBOTS / "parallel_3x2.urdf").read_text()
    par = urdfdyn.load(ROBOTS / "parallel_3x2.urdf")
    data = json.loads((ROBOTS / "parallel_3x2.json").read_text())
    data["actuated"] = ["tip1_joint"]
    with pytest.raises(ConstraintFileError, match="'actuated': joint 'tip1_joint' is fixed"):
        parse_closed_chain(data, par, "p.json")
    mimic = urdfdyn.load_string(urdf.replace(
        '<child link="link6"/>', '<child link="link6"/>\n    <mimic joint="theta4"/>'))
    data["actuated"] = ["theta6"]
    with pytest.raises(ConstraintFileError, match="joint 'theta6' is a coupled mimic of"):
        parse_closed_chain(data, mimic, "p.json")


def test_the_shipped_files_are_what_the_generator_writes(tmp_path):
    gen = tmp_path / "robots"
    gen.mkdir()
    shutil.copy(ROBOTS / "make_closed_chains.py", gen)
    subprocess.run([sys.executable, str(gen / "make_closed_chains.py")], check=True)
    for name in ("four_bar.urdf", "four_bar.json", "parallel_3x2.urdf", "parallel_3x2.json"):
        assert (gen / name).read_text() == (ROBOTS / name).read_text(), name


# --- CLI ---------------------------------------------------------------------------------------


def _exe() -> str:
    beside = Path(sys.executable).parent / "urdfdyn"
    found = str(beside) if beside.exists() else shutil.which("urdfdyn")
    if not found:
        pytest.fail("the urdfdyn executable is not installed: pip install -e .")
    return found


def cli(*args):
    proc = subprocess.run([_exe(), *map(str, args)], capture_output=True, timeout=300)
    return proc.returncode, proc.stdout.decode(), proc.stderr.decode()


def _write_csv(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(float(x)) for x in r) + "\n")


def test_cli_four_bar_end_to_end(four_bar, tmp_path):
    t = np.linspace(0.0, 2.0, 201)
    q, qd, qdd = crank_motion(t)
    traj = tmp_path / "crank.csv"
    _write_csv(traj, ["t", "q_crank", "qd_crank", "qdd_crank"], np.c_[t, q, qd, qdd])
    out = tmp_path / "tau.csv"
    rc, stdout, err = cli("inverse", ROBOTS / "four_bar.urdf", traj, "--constraints",
                          ROBOTS / "four_bar.json", "-o", out, "--chunk-rows", "64")
    assert rc == 0, err
    assert stdout == "" and err == ""
    lines = out.read_text().splitlines()
    assert lines[0] == "t,tau_crank"
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    expected = closed_chain_inverse_dynamics(four_bar, q, qd, qdd)
    assert np.array_equal(table[:, 0], t)
    assert rel(table[:, 1], expected.u[:, 0]) <= 1e-12, "CLI tau_crank vs the library"


def test_cli_parallel_with_motion_and_derived_derivatives(parallel, tmp_path):
    t = np.linspace(0.0, 3.0, 301)
    q, _, _ = chain1_motion(parallel, t)
    traj = tmp_path / "chain1.csv"
    _write_csv(traj, ["t", "q_theta2", "q_theta1"], np.c_[t, q[:, 1], q[:, 0]])
    rc, stdout, err = cli("inverse", ROBOTS / "parallel_3x2.urdf", traj, "--constraints",
                          ROBOTS / "parallel_3x2.json", "--with-motion")
    assert rc == 0, err
    lines = stdout.splitlines()
    names = list(parallel.model.joint_names)
    assert lines[0].split(",") == (["t", "tau_theta1", "tau_theta3", "tau_theta5"]
                                   + [p + j for p in ("q_", "qd_", "qdd_") for j in names])
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    qd = gradient(q, t)
    qdd = gradient(qd, t)
    expected = closed_chain_inverse_dynamics(parallel, q, qd, qdd)
    assert rel(table[:, 1:4], expected.u) <= 1e-10, "CLI u vs the library"
    assert np.max(np.abs(table[:, 4:10] - expected.q)) <= 1e-12, "CLI q"
    h, _ = closure_residual(parallel, table[:, 4:10])
    assert np.max(np.abs(h)) <= 1e-12, "CLI q closes the loops"


def test_cli_errors(tmp_path):
    fb, fbj = ROBOTS / "four_bar.urdf", ROBOTS / "four_bar.json"
    out = tmp_path / "out.csv"
    dep = tmp_path / "dep.csv"
    dep.write_text("t,q_crank,q_rocker\n0,0,1\n0.1,0.1,1\n0.2,0.2,1\n")
    rc, stdout, err = cli("inverse", fb, dep, "--constraints", fbj, "-o", out)
    assert rc == 2 and not out.exists() and stdout == ""
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "column 'q_rocker': joint 'rocker' is a dependent coordinate" in err
    bad_json = tmp_path / "c.json"
    bad_json.write_text(json.dumps(_with(["actuated"], ["crnk"])))
    rc, _, err = cli("inverse", fb, dep, "--constraints", bad_json, "-o", out)
    assert rc == 2 and not out.exists()
    assert err == f"urdfdyn: error: {bad_json}: 'actuated': no joint named 'crnk' (did you mean " \
                  "'crank'?)\n"
    rc, _, err = cli("inverse", fb, dep, "--with-motion")
    assert rc == 2 and err == "urdfdyn: error: --with-motion: only with --constraints\n"
    # A row the mechanism cannot reach: the error names its line; no partial output file.
    par = urdfdyn.load(ROBOTS / "parallel_3x2.urdf")
    chain = load_closed_chain(ROBOTS / "parallel_3x2.json", par)
    q, qd, qdd = chain1_motion(chain, np.linspace(0, 1, 50))
    q[40, 1] = 0.0
    traj = tmp_path / "far.csv"
    _write_csv(traj, ["q_theta1", "q_theta2", "qd_theta1", "qd_theta2", "qdd_theta1",
                      "qdd_theta2"], np.c_[q, qd, qdd])
    rc, _, err = cli("inverse", ROBOTS / "parallel_3x2.urdf", traj, "--constraints",
                     ROBOTS / "parallel_3x2.json", "-o", out, "--chunk-rows", "16")
    assert rc == 2 and not out.exists() and err.count("\n") == 1
    assert err.startswith(f"urdfdyn: error: {traj}: line 42: "), err


def test_parallel_minimum_norm_against_the_full_system(parallel, parallel_solution):
    """The minimum-norm u from the full 6-equation system S_aᵀ u − Aᵀ λ = b in the 7 unknowns
    (u, λ), solved per sample by an SVD: the general solution is a particular one plus its
    null space, and the u part's norm is minimized over the null-space coefficients."""
    _, sol = parallel_solution
    model = parallel.model
    b = urdfdyn.inverse_dynamics(model, sol.q, sol.qd, sol.qdd)
    A = parallel.constraint.A(sol.q)
    S = np.eye(model.nq)[parallel.actuated_index]  # (3, 6)
    for i in range(0, len(sol.q), 30):
        K = np.hstack([S.T, -A[i].T])  # (6, 7)
        x0 = np.linalg.lstsq(K, b[i], rcond=None)[0]
        _, sv, Vt = np.linalg.svd(K)
        null = Vt[np.sum(sv > 1e-10 * sv[0]):].T  # (7, 1)
        # min over c of |u0 + N_u c|: least squares in c
        c = np.linalg.lstsq(null[:3], -x0[:3], rcond=None)[0]
        u_min = x0[:3] + null[:3] @ c
        assert rel(sol.u[i], u_min) <= 1e-9, f"minimum-norm u at sample {i}"
        assert rel(K @ np.r_[sol.u[i], sol.lam[i]], b[i]) <= 1e-12, f"(u, lam) at sample {i}"


def _pin_probe(pm, frame, point, pin):
    """A Pinocchio frame at ``point`` of link frame ``frame`` (same axes)."""
    name = f"{frame}_probe"
    if not pm.existFrame(name):
        fid = pm.getFrameId(frame, pin.FrameType.BODY)  # a link (a joint may share its name)
        f = pm.frames[fid]
        placement = f.placement * pin.SE3(np.eye(3), np.asarray(point, dtype=float))
        pm.addFrame(pin.Frame(name, f.parentJoint, fid, placement, pin.FrameType.OP_FRAME))
    return pm.getFrameId(name)


@pytest.mark.parametrize("name, urdf", [("four_bar", "four_bar.urdf"),
                                         ("parallel", "parallel_3x2.urdf")])
def test_torques_give_back_the_motion_in_pinocchio(name, urdf, request):
    """The oracle: Pinocchio's forwardDynamics with the closure rows built from its own frame
    Jacobians and classical accelerations (x_b − x_a in world axes, the file's axes kept)
    and our torques S_aᵀ u gives back the prescribed q̈; its multipliers are −λ."""
    pin = pytest.importorskip("pinocchio")
    from urdfdyn.compare import PinocchioOracle

    chain = request.getfixturevalue(name)
    _, sol = request.getfixturevalue(f"{name}_solution")
    oracle = PinocchioOracle(chain.model, ROBOTS / urdf)
    pm = oracle.pin_model
    probes = [(_pin_probe(pm, c.closure.frame_a, c.closure.point_a, pin),
               _pin_probe(pm, c.closure.frame_b, c.closure.point_b, pin), list(c.rows))
              for c in chain.closures]
    pd = pm.createData()
    worst = {"qdd": 0.0, "lam": 0.0}
    for i in range(0, len(sol.q), 25):
        Q, V = oracle.q(sol.q[i]), oracle.v(sol.qd[i])
        pin.forwardKinematics(pm, pd, Q, V, np.zeros(pm.nv))
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, Q)
        J, gamma = [], []
        for fa, fb, rows in probes:
            lwa = pin.LOCAL_WORLD_ALIGNED
            Jab = (pin.getFrameJacobian(pm, pd, fb, lwa) - pin.getFrameJacobian(pm, pd, fa, lwa))
            acc = (pin.getFrameClassicalAcceleration(pm, pd, fb, lwa).linear
                   - pin.getFrameClassicalAcceleration(pm, pd, fa, lwa).linear)
            J.append(Jab[:3][rows])
            gamma.append(acc[rows])
        a = pin.forwardDynamics(pm, pd, Q, V, oracle.v(sol.tau[i]), np.vstack(J),
                                np.concatenate(gamma))
        worst["qdd"] = max(worst["qdd"], rel(oracle.vector(a), sol.qdd[i]))
        worst["lam"] = max(worst["lam"], rel(-pd.lambda_c, sol.lam[i]))
    assert max(worst.values()) <= 1e-9, f"{name}: Pinocchio with our torques: {worst}"
