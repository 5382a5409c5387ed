"""The firmware's soft limits as the host reads them from its parameters
(link.contract.firmware_soft_limits, used by the run's check, the stream's point check and the
jog) and the run's check against them (runner.check_firmware_limits), without a robot."""
import types

import numpy as np
import pytest

from scout_host.errors import UserError
from scout_host.link.contract import CHANNELS, firmware_soft_limits
from scout_host.runner import check_firmware_limits


def test_limits_come_per_channel_with_none_where_not_read():
    lims = firmware_soft_limits({"L1_Q_MIN": -1.0, "L1_Q_MAX": 1.0, "R3_Q_MAX": 2.0})
    assert [lim.channel for lim in lims] == list(CHANNELS)
    assert (lims[0].lo, lims[0].hi, lims[0].known) == (-1.0, 1.0, True)
    assert (lims[5].lo, lims[5].hi, lims[5].known) == (None, 2.0, False)
    assert (lims[5].lo_name, lims[5].hi_name) == ("R3_Q_MIN", "R3_Q_MAX")
    assert not any(lim.known for lim in firmware_soft_limits(None))


def test_the_run_check_names_waypoint_joint_and_limits():
    q = np.zeros((3, len(CHANNELS)), dtype=int)
    q[2, 2] = 25000                                   # L3 at 2.5 rad
    enc = types.SimpleNamespace(q=q, t_ms=np.array([0, 100, 200]))
    with pytest.raises(UserError, match=r"the trajectory: waypoint 2 \(t = 0\.200 s\): joint L3 = "
                                        r"2\.5000 rad is outside the firmware's soft limits "
                                        r"L3_Q_MIN = 0, L3_Q_MAX = 2 rad$"):
        check_firmware_limits(enc, {"L3_Q_MIN": 0.0, "L3_Q_MAX": 2.0}, "the trajectory")
    check_firmware_limits(enc, {"L3_Q_MAX": 2.0}, "the trajectory")  # half a pair: not checked
