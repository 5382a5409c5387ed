"""The feed-forward capacity used to test readings of the planar circle (planar_alone.py): the
model's gravity torque at the stated start pose equals a hand sum over the description's links,
and the capacity at t = 0 is the hand calculation's (bound - own torque) / torque per kg."""
import math

import numpy as np
import pytest

from scout_model.multiarm import plan_arm
from scout_model.trajectory import load_trajectory
from scout_host.studies.planar_alone import by_hand_t0, capacity


def test_hand_torques_at_the_start_pose_equal_the_model(planar):
    q = np.array(planar.arms[0].initial_q)
    hand = by_hand_t0(planar, q, 0.0)
    assert hand["gravity_Nm"] == pytest.approx(planar.g(q)[0], rel=1e-9)
    assert hand["per_kg_Nm"] == pytest.approx(planar.with_payload(1.0).g(q)[0] - planar.g(q)[0], rel=1e-9)
    assert hand["bound_Nm"] == pytest.approx(100.0)


def test_capacity_of_the_left_arm_binds_joint_1_at_t0_as_the_hand_calculation(planar):
    tr = load_trajectory("planar_circle")
    c = capacity(planar, tr, 0, samples=301)
    pl = plan_arm(planar, tr, np.array([0.0]), planar.arms[0].base, planar.arms[0].initial_q, "planar", 0.0)
    hand = by_hand_t0(planar, planar.arms[0].initial_q, float(pl.qd[0, 0]))
    assert c["joint"] == 1 and c["t"] == 0.0
    # the desired motion's own dynamics at t = 0 are small (0.5 m/s, centripetal 0.5 m/s^2)
    assert c["kg"] == pytest.approx((hand["bound_Nm"] - hand["gravity_Nm"]) / hand["per_kg_Nm"], rel=0.02)
    assert capacity(planar, tr, 0, samples=301, payload_count=2.0)["kg"] == pytest.approx(c["kg"] / 2)
    # without the velocity term the bound at t = 0 is the stall torque: more capacity
    assert capacity(planar, tr, 0, samples=301, bound="stall")["kg"] > c["kg"]
    with pytest.raises(ValueError, match="unknown bound"):
        capacity(planar, tr, 0, samples=3, bound="x")
    assert math.isfinite(c["h0"])
