"""Thruster messages (standard types only, readable by any ROS 2 tool).

- ``thrusters/command`` (sensor_msgs/JointState, stamped with the force it answers, published
  by the allocator): one joint per thruster, ``name`` = the lab's thruster names (NAMES),
  ``position`` = commanded azimuth (rad, body frame), ``effort`` = commanded open-water thrust
  (N, signed); ``velocity`` empty. The stamped, all-six-in-one form of the per-thruster
  ``thruster/<name>/command`` Wrenches: what a lockstep plant and the bags use.
- ``state/thrusters`` (sensor_msgs/JointState, published by a plant): ``position`` = azimuth
  (rad), ``velocity`` = propeller shaft speed (rad/s, 2 pi n), ``effort`` = effective thrust
  (N).
"""
from __future__ import annotations

import math
from array import array

from sensor_msgs.msg import JointState

from .config import NAMES


def command_msg(alpha_rad, thrust_n, stamp, into: JointState | None = None) -> JointState:
    """The ``thrusters/command`` message; ``into``, one made here before, is refilled (stamp
    and values; its frame and joint names stay): the allocator node builds it once."""
    if into is None:
        m = JointState()
        m.header.frame_id = "base_link_frd"
        m.name = list(NAMES)
    else:
        m = into
    m.header.stamp = stamp
    m.position = array("d", alpha_rad)
    m.effort = array("d", thrust_n)
    return m


def command_from_msg(m: JointState) -> tuple[list, list]:
    """(thrust_n, alpha_rad) in thruster order from a ``thrusters/command`` message; refuses a
    message without the six thrusters or with non-finite values (ValueError, one line)."""
    idx = {n: i for i, n in enumerate(m.name)}
    missing = [n for n in NAMES if n not in idx]
    if missing or len(m.position) != len(m.name) or len(m.effort) != len(m.name):
        raise ValueError(f"thrusters/command needs position and effort for {', '.join(NAMES)}; "
                         f"missing {', '.join(missing) or 'values'}")
    thrust = [float(m.effort[idx[n]]) for n in NAMES]
    alpha = [float(m.position[idx[n]]) for n in NAMES]
    if not all(math.isfinite(x) for x in thrust + alpha):
        raise ValueError("thrusters/command with non-finite values refused")
    return thrust, alpha


def state_msg(alpha_rad, n_rps, thrust_n, stamp) -> JointState:
    m = JointState()
    m.header.stamp = stamp
    m.header.frame_id = "base_link_frd"
    m.name = list(NAMES)
    m.position = [float(a) for a in alpha_rad]
    m.velocity = [2.0 * math.pi * float(n) for n in n_rps]
    m.effort = [float(t) for t in thrust_n]
    return m
