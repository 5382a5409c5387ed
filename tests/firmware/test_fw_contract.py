"""The firmware's parameter table, as the compiled logic serves it over MAVLink, is the wire
contract's (firmware/dialect/contract.toml) with the robot description's calibration as the
per-channel defaults. References: the TOML read here with tomllib, and the robot description's
own fields (not the generator's mapping)."""
import math
import tomllib
from pathlib import Path

import pytest

from scout_model.model import load_robot

TOML = Path(__file__).resolve().parents[2] / "firmware" / "dialect" / "contract.toml"


def robot_defaults(j):
    """Per-channel field -> this joint's default, written out from the description."""
    return {"PULSE_MIN": j.servo.pulse_min_us, "PULSE_MAX": j.servo.pulse_max_us,
            "ANG_MIN": j.servo.angle_at_min, "ANG_MAX": j.servo.angle_at_max,
            "POT_GAIN": j.pot.gain, "POT_OFFS": j.pot.offset, "Q_MIN": j.limits[0],
            "Q_MAX": j.limits[1], "U_LIMIT": j.actuator.stall_torque,
            "K_SERVO": j.servo.stiffness(j.actuator.stall_torque)}


def test_param_list_is_the_contracts(fw):
    d = tomllib.loads(TOML.read_text())
    robot = load_robot("scout3")
    expect = [(p["name"], float(p["default"])) for p in d["param"]]
    for ch in d["channels"]["names"]:
        j = robot.joints[d["channels"]["names"].index(ch) % robot.n]
        expect += [(f"{ch}_{f['field']}", robot_defaults(j)[f["field"]]) for f in d["channel_param"]]
    fw.send(fw.m.MAVLink_param_request_list_message(1, 1))
    fw.step(400)
    got = sorted(fw.take("PARAM_VALUE"), key=lambda v: v.param_index)
    assert [v.param_id for v in got] == [n for n, _ in expect]
    assert all(v.param_count == len(expect) for v in got)
    for v, (name, value) in zip(got, expect):
        assert v.param_value == pytest.approx(value, rel=1e-6, abs=1e-7), name


def test_general_ranges_are_the_contracts(fw):
    """Each general parameter takes its max and refuses just above it (and the int ones a
    fraction); the value in force is read back each time."""
    for p in tomllib.loads(TOML.read_text())["param"]:
        name = p["name"].encode()
        if p["name"] == "SYSID_THISMAV":
            continue                     # takes effect at once: the replies change system id
        above = p["max"] + max(1.0, abs(p["max"]) * 1e-3)
        fw.send(fw.m.MAVLink_param_set_message(1, 1, name, float(p["max"]), 9))
        assert fw.take("PARAM_VALUE")[-1].param_value == pytest.approx(p["max"]), p["name"]
        fw.send(fw.m.MAVLink_param_set_message(1, 1, name, above, 9))
        assert fw.take("PARAM_VALUE")[-1].param_value == pytest.approx(p["max"]), p["name"]
        if p["type"] == "int" and p["max"] > p["min"]:
            half = p["max"] - 0.5
            fw.send(fw.m.MAVLink_param_set_message(1, 1, name, half, 9))
            assert fw.take("PARAM_VALUE")[-1].param_value == pytest.approx(p["max"]), p["name"]
        fw.send(fw.m.MAVLink_param_set_message(1, 1, name, float(p["default"]), 9))
        assert math.isclose(fw.take("PARAM_VALUE")[-1].param_value, p["default"], rel_tol=1e-6)
