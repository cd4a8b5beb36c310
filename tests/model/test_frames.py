"""csad_model.frames: R(psi) between base_link_frd and map_ned (eq. 2.3), the pose error z1 of
eq. (2.35), and heading <-> quaternion."""
import math

import numpy as np
import pytest

from csad_model import rot, ssa
from csad_model.frames import (body_to_ned, ned_to_body, pose_error_body, quat_to_yaw,
                               yaw_to_quat)

pytestmark = pytest.mark.core

RNG = np.random.default_rng(4)
CASES = RNG.uniform(-1, 1, (300, 3)) * (4 * math.pi, 2.0, 2.0)


def test_body_to_ned_is_the_rotation_matrix_of_eq_2_3():
    for psi, u, v in CASES:
        assert np.allclose(body_to_ned(psi, u, v), (rot(psi) @ (u, v, 0.0))[:2], atol=1e-15)


def test_ned_to_body_is_the_transpose_and_undoes_body_to_ned():
    for psi, x, y in CASES:
        assert np.allclose(ned_to_body(psi, x, y), (rot(psi).T @ (x, y, 0.0))[:2], atol=1e-15)
        assert np.allclose(ned_to_body(psi, *body_to_ned(psi, x, y)), (x, y), atol=1e-14)


def test_heading_ninety_degrees_by_hand():
    """psi = 90 deg (facing East): forward (body x) is East (NED y), starboard is South."""
    assert np.allclose(body_to_ned(math.pi / 2, 1.0, 0.0), (0.0, 1.0), atol=1e-15)
    assert np.allclose(body_to_ned(math.pi / 2, 0.0, 1.0), (-1.0, 0.0), atol=1e-15)


def test_pose_error_is_z1_of_eq_2_35_with_the_heading_wrapped():
    for (psi, x, y), (psi_r, x_r, y_r) in zip(CASES, CASES[::-1]):
        want = rot(psi).T @ (x - x_r, y - y_r, 0.0)
        got = pose_error_body((x, y, psi), (x_r, y_r, psi_r))
        assert np.allclose(got[:2], want[:2], atol=1e-14)
        assert got[2] == ssa(psi - psi_r) and -math.pi <= got[2] < math.pi
    # across +-pi: 3.1 rad against -3.1 rad is 0.083 rad the short way, not 6.2
    assert pose_error_body((0, 0, 3.1), (0, 0, -3.1))[2] == pytest.approx(6.2 - 2 * math.pi)


def test_quaternion_is_a_rotation_about_z_and_reads_back():
    for psi in CASES[:, 0]:
        qx, qy, qz, qw = yaw_to_quat(psi)
        assert qx == qy == 0.0 and qz * qz + qw * qw == pytest.approx(1.0)
        assert ssa(quat_to_yaw(qx, qy, qz, qw) - psi) == pytest.approx(0.0, abs=1e-12)
