"""The fast paths against the plain recursion (urdfdyn.dynamics.joint_forces).

- the chunked recursion (urdfdyn.fast) for long trajectories,
- the all-joints-at-once root-frame path (urdfdyn.fast_small) for one state,
- the dispatch of urdfdyn.inverse_dynamics between them: N = 1, 2, the small-batch threshold,
  the chunk size ± 1, any batch shape (..., nq),
- batch_states, whose one-sum finiteness check must keep the old errors.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from reuse import check_alone_then_in_two_threads
from robotdata import loadable_example_robots

import urdfdyn
from urdfdyn import dynamics, fast, fast_small
from urdfdyn.compare import random_states

TOLERANCE = 1e-12
MIMIC_ARM = Path(__file__).parent / "urdfs" / "mimic_arm.urdf"  # multiplier 2, offset 0.1


MODELS = loadable_example_robots()


def _plain(model, q, qd, qdd, gravity=dynamics.GRAVITY):
    """τ (..., nq) by the plain recursion, projected onto the coordinates."""
    tau = dynamics.joint_forces(
        model,
        model.joint_positions(q),
        model.joint_rates(qd),
        model.joint_rates(qdd),
        base_acceleration=dynamics.base_acceleration(gravity),
    )
    return model.coordinate_forces(tau)


def _error(a, b):
    """Largest difference relative to the scale of the reference (1 + max |b|)."""
    return float(np.max(np.abs(a - b), initial=0.0) / (1.0 + np.max(np.abs(b), initial=0.0)))


@pytest.mark.parametrize("model", MODELS)
def test_aligned_recursion_equals_plain(model, monkeypatch):
    # A chunk size that does not divide N exercises the chunk boundaries.
    monkeypatch.setattr(fast, "CHUNK", 7)
    q, qd, qdd = random_states(model, 30, seed=5)
    theta, theta_d, theta_dd = (
        model.joint_positions(q),
        model.joint_rates(qd),
        model.joint_rates(qdd),
    )
    Vd0 = dynamics.base_acceleration((0.3, -1.0, -9.81))
    plain = dynamics.joint_forces(model, theta, theta_d, theta_dd, base_acceleration=Vd0)
    aligned = fast.joint_forces_aligned(model, theta, theta_d, theta_dd, Vd0)
    err = np.max(np.abs(aligned - plain) / (1 + np.abs(plain)), initial=0.0)
    assert err <= TOLERANCE, f"{model.name}: aligned joint forces differ by {err:.2e}"
    # and in coordinates (the mimic projection by rows)
    tau_q = fast.inverse_dynamics_aligned(model, q, qd, qdd, Vd0)
    err = _error(tau_q, model.coordinate_forces(plain))
    assert err <= TOLERANCE, f"{model.name}: aligned coordinate forces differ by {err:.2e}"


@pytest.mark.parametrize("model", MODELS)
def test_one_state_path_equals_plain(model):
    q, qd, qdd = random_states(model, 5, seed=6)
    theta, theta_d, theta_dd = (
        model.joint_positions(q),
        model.joint_rates(qd),
        model.joint_rates(qdd),
    )
    Vd0 = dynamics.base_acceleration((0.3, -1.0, -9.81))
    plain = dynamics.joint_forces(model, theta, theta_d, theta_dd, base_acceleration=Vd0)
    for k in range(5):
        small = fast_small.joint_forces_small(model, theta[k], theta_d[k], theta_dd[k], Vd0)
        err = _error(small, plain[k])
        assert err <= TOLERANCE, f"{model.name}: one-state joint forces differ by {err:.2e}"
        tau_q = fast_small.inverse_dynamics_one(model, q[k], qd[k], qdd[k], Vd0)
        err = _error(tau_q, model.coordinate_forces(plain[k]))
        assert err <= TOLERANCE, f"{model.name}: one-state coordinate forces differ by {err:.2e}"


def test_one_state_inputs_other_than_float64_arrays(erd_dir):
    # lists, float32 and int arrays, read-only and strided arrays take the checked path (or
    # the small one) and give the same τ; a huge finite state whose sum overflows is accepted
    model = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    q, qd, qdd = random_states(model, 1, seed=14)
    q, qd, qdd = q[0], qd[0], qdd[0]
    ref = _plain(model, q, qd, qdd)
    assert fast_small.inverse_dynamics_one(model, q.tolist(), qd, qdd, dynamics.GRAVITY) is None
    strided = np.repeat(q, 2)[::2]
    readonly = qdd.copy()
    readonly.flags.writeable = False
    for states in (
        (q.tolist(), qd.tolist(), qdd.tolist()),
        (q.astype(np.float32).astype(float), qd, qdd),
        (strided, qd, readonly),
        (np.zeros(model.nq, dtype=int), qd, qdd),
    ):
        expected = _plain(model, *(np.asarray(s, float) for s in states))
        tau = urdfdyn.inverse_dynamics(model, *states)
        assert tau.shape == (model.nq,), "one-state tau shape"
        assert _error(tau, expected) <= TOLERANCE, "one-state tau for other input types"
    assert _error(urdfdyn.inverse_dynamics(model, q, qd, qdd), ref) <= TOLERANCE, "one state"
    huge = np.full(model.nq, 1e308)
    with np.errstate(over="ignore", invalid="ignore"):
        tau = urdfdyn.inverse_dynamics(model, huge, huge, np.zeros(model.nq))
    assert tau.shape == (model.nq,), "one-state tau shape for a huge state"
    for name, position in (("q", 0), ("qd", 1), ("qdd", 2)):
        states = [q.copy(), qd.copy(), qdd.copy()]
        states[position][3] = np.nan
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no RuntimeWarning from computing with it
            with pytest.raises(urdfdyn.TrajectoryError, match=rf"^{name}: non-finite value nan"):
                urdfdyn.inverse_dynamics(model, *states)
        states[position][3] = np.inf
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises(urdfdyn.TrajectoryError, match=rf"^{name}: non-finite value inf"):
                urdfdyn.inverse_dynamics(model, *states)
    with pytest.raises(urdfdyn.TrajectoryError, match=r"q: expected shape"):
        urdfdyn.inverse_dynamics(model, q[:3], qd, qdd)


def _dispatch_models(erd_dir):
    robots = erd_dir
    return [
        urdfdyn.load(robots / "panda_description/urdf/panda.urdf"),  # mimic fingers
        urdfdyn.load(robots / "talos_data/robots/talos_reduced.urdf"),  # a tree
        urdfdyn.load(MIMIC_ARM),  # mimic with multiplier and offset, a prismatic joint
    ]


def test_dispatch_sizes_equal_plain(erd_dir):
    # Batches on both sides of the chunk size and of the padding to LANES, N = 0 included.
    chunk = fast.CHUNK
    sizes = [0, 1, 2, fast.LANES - 1, fast.LANES + 1, 24, chunk - 1, chunk, chunk + 1]
    sizes += [2 * chunk + 3]
    for model in _dispatch_models(erd_dir):
        q, qd, qdd = random_states(model, max(sizes), seed=11)
        plain = _plain(model, q, qd, qdd)
        for N in sizes:
            tau = urdfdyn.inverse_dynamics(model, q[:N], qd[:N], qdd[:N])
            assert tau.shape == (N, model.nq), f"{model.name}: tau shape at N = {N}"
            err = _error(tau, plain[:N])
            assert err <= TOLERANCE, f"{model.name}: tau differs by {err:.2e} at N = {N}"


def test_one_state_and_batch_shapes(erd_dir):
    for model in _dispatch_models(erd_dir):
        q, qd, qdd = random_states(model, 24, seed=12)
        plain = _plain(model, q, qd, qdd, gravity=(0.5, 0.0, -9.7))

        def tau(*states, model=model):
            return urdfdyn.inverse_dynamics(model, *states, gravity=(0.5, 0.0, -9.7))

        # one state (nq,) -> (nq,), the small path
        one = tau(q[3], qd[3], qdd[3])
        assert one.shape == (model.nq,), f"{model.name}: one-state tau shape"
        assert _error(one, plain[3]) <= TOLERANCE, f"{model.name}: one-state tau"
        # (…, nq) batches
        for shape in ((2, 3), (2, 12), (1, 1, 1)):
            n = int(np.prod(shape))
            states = [x[:n].reshape(*shape, model.nq) for x in (q, qd, qdd)]
            t = tau(*states)
            assert t.shape == (*shape, model.nq), f"{model.name}: tau shape for {shape}"
            err = _error(t, plain[:n].reshape(*shape, model.nq))
            assert err <= TOLERANCE, f"{model.name}: tau for batch shape {shape}"
        # broadcasting one q against a batch of qd, qdd
        t = tau(q[0], qd[:5], qdd[:5])
        q0 = np.broadcast_to(q[0], (5, model.nq))
        ref = _plain(model, q0, qd[:5], qdd[:5], gravity=(0.5, 0.0, -9.7))
        assert _error(t, ref) <= TOLERANCE, f"{model.name}: broadcast q against a batch"


def test_single_state_and_batch_paths_agree(erd_dir):
    model = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    q, qd, qdd = random_states(model, 40, seed=2)
    batch = urdfdyn.inverse_dynamics(model, q, qd, qdd)  # chunked path
    single = np.array([urdfdyn.inverse_dynamics(model, *s) for s in zip(q, qd, qdd, strict=True)])
    np.testing.assert_allclose(batch, single, rtol=1e-13, atol=1e-12)
    # in a batch a sample's τ does not depend on the batch around it, to the bit
    for k in (1, 3, 8, 13):
        parts = [urdfdyn.inverse_dynamics(model, q[i : i + k], qd[i : i + k], qdd[i : i + k])
                 for i in range(0, 40, k)]
        assert np.array_equal(np.concatenate(parts), batch), f"tau in batches of {k} rows"


def test_batch_states_errors_and_overflowing_sums(erd_dir):
    model = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    q, qd, qdd = random_states(model, 4, seed=3)
    bad = qd.copy()
    bad[2, 5] = np.nan
    message = r"qd: non-finite value nan .* at sample \(2,\)"
    with pytest.raises(urdfdyn.TrajectoryError, match=message):
        urdfdyn.inverse_dynamics(model, q, bad, qdd)
    bad = qdd[1].copy()
    bad[0] = -np.inf
    with pytest.raises(urdfdyn.TrajectoryError, match=r"qdd: non-finite value -inf for joint"):
        urdfdyn.inverse_dynamics(model, q[1], qd[1], bad)
    with pytest.raises(urdfdyn.TrajectoryError, match=r"q: expected shape"):
        urdfdyn.inverse_dynamics(model, q[:, :3], qd, qdd)
    # finite entries whose sum overflows are still accepted, small or large batches
    for N in (2, 5000):
        huge = np.full((N, model.nq), 1e308)
        states = dynamics.batch_states(model, q=huge, qd=huge)
        assert all(np.array_equal(s, huge) for s in states), f"batch_states of 1e308 at N={N}"
    # and a nan in a large batch is found
    bad = np.zeros((5000, model.nq))
    bad[4321, 1] = np.nan
    with pytest.raises(urdfdyn.TrajectoryError, match=r"qd: non-finite .* at sample \(4321,\)"):
        dynamics.batch_states(model, q=np.zeros_like(bad), qd=bad)


def test_angles_where_tan_half_angle_is_extreme(erd_dir):
    # cos θ, sin θ come from tan(θ/2) on the chunked path: θ = ±π (tan(θ/2) ≈ ±1.6e16),
    # ±π/2, 0, and far-wound angles must give the same forces as cos and sin.
    model = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    angles = np.array([np.pi, -np.pi, np.pi / 2, -np.pi / 2, 0.0, 3 * np.pi, 1e3, -2.5e4])
    N = 32
    q = np.resize(angles, (N, model.nq))
    _, qd, qdd = random_states(model, N, seed=13)
    err = _error(urdfdyn.inverse_dynamics(model, q, qd, qdd), _plain(model, q, qd, qdd))
    assert err <= TOLERANCE, f"tau at extreme half-angle tangents differs by {err:.2e}"


def test_one_state_constants_are_cached_per_model_and_dropped_with_it(erd_dir):
    import gc

    model = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    q, qd, qdd = (x[0] for x in random_states(model, 1, seed=15))
    tau = urdfdyn.inverse_dynamics(model, q, qd, qdd)
    key = id(model)
    assert fast_small._SMALL[key][1] is fast_small.small_model(model), "constants cached"
    # a second model of the same robot has its own constants and the same τ
    other = urdfdyn.load(erd_dir / "panda_description/urdf/panda.urdf")
    assert np.array_equal(urdfdyn.inverse_dynamics(other, q, qd, qdd), tau), "τ of a reload"
    del model
    gc.collect()
    assert key not in fast_small._SMALL, "constants of a dead model are dropped"


def test_chunks_are_equal_at_one_width():
    # fast.chunk_bounds, which every chunked path uses: N is split into ceil(N / most) chunks
    # whose sizes differ by at most one, covering the samples in order, all at one working
    # width (a multiple of the given one, at most `most` when `most` is a multiple of it): no
    # narrow last chunk paying a full chunk's fixed cost, one set of working arrays.
    for most in (7, 128, 768, 1024, fast.CHUNK):
        sizes_N = (0, 1, 7, 8, 9, most - 1, most, most + 1, 2 * most + 3, 128 * most + 1)
        for N in (*sizes_N, 10**4, 10**5):
            for multiple in (fast.LANES, 16):
                bounds, B = fast.chunk_bounds(N, most, multiple)
                sizes = np.diff(bounds)
                where = f"N = {N}, most {most}, multiple {multiple}"
                assert bounds[0] == 0 and bounds[-1] == N, f"chunks miss samples: {where}"
                assert len(sizes) == -(-N // most), f"chunk count at {where}"
                if N:
                    assert sizes.max() - sizes.min() <= 1, f"unequal chunks at {where}"
                    assert sizes.max() <= B, f"width {B} below a chunk at {where}"
                assert B % multiple == 0 and B > 0, f"width {B} at {where}"
                if most % multiple == 0:
                    assert B <= most, f"width {B} above the chunk at {where}"


def test_working_arrays_and_bound_steps_kept_between_calls(erd_dir):
    # Consecutive calls in a thread reuse its working arrays and the steps bound to them (by
    # chunk width): alternate robots (mimic joints, a tree, a multiplier and offset) and
    # sizes (more widths than are kept), in one thread and then in two at once; every τ must
    # equal, to the bit, that of a call on fresh arrays.
    models = _dispatch_models(erd_dir)
    calls = []
    for k, (model, N) in enumerate(
        [(models[0], 40), (models[1], 1100), (models[0], 9), (models[2], 30), (models[0], 3),
         (models[0], 17), (models[0], 33), (models[0], 65), (models[1], 3), (models[0], 5000)]
    ):
        q, qd, qdd = random_states(model, N, seed=20 + k)
        fast._LAST_ROWS.value = None
        calls.append((model, q, qd, qdd, urdfdyn.inverse_dynamics(model, q, qd, qdd)))

    def check(model, q, qd, qdd, fresh):
        tau = urdfdyn.inverse_dynamics(model, q, qd, qdd)
        assert np.array_equal(tau, fresh), f"{model.name}: τ at N = {len(q)} after reuse"

    check_alone_then_in_two_threads(check, calls, repeats=5)


def test_one_state_work_arrays_kept_per_thread(erd_dir):
    # One state writes into arrays kept per thread and model (fast_small._Work): alternate
    # robots (mimic fingers, a tree, a multiplier with offset and a slide) and quantities
    # (τ, M, C, and the joint forces of the plain-recursion check), in one thread and then in
    # two at once; every result must equal, to the bit, that of a call on fresh arrays, and
    # stay as it was returned when later calls reuse the arrays.
    models = _dispatch_models(erd_dir)
    Vd0 = dynamics.base_acceleration(dynamics.GRAVITY)

    def results(model, q, qd, qdd):
        theta, theta_d = model.joint_positions(q), model.joint_rates(qd)
        return (
            urdfdyn.inverse_dynamics(model, q, qd, qdd),
            urdfdyn.mass_matrix(model, q),
            urdfdyn.coriolis_matrix(model, q, qd),
            fast_small.joint_forces_small(model, theta, theta_d, model.joint_rates(qdd), Vd0),
        )

    calls = []
    for k in range(9):
        model = models[k % 3]
        q, qd, qdd = (x[0] for x in random_states(model, 1, seed=40 + k))
        vars(fast_small.small_model(model).per_thread).clear()  # fresh arrays
        fresh = results(model, q, qd, qdd)
        calls.append((model, q, qd, qdd, fresh, [a.copy() for a in fresh]))

    def check(model, q, qd, qdd, fresh, copies):
        names = ("tau", "M", "C", "joint forces")
        for name, again, first in zip(names, results(model, q, qd, qdd), fresh, strict=True):
            assert np.array_equal(again, first), f"{model.name}: {name} of one state after reuse"

    check_alone_then_in_two_threads(check, calls, repeats=20)
    for model, *_, fresh, copies in calls:
        for name, kept, copy in zip(("tau", "M", "C", "joint forces"), fresh, copies, strict=True):
            assert np.array_equal(kept, copy), f"{model.name}: a returned {name} was overwritten"


def test_one_state_coriolis_arrays_only_for_its_callers(erd_dir):
    # The Coriolis matrix's work arrays (fast_small._CoriolisWork) are made on its first call:
    # a caller of τ, M and forward dynamics only does not hold them.
    model = _dispatch_models(erd_dir)[1]
    q, qd, qdd = (x[0] for x in random_states(model, 1, seed=3))
    per_thread = vars(fast_small.small_model(model).per_thread)
    per_thread.clear()
    urdfdyn.inverse_dynamics(model, q, qd, qdd)
    urdfdyn.mass_matrix(model, q)
    urdfdyn.forward_dynamics(model, q, qd, urdfdyn.inverse_dynamics(model, q, qd, qdd))
    assert per_thread["work"].coriolis is None, "Coriolis arrays made without a Coriolis call"
    C = urdfdyn.coriolis_matrix(model, q, qd)
    assert per_thread["work"].coriolis is not None, "the Coriolis call kept no arrays"
    assert np.array_equal(urdfdyn.coriolis_matrix(model, q, qd), C), "C of one state again"
