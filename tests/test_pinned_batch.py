"""The pinned walker batched through a replicated Pinocchio model (fel/walker/pinned_batch.py) against PinnedStance
one state at a time: bit-identical (tolerance 0.0), because each copy's tree runs the same operations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fel.walker.pinned_batch import MAX_COPIES, PinnedBatch, PinnedBatches, chunks, replicate_model
from tests.support.closed_forms import biped_pinned

URDF = Path(__file__).resolve().parents[1] / "robots" / "planar_biped.urdf"

COPIES = 4


def _pinned():
    return biped_pinned(pin.buildModelFromUrdf(str(URDF)))


def _angles(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return rng.uniform(-0.4, 0.4, (COPIES, 3)), rng.normal(0.0, 1.0, (COPIES, 3)), rng.normal(0.0, 3.0, (COPIES, 3))


def test_replicated_model_evaluates_each_copy_as_the_model_alone():
    """RNEA, CRBA and the foot's frame Jacobian of copy c equal the single model's at copy c's state (0.0), and the
    copies do not couple (the mass matrix's off-diagonal blocks are exactly zero)."""
    pinned = _pinned()
    model = pinned.model
    big = replicate_model(model, COPIES)
    assert (big.nq, big.nv) == (COPIES * model.nq, COPIES * model.nv)
    rng = np.random.default_rng(3)
    q, v, a = (rng.normal(size=(COPIES, model.nv)) for _ in range(3))
    data, big_data = model.createData(), big.createData()
    tau = pin.rnea(big, big_data, q.ravel(), v.ravel(), a.ravel()).reshape(COPIES, model.nv)
    mass = pin.crba(big, big_data, q.ravel()).copy()
    pin.computeJointJacobians(big, big_data, q.ravel())
    for c in range(COPIES):
        block = slice(c * model.nv, (c + 1) * model.nv)
        assert np.array_equal(tau[c], pin.rnea(model, data, q[c], v[c], a[c]))
        assert np.array_equal(mass[block, block], pin.crba(model, data, q[c]))
        others = np.delete(mass[block], np.r_[block], axis=1)
        assert not others.any()
        pin.computeJointJacobians(model, data, q[c])
        alone = pin.getFrameJacobian(model, data, model.getFrameId("left_foot"), pin.LOCAL_WORLD_ALIGNED)
        copy = pin.getFrameJacobian(big, big_data, big.getFrameId(f"c{c}/left_foot"), pin.LOCAL_WORLD_ALIGNED)
        assert np.array_equal(copy[:, block], alone)
        assert not np.delete(copy, np.r_[block], axis=1).any()


@pytest.mark.parametrize("stance", ["left", "right"])
def test_batched_state_and_inverse_dynamics_equal_pinned_stance(stance):
    pinned = _pinned()
    batch = PinnedBatch(pinned, COPIES)
    th, th_dot, th_ddot = _angles(np.random.default_rng(5))
    foot = np.array([0.3, -0.02])
    q, v, a, phi = batch.state(th, th_dot, th_ddot, stance, foot)
    torque, inertia = batch.torque_and_inertia(th, th_dot, th_ddot, stance, foot, 2)
    for c in range(COPIES):
        alone = pinned.state(th[c], th_dot[c], th_ddot[c], stance, foot)
        for got, want in ((q[c], alone.q), (v[c], alone.v), (a[c], alone.a), (phi[c], alone.phi)):
            assert np.array_equal(got, want)
        inv = pinned.inverse_dynamics(th[c], th_dot[c], th_ddot[c], stance, foot, 2)
        assert np.array_equal(torque[c], inv.torque)
        assert np.array_equal(inertia[c], inv.d_acceleration)


def test_batch_refuses_a_wrong_shape_and_the_stance_column():
    batch = PinnedBatch(_pinned(), COPIES)
    th = np.zeros((COPIES + 1, 3))
    with pytest.raises(ValueError, match=r"\(4, 3\)"):
        batch.state(th, th, th, "left", np.zeros(2))
    th = np.zeros((COPIES, 3))
    with pytest.raises(ValueError, match="stance column"):
        batch.torque_and_inertia(th, th, th, "left", np.zeros(2), 0)
    with pytest.raises(ValueError, match="at least 1"):
        replicate_model(_pinned().model, 0)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_batched_full_inverse_dynamics_equals_pinned_stance(stance):
    """The feedforward's full derivatives (RNEA derivatives on the replicated model), each seed at its own foot."""
    pinned = _pinned()
    batch = PinnedBatch(pinned, COPIES)
    rng = np.random.default_rng(11)
    th, th_dot, th_ddot = _angles(rng)
    feet = rng.normal(0.0, 0.5, (COPIES, 2))
    got = batch.inverse_dynamics(th, th_dot, th_ddot, stance, feet, 2)
    for c in range(COPIES):
        inv = pinned.inverse_dynamics(th[c], th_dot[c], th_ddot[c], stance, feet[c], 2, full=True)
        for value, want in zip(got, (inv.torque, inv.d_acceleration, inv.d_position, inv.d_velocity)):
            assert np.array_equal(value[c], want)


def test_replicated_model_keeps_gravity_and_armature():
    """A sloped gravity and a joint armature (both enter RNEA and CRBA) are the source model's in every copy."""
    model = _pinned().model.copy()
    model.gravity = pin.Motion(np.array([-1.7, 0.0, -9.6]), np.zeros(3))
    model.armature = np.array([0.0, 0.0, 0.0, 0.2, 0.3])
    big = replicate_model(model, COPIES)
    rng = np.random.default_rng(13)
    q, v, a = (rng.normal(size=(COPIES, model.nv)) for _ in range(3))
    data, big_data = model.createData(), big.createData()
    tau = pin.rnea(big, big_data, q.ravel(), v.ravel(), a.ravel()).reshape(COPIES, model.nv)
    mass = pin.crba(big, big_data, q.ravel())
    for c in range(COPIES):
        block = slice(c * model.nv, (c + 1) * model.nv)
        assert np.array_equal(tau[c], pin.rnea(model, data, q[c], v[c], a[c]))
        assert np.array_equal(mass[block, block], pin.crba(model, data, q[c]))


def test_chunks_cover_the_seeds_in_order_and_batches_refuse_too_many_copies():
    for count in (1, 2, MAX_COPIES, MAX_COPIES + 1, 3 * MAX_COPIES - 1, 47):
        parts = chunks(count)
        assert [i for part in parts for i in range(count)[part]] == list(range(count))
        assert max(part.stop - part.start for part in parts) <= MAX_COPIES
        assert max(part.stop - part.start for part in parts) - min(part.stop - part.start for part in parts) <= 1
    with pytest.raises(ValueError, match="at most"):
        PinnedBatches(_pinned())(MAX_COPIES + 1)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_zero_dynamics_inverse_dynamics_equals_torso_acceleration_then_inverse_dynamics(stance):
    """The zero-dynamics feedforward from one evaluation of the kinematics, at each seed's foot, against the pinned
    walker's torso_acceleration (foot at 0) and inverse_dynamics one seed at a time: the same up to the order of the
    sums (the torso acceleration to rtol 1e-12 and atol 1e-10 rad/s^2; torques and derivatives to rtol 1e-12 and
    atol 1e-9), and with it the stance foot's torque, 1^T f, below 1e-9 N m."""
    from fel.walker.orbit import torso_acceleration

    pinned = _pinned()
    batch = PinnedBatch(pinned, COPIES)
    rng = np.random.default_rng(17)
    th, th_dot, th_ddot = _angles(rng)
    feet = rng.normal(0.0, 0.5, (COPIES, 2))
    acceleration, got = batch.zero_dynamics_inverse_dynamics(th, th_dot, th_ddot, stance, feet, 2)
    for c in range(COPIES):
        want = torso_acceleration(pinned, th[c], th_dot[c], th_ddot[c], stance)
        np.testing.assert_allclose(acceleration[c], want, rtol=1e-12, atol=1e-10)
        whole = np.append(th_ddot[c, :2], want)
        inv = pinned.inverse_dynamics(th[c], th_dot[c], whole, stance, feet[c], 2, full=True)
        for value, expected in zip(got, (inv.torque, inv.d_acceleration, inv.d_position, inv.d_velocity)):
            np.testing.assert_allclose(value[c], expected, rtol=1e-12, atol=1e-9)
        assert abs(got[0][c].sum()) <= 1e-9


def test_foot_heights_equal_pinned_stance_foot_positions():
    """Both feet's heights of every copy from one framesForwardKinematics, against PinnedStance.foot_position (0.0)."""
    pinned = _pinned()
    batch = PinnedBatch(pinned, COPIES)
    q = np.random.default_rng(19).normal(0.0, 0.4, (COPIES, pinned.nv))
    heights = batch.foot_heights(q)
    for leg in pinned.legs:
        assert np.array_equal(heights[leg], [pinned.foot_position(q[c], leg)[1] for c in range(COPIES)])
    with pytest.raises(ValueError, match="shape"):
        batch.foot_heights(q[:-1])
