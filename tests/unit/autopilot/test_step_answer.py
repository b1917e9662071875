"""`HilCodec.pack_step_answer` (the HIL client's answer, framed in one reused buffer) gives the bytes of
`pack_joint_torque` + `pack_actuator_controls`: payload truncation of zero tails, negative zero, NaN, the sequence
counter across its wrap."""

from __future__ import annotations

import math

import numpy as np

from mav_bridge.hil import ActuatorControls, HilCodec, JointTorqueCommand


def test_the_packed_answer_is_the_codecs_bytes():
    reference, codec = HilCodec(src_system=3, src_component=1), HilCodec(src_system=3, src_component=1)
    rng = np.random.default_rng(2)
    special = (0.0, -0.0, math.nan, math.inf, 1e-45, -1.0, 1.0, math.pi)
    for k in range(600):  # > 256 answers: the sequence number wraps
        motor, bevel, torque = rng.uniform(-1.0, 1.0, 6), rng.uniform(-math.pi, math.pi, 6), rng.normal(0.0, 5.0, 6)
        if k % 4 == 0:
            motor[:], bevel[:], torque[:] = 0.0, 0.0, 0.0  # zero tails: truncated payloads
        for values in (motor, bevel, torque):
            values[rng.integers(6)] = special[k % len(special)]
        time_usec = 8000 * k
        one_by_one = (reference.pack_joint_torque(JointTorqueCommand(time_usec, torque, True))
                      + reference.pack_actuator_controls(ActuatorControls(time_usec, motor, bevel, True)))
        assert codec.pack_step_answer(time_usec, motor, bevel, torque) == one_by_one
    assert codec.mav.seq == reference.mav.seq == 600 * 2 % 256
