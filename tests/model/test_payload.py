"""Payload, the one form of "what the arms carry" from `scout-host run --load` to the plant:
the study's two cases (one arm alone with a point mass at its end effector; both arms holding
one object), the simulator's ways of giving point masses, and bad input."""
import pytest

from scout_model.payload import Payload


def test_a_lone_arm_carries_the_load_as_a_point_mass():
    p = Payload.for_arms(0.09, (True, False))
    assert not p.grasped and p.per_arm == (0.09, 0.0)
    assert p.masses([0, 1], 2) == [0.09, 0.0]
    assert p.masses([0], 2) == [0.09]             # only the left arm simulated


def test_two_arms_hold_one_object():
    p = Payload.for_arms(0.3, (True, True))
    assert p.grasped and p.held == 0.3
    assert p.masses([0, 1], 2) == [0.0, 0.0]     # nothing lumped into either arm's model
    assert "0.3 kg" in p.describe()


def test_no_load_is_no_payload_whatever_the_arms():
    for active in ((True, True), (True, False), (False, True)):
        p = Payload.for_arms(0.0, active)
        assert not p.grasped and p.masses([0, 1], 2) == [0.0, 0.0]


def test_one_number_is_every_simulated_arms():
    assert Payload.point_masses(0.2).masses([0, 1], 2) == [0.2, 0.2]
    assert Payload().masses([1], 2) == [0.0]


def test_bad_payloads_are_named():
    with pytest.raises(ValueError, match="-0.1"):
        Payload.point_masses(-0.1)
    with pytest.raises(ValueError, match="nan"):
        Payload.held_object(float("nan"))
    with pytest.raises(ValueError, match="either"):
        Payload(per_arm=(0.1,), held=0.2)
    with pytest.raises(ValueError, match="one payload per simulated arm"):
        Payload.point_masses(0.1, 0.2, 0.3).masses([0, 1], 2)
