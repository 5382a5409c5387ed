"""The wire contract as the host uses it: channels, integer units, the parameter table. One
description (firmware/dialect/scout.xml + contract.toml, read by scout_codegen.contract) gives
these and the firmware's generated C; the enums' values come with the dialect module
(link/dialect.py), generated from the same scout.xml."""
from __future__ import annotations

from typing import NamedTuple

from scout_codegen.contract import Contract, Param, contract

CONTRACT: Contract = contract()
CHANNELS: tuple = CONTRACT.channels                       # ("L1", ..., "R3"): joint order
Q_PER_RAD: int = CONTRACT.units["q_per_rad"]               # joint angles on the wire
Q_UNIT: float = 1.0 / Q_PER_RAD                            # rad per count
QD_UNIT: float = 1.0 / CONTRACT.units["qd_per_rad_s"]      # rad/s per count
U_UNIT: float = 1.0 / CONTRACT.units["u_per_nm"]           # N m per count
FF_COUNTS: int = CONTRACT.units["ff_full_scale"]           # SCOUT_TRAJ_ITEM.ff full scale
Q_ABS_MAX: float = 32767 * Q_UNIT                          # an int16 angle's reach



class SoftLimit(NamedTuple):
    """One channel's soft limits as the firmware holds them: its parameters {channel}_Q_MIN and
    {channel}_Q_MAX [rad], None where the parameters read so far lack one."""
    channel: str
    lo: float | None
    hi: float | None

    @property
    def lo_name(self) -> str:
        return f"{self.channel}_Q_MIN"

    @property
    def hi_name(self) -> str:
        return f"{self.channel}_Q_MAX"

    @property
    def known(self) -> bool:
        return self.lo is not None and self.hi is not None


def firmware_soft_limits(prm: dict | None) -> list[SoftLimit]:
    """Per channel, in CHANNELS order, the firmware's soft limits read from its parameters (a
    name -> value dict, as params.get_all gives; None or {} when not read). Calibration may have
    moved them from the robot description's joint limits; what a caller falls back on where one
    is missing is its own choice."""
    prm = prm or {}
    return [SoftLimit(ch, prm.get(f"{ch}_Q_MIN"), prm.get(f"{ch}_Q_MAX")) for ch in CHANNELS]


__all__ = ["CONTRACT", "CHANNELS", "FF_COUNTS", "Param", "Q_ABS_MAX", "Q_PER_RAD", "Q_UNIT",
           "QD_UNIT", "SoftLimit", "U_UNIT", "firmware_soft_limits"]
