import numpy as np
import pytest

from pivotplan.geometry.rotations import (
    check_quaternion,
    matrix_from_axis_angle,
    matrix_from_quaternion,
    quaternion_angle,
    quaternion_from_matrix,
    quaternion_multiply,
    rotation_between_vectors,
)

from .conftest import random_rotation


def test_hamilton_product_rule():
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    assert np.allclose(quaternion_multiply(i, j), k)
    assert np.allclose(quaternion_multiply(j, i), -k)
    assert np.allclose(quaternion_multiply(i, i), [-1, 0, 0, 0])


def test_product_matches_matrix_product(rng):
    for _ in range(20):
        qa, qb = (quaternion_from_matrix(random_rotation(rng)) for _ in range(2))
        R = matrix_from_quaternion(quaternion_multiply(qa, qb))
        assert np.allclose(R, matrix_from_quaternion(qa) @ matrix_from_quaternion(qb))


def test_scalar_first_convention():
    # 90 degrees about z: w = cos 45, z = sin 45.
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    assert np.allclose(matrix_from_quaternion(q) @ [1, 0, 0], [0, 1, 0])


def test_matrix_quaternion_round_trip_and_sign(rng):
    for _ in range(20):
        R = random_rotation(rng)
        q = quaternion_from_matrix(R)
        assert q[0] >= 0
        assert np.allclose(matrix_from_quaternion(q), R)
        assert np.allclose(matrix_from_quaternion(-q), R)
        assert quaternion_angle(q, -q) == pytest.approx(0, abs=1e-7)


def test_axis_angle_and_vector_alignment(rng):
    R = matrix_from_axis_angle([0, 0, 1], np.pi / 2)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])
    for _ in range(20):
        a, b = rng.normal(size=(2, 3))
        a /= np.linalg.norm(a)
        b /= np.linalg.norm(b)
        R = rotation_between_vectors(a, b)
        assert np.allclose(R @ a, b)
        assert np.allclose(R.T @ R, np.eye(3))
    for a in np.eye(3):
        R = rotation_between_vectors(a, -a)  # antiparallel: a half turn
        assert np.allclose(R @ a, -a)
        assert np.linalg.det(R) == pytest.approx(1)


def test_check_quaternion_refuses_bad_input():
    with pytest.raises(ValueError, match="4 components"):
        check_quaternion([1, 0, 0])
    with pytest.raises(ValueError, match="non-finite"):
        check_quaternion([np.nan, 0, 0, 1])
    with pytest.raises(ValueError, match="zero norm"):
        check_quaternion([0, 0, 0, 0])
    assert np.allclose(check_quaternion([2, 0, 0, 0]), [1, 0, 0, 0])


def test_slerp_halves_the_angle_and_takes_the_short_way():
    from pivotplan.geometry.rotations import quaternion_angle, quaternion_slerp

    a = np.array([1.0, 0.0, 0.0, 0.0])
    b = np.array([np.cos(0.6), 0.0, np.sin(0.6), 0.0])  # 1.2 rad about y
    q = quaternion_slerp(a, b, np.array([0.0, 0.25, 0.5, 1.0]))
    assert np.allclose(quaternion_angle(q, a), [0.0, 0.3, 0.6, 1.2])
    # -b is the same rotation: the path must not go the long way round.
    assert np.isclose(quaternion_angle(quaternion_slerp(a, -b, 0.5), a), 0.6)


def test_one_quaternion_and_cross3_give_the_batch_results_bit_for_bit():
    # The fast paths for one rotation must not change a plan: the same bits as the
    # vectorised forms they stand in for.
    from pivotplan.geometry.rotations import cross3, matrix_from_quaternion

    rng = np.random.default_rng(3)
    for _ in range(2000):
        q = rng.normal(size=4) * rng.uniform(0.1, 10.0)
        assert np.array_equal(matrix_from_quaternion(q), matrix_from_quaternion(q[None])[0])
        a, b = rng.normal(size=(2, 3))
        assert np.array_equal(cross3(a, b), np.cross(a, b))


def test_the_planners_compiled_quaternions_are_quaternion_from_matrix_bit_for_bit():
    from pivotplan.geometry.rotations import matrix_from_quaternion, quaternion_from_matrix
    from pivotplan.planning._positions import quaternions_from_matrices

    rng = np.random.default_rng(5)
    q = np.concatenate([rng.normal(size=(5000, 4)), np.eye(4), rng.normal(size=(500, 4)) * [1e-9, 1, 1, 1]])
    R = np.ascontiguousarray(matrix_from_quaternion(q))  # every branch of Shepperd's method
    assert np.array_equal(quaternions_from_matrices(R), quaternion_from_matrix(R))
