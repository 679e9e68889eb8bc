"""Property tests (hypothesis) for engine.core.quat: the identities every caller relies on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from engine.core import quat

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quats(draw):
    q = np.array([draw(finite) for _ in range(4)])
    assume(np.linalg.norm(q) > 0.1)
    return q / np.linalg.norm(q)


@st.composite
def vectors(draw, scale=10.0, min_norm=0.0):
    v = np.array([draw(st.floats(-scale, scale, allow_nan=False)) for _ in range(3)])
    assume(np.linalg.norm(v) >= min_norm)
    return v


def same_rotation(a, b, atol=1e-9):
    """q and -q are the same rotation."""
    return abs(abs(float(quat.dot(a, b))) - 1.0) < atol


# Per-test settings (not a global profile, which would leak into other modules' hypothesis tests).
fast = settings(max_examples=60, deadline=None)


@fast
@given(unit_quats(), unit_quats(), unit_quats())
def test_mul_is_associative(a, b, c):
    assert np.allclose(quat.mul(quat.mul(a, b), c), quat.mul(a, quat.mul(b, c)), atol=1e-12)


@fast
@given(unit_quats())
def test_inverse_undoes_the_rotation(q):
    ident = quat.identity()
    assert np.allclose(quat.mul(q, quat.inv(q)), ident, atol=1e-12)
    assert np.allclose(quat.mul(quat.inv(q), q), ident, atol=1e-12)
    assert np.allclose(quat.inv_mul(q, q), ident, atol=1e-12)
    assert np.allclose(quat.mul_inv(q, q), ident, atol=1e-12)


@fast
@given(unit_quats(), vectors())
def test_rotate_equals_matrix_rotate_and_inverse_rotate_undoes_it(q, v):
    assert np.allclose(quat.rotate(q, v), quat.to_matrix(q) @ v, atol=1e-10)
    assert np.allclose(quat.inv_rotate(q, quat.rotate(q, v)), v, atol=1e-10)
    assert np.isclose(np.linalg.norm(quat.rotate(q, v)), np.linalg.norm(v), atol=1e-10)


@fast
@given(unit_quats(), unit_quats(), vectors())
def test_mul_composes_rotations_b_first(a, b, v):
    assert np.allclose(quat.rotate(quat.mul(a, b), v), quat.rotate(a, quat.rotate(b, v)), atol=1e-10)


@fast
@given(vectors(min_norm=1e-3), st.floats(1e-3, np.pi - 1e-3))
def test_axis_angle_round_trip(axis, angle):
    q = quat.from_axis_angle(axis, angle)
    assert np.isclose(np.linalg.norm(q), 1.0)
    back_axis, back_angle = quat.to_axis_angle(q)
    assert np.isclose(back_angle, angle, atol=1e-9)
    assert np.allclose(back_axis, axis / np.linalg.norm(axis), atol=1e-9)


@fast
@given(unit_quats())
def test_to_axis_angle_then_back_is_the_same_rotation(q):
    axis, angle = quat.to_axis_angle(q)
    assert 0.0 <= angle <= np.pi + 1e-12
    assert same_rotation(quat.from_axis_angle(axis, angle), q)


@fast
@given(unit_quats())
def test_exp_of_log_is_the_quaternion(q):
    assert np.allclose(quat.exp(quat.log(q)), q, atol=1e-12)


@fast
@given(vectors(scale=2.0))
def test_log_of_exp_is_the_vector_below_pi(v):
    assume(np.linalg.norm(v) < np.pi - 1e-6)
    q = quat.exp(v)
    assert np.isclose(np.linalg.norm(q), 1.0)
    assert np.allclose(quat.log(q), v, atol=1e-9)


@fast
@given(vectors(scale=3.0))
def test_scaled_angle_axis_round_trip(v):
    assume(np.linalg.norm(v) < np.pi - 1e-6)
    q = quat.from_scaled_angle_axis(v)
    assert np.allclose(quat.to_scaled_angle_axis(q), v, atol=1e-9)
    axis, angle = quat.to_axis_angle(q)
    assert np.isclose(angle, np.linalg.norm(v), atol=1e-9)


@fast
@given(unit_quats())
def test_to_scaled_angle_axis_is_the_shortest_arc(q):
    v = quat.to_scaled_angle_axis(q)
    assert np.linalg.norm(v) <= np.pi + 1e-9
    assert same_rotation(quat.from_scaled_angle_axis(v), q)
    # q and -q give the same rotation vector (except half turns, where +-pi about the axis are equal).
    if abs(q[0]) > 1e-6:
        assert np.allclose(quat.to_scaled_angle_axis(-q), v, atol=1e-9)


def test_exp_and_log_near_zero_are_exact_to_first_order():
    tiny = np.array([1e-12, -2e-12, 3e-13])
    assert np.allclose(quat.exp(tiny), [1.0, *tiny], atol=1e-20)
    assert np.allclose(quat.log(quat.exp(tiny)), tiny, atol=1e-20)
    assert np.array_equal(quat.log(quat.identity()), np.zeros(3))


@pytest.mark.parametrize("order", quat.EULER_ORDERS)
@fast
@given(a=st.floats(-np.pi, np.pi), b=st.floats(-np.pi, np.pi), c=st.floats(-np.pi, np.pi))
def test_euler_round_trip_every_order(order, a, b, c):
    q = quat.from_euler([a, b, c], order)
    angles = quat.to_euler(q, order)
    assert -np.pi / 2 - 1e-12 <= angles[1] <= np.pi / 2 + 1e-12
    assert same_rotation(quat.from_euler(angles, order), q)


@pytest.mark.parametrize("order", quat.EULER_ORDERS)
@fast
@given(a=st.floats(-np.pi, np.pi), c=st.floats(-np.pi, np.pi), sign=st.sampled_from([-1.0, 1.0]),
       delta=st.sampled_from([0.0, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3]))
def test_euler_round_trip_near_gimbal_lock(order, a, c, sign, delta):
    q = quat.from_euler([a, sign * (np.pi / 2 - delta), c], order)
    back = quat.from_euler(quat.to_euler(q, order), order)
    # Only a +- c is defined at the lock; the rotation must still come back.
    assert same_rotation(back, q, atol=1e-7)
    v = np.array([0.3, -0.5, 0.8])
    assert np.allclose(quat.rotate(back, v), quat.rotate(q, v), atol=1e-6)


@pytest.mark.parametrize("order", quat.EULER_ORDERS)
def test_euler_composes_in_bvh_channel_order(order):
    angles = np.array([0.3, -0.7, 1.1])
    eye = np.eye(3)
    axes = {"x": eye[0], "y": eye[1], "z": eye[2]}
    expected = quat.identity()
    for axis, angle in zip(order, angles):
        expected = quat.mul(expected, quat.from_axis_angle(axes[axis], angle))
    assert np.allclose(quat.from_euler(angles, order), expected)
    assert np.allclose(quat.from_euler(angles, order.upper()), expected)


def test_unknown_euler_order_is_an_error():
    with pytest.raises(ValueError, match="xyx"):
        quat.from_euler([0.0, 0.0, 0.0], "xyx")


@fast
@given(unit_quats())
def test_matrix_round_trip(q):
    m = quat.to_matrix(q)
    assert np.allclose(m @ m.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(m), 1.0)
    back = quat.from_matrix(m)
    assert back[0] >= 0.0
    assert same_rotation(back, q)
    if abs(q[0]) > 1e-6:  # w = 0 leaves the sign free
        assert np.allclose(back, quat.abs(q), atol=1e-9)


@fast
@given(vectors(scale=1.0, min_norm=1e-3), st.floats(np.pi - 1e-3, np.pi))
def test_matrix_round_trip_near_half_turn(axis, angle):
    q = quat.from_axis_angle(axis, angle)
    assert same_rotation(quat.from_matrix(quat.to_matrix(q)), q)


@fast
@given(vectors(min_norm=1e-2), vectors(min_norm=1e-2))
def test_between_maps_u_onto_v_by_the_shortest_arc(u, v):
    q = quat.between(u, v)
    un, vn = u / np.linalg.norm(u), v / np.linalg.norm(v)
    assert np.isclose(np.linalg.norm(q), 1.0)
    assert np.allclose(quat.rotate(q, un), vn, atol=1e-7)
    _, angle = quat.to_axis_angle(q)
    assert np.isclose(angle, np.arccos(np.clip(un @ vn, -1, 1)), atol=1e-6)


@fast
@given(vectors(min_norm=1e-2), st.floats(0.1, 10.0))
def test_between_opposite_and_equal_vectors(u, scale):
    un = u / np.linalg.norm(u)
    flip = quat.between(u, -scale * u)
    assert np.allclose(quat.rotate(flip, un), -un, atol=1e-9)
    assert np.allclose(quat.between(u, scale * u), quat.identity(), atol=1e-9)


def test_between_broadcasts_with_some_opposite_pairs():
    u = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    v = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -5.0]])
    q = quat.between(u, v)
    assert np.allclose(quat.rotate(q, u / np.linalg.norm(u, axis=1, keepdims=True)),
                       v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-12)


@fast
@given(unit_quats(), unit_quats())
def test_slerp_endpoints_and_unit_norm(a, b):
    assert np.allclose(quat.slerp(a, b, 0.0), a, atol=1e-9)
    assert same_rotation(quat.slerp(a, b, 1.0), b)
    ts = np.linspace(0.0, 1.0, 11)
    path = quat.slerp(np.broadcast_to(a, (11, 4)), np.broadcast_to(b, (11, 4)), ts)
    assert np.allclose(np.linalg.norm(path, axis=-1), 1.0)


@fast
@given(unit_quats(), unit_quats())
def test_slerp_has_constant_angular_speed_along_the_short_arc(a, b):
    total = quat.angle_between(a, b)
    assume(total > 1e-3)
    ts = np.linspace(0.0, 1.0, 9)
    path = quat.slerp(np.broadcast_to(a, (9, 4)), np.broadcast_to(b, (9, 4)), ts)
    steps = quat.angle_between(path[:-1], path[1:])
    assert np.allclose(steps, total / 8.0, atol=1e-7)
    assert total <= np.pi + 1e-9


@fast
@given(unit_quats(), unit_quats(), st.floats(0.0, 1.0))
def test_nlerp_is_unit_and_between_endpoints(a, b, t):
    q = quat.nlerp(a, b, t)
    assert np.isclose(np.linalg.norm(q), 1.0)
    total = quat.angle_between(a, b)
    # Angles near zero come through an arccos of a dot product near 1: ~sqrt(float eps) of noise.
    assert quat.angle_between(a, q) <= total + 1e-7


@fast
@given(st.lists(st.floats(-100.0, 100.0), min_size=4, max_size=4))
def test_normalize_is_unit_and_idempotent(values):
    q = np.array(values)
    n = quat.normalize(q)
    assert np.isclose(np.linalg.norm(n), 1.0)
    assert np.allclose(quat.normalize(n), n, atol=1e-15)
    if np.linalg.norm(q) > 1e-6:
        assert np.allclose(n * np.linalg.norm(q), q, atol=1e-9)


def test_normalize_of_zero_is_identity():
    out = quat.normalize(np.zeros((3, 4)))
    assert np.array_equal(out, quat.identity((3,)))


@fast
@given(unit_quats(), vectors())
def test_abs_is_the_same_rotation_with_non_negative_w(q, v):
    a = quat.abs(q)
    assert a[0] >= 0.0
    assert np.allclose(quat.rotate(a, v), quat.rotate(q, v), atol=1e-10)
    if q[0] != 0.0:  # w = 0 leaves the sign free
        assert np.allclose(quat.abs(-q), a)


@fast
@given(st.floats(-np.pi + 1e-6, np.pi - 1e-6))
def test_yaw_round_trip(angle):
    assert np.isclose(quat.yaw(quat.from_yaw(angle)), angle, atol=1e-12)
    forward = quat.rotate(quat.from_yaw(angle), [0.0, 0.0, 1.0])
    assert np.allclose(forward, [np.sin(angle), 0.0, np.cos(angle)], atol=1e-12)


def test_operations_broadcast_over_leading_axes():
    rng = np.random.default_rng(0)
    q = quat.normalize(rng.normal(size=(5, 7, 4)))
    v = rng.normal(size=(7, 3))
    assert quat.rotate(q, v).shape == (5, 7, 3)
    assert quat.mul(q, q[0]).shape == (5, 7, 4)
    assert quat.from_axis_angle(rng.normal(size=(5, 3)), 0.3).shape == (5, 4)
    assert quat.from_axis_angle([0.0, 1.0, 0.0], np.zeros(6)).shape == (6, 4)
    assert quat.to_euler(q, "zxy").shape == (5, 7, 3)
    assert quat.from_matrix(quat.to_matrix(q)).shape == (5, 7, 4)


def test_log_near_minus_one_with_a_subnormal_axis_keeps_exp_of_log_exact():
    """Found by hypothesis: the axis of (-1, 0, 0, 1.8e-158) came out 1 + 8.5e-9 long (the norm of a
    vector whose squares are subnormal loses digits), so exp(log(q)) missed q by 8.5e-9."""
    q = np.array([-1.0, 0.0, 0.0, 1.77649296e-158])
    assert np.allclose(quat.exp(quat.log(q)), q, atol=1e-12)
