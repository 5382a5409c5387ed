"""Hobby-servo model: pulse -> target angle, deadband, P+D internal loop clipped by the motor line.

Per joint (experiment.md, "Servo and sensor facts for the simulator"):

- calibration: target = angle_at_min + (pulse - pulse_min_us) * rad_per_us (the servo's own
  map; `pulse_error_us` shifts it to model a servo that differs from the firmware's calibration);
- deadband: `deadband_us` is the total width; inside +-deadband_us/2 of pulse error the drive is
  off (no torque); outside, the error counts from the band's edge, so torque is continuous;
- loop: tau = k (e - band) - damping qd, with k = stall / (stall_error_us * |rad_per_us|), i.e.
  the stall torque at `stall_error_us` of pulse error (no datasheet gives it: a description field);
- motor line: tau clipped to [-stall - (stall/w_nl) qd, stall - (stall/w_nl) qd];
- no pulses (detached, or a reset in progress): the servo is limp, tau = 0.

Which stall torque / no-load speed: `numbers="study"` takes the study's actuator line
(`joint.actuator`: 0.55 / 0.96 / 0.96 N m, 5.85 / 3 / 3 rad/s); `numbers="datasheet"` takes the
servo's datasheet figures at 4.8 V (`joint.servo.datasheet_*`). See experiment.md for why they differ.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scout_codegen.robot import Servo

NUMBERS = ("study", "datasheet")


@dataclass(frozen=True)
class ServoParams(Servo):
    """The description's servo (calibration, deadband, loop: scout_codegen.robot.Servo) with
    what the plant adds: the motor line in use, the loop scaled for a sensitivity study, a
    calibration offset the firmware does not know, the pulse widths a servo accepts."""
    stall_torque: float = 0.0       # N m: the motor line in use ("study" or "datasheet")
    no_load_speed: float = 0.0      # rad/s
    pulse_error_us: float = 0.0     # plant-side calibration offset (the firmware does not know it)
    valid_pulse_us: tuple[float, float] = (400.0, 2700.0)  # shorter/longer pulses are ignored

    @property
    def stiffness(self) -> float:
        """N m/rad of the internal loop (outside the deadband), at the line in use."""
        return Servo.stiffness(self, self.stall_torque)

    def pulse_to_angle(self, pulse_us: float) -> float:
        return Servo.pulse_to_angle(self, pulse_us - self.pulse_error_us)

    def angle_to_pulse(self, angle: float) -> float:
        return Servo.angle_to_pulse(self, angle) + self.pulse_error_us

    @classmethod
    def from_joint(cls, joint, numbers: str = "study", *, stiffness_scale: float = 1.0,
                   damping_scale: float = 1.0, **overrides) -> "ServoParams":
        """From a robot description joint (`joint.servo`, `joint.actuator`)."""
        if numbers not in NUMBERS:
            raise ValueError(f"numbers must be one of {NUMBERS}, got {numbers!r}")
        s = joint.servo
        if s is None:
            raise ValueError(f"joint {joint.name!r} has no servo description")
        if numbers == "study":
            stall, w_nl = joint.actuator.stall_torque, joint.actuator.no_load_speed
        else:
            stall, w_nl = s.datasheet_stall_torque, s.datasheet_no_load_speed
        if stiffness_scale <= 0 or damping_scale < 0:
            raise ValueError("stiffness_scale must be > 0 and damping_scale >= 0")
        kw = {f.name: getattr(s, f.name) for f in fields(Servo)}
        kw.update(stall_error_us=s.stall_error_us / stiffness_scale,
                  damping=s.damping * damping_scale, stall_torque=stall, no_load_speed=w_nl)
        kw.update(overrides)
        return cls(**kw)


class ServoBank:
    """The servos of one arm, vectorised over its joints.

    `command(pulse_us, attached)` takes the latest measured pulse per servo; `torque(q, qd)`
    is the shaft torque the servos apply at that state.
    """

    def __init__(self, params: list[ServoParams]):
        self.params = list(params)
        n = len(self.params)
        self.n = n
        a = lambda name: np.array([getattr(p, name) for p in self.params], dtype=float)
        self.rpu = a("rad_per_us")
        self.stall = a("stall_torque")
        self._neg_stall = -self.stall
        self.slope = self.stall / a("no_load_speed")
        self.k = a("stiffness")
        self.c = a("damping")
        self.band = 0.5 * a("deadband_us") * np.abs(self.rpu)
        self.rotor_inertia = a("rotor_inertia")
        self._a0 = a("angle_at_min")
        self._p0 = a("pulse_min_us") + a("pulse_error_us")
        self._valid = np.array([p.valid_pulse_us for p in self.params], dtype=float)
        self._vlo, self._vhi = self._valid[:, 0].copy(), self._valid[:, 1].copy()
        self.pulse_us = np.full(n, np.nan)     # last accepted pulse per servo
        self.target = np.zeros(n)
        self.driving = np.zeros(n, dtype=bool)  # attached and holding a valid pulse
        self.ever_driven = np.zeros(n, dtype=bool)

    def command(self, pulse_us, attached) -> None:
        pulse_us = np.asarray(pulse_us, dtype=float)
        attached = np.asarray(attached, dtype=bool)
        ok = attached & (pulse_us >= self._vlo)
        ok &= pulse_us <= self._vhi
        self.pulse_us = np.where(ok, pulse_us, self.pulse_us)
        self.target = np.where(ok, self._a0 + (pulse_us - self._p0) * self.rpu, self.target)
        self.driving = attached & ~np.isnan(self.pulse_us)
        self.ever_driven |= self.driving

    def demand(self, q, qd) -> np.ndarray:
        """The loop's torque before the motor line (deadband and P+D), N m."""
        e = self.target - q
        mag = np.abs(e)
        mag -= self.band
        tau = np.copysign(mag, e)
        tau *= self.k
        tau -= self.c * qd
        tau[~(self.driving & (mag > 0.0))] = 0.0
        return tau

    def limits(self, qd) -> tuple[np.ndarray, np.ndarray]:
        """The stall-torque / no-load-speed line at shaft speed qd."""
        s = self.slope * qd
        return -self.stall - s, self.stall - s

    def torque(self, q, qd) -> np.ndarray:
        """Shaft torque at (q, qd): demand() clipped to the motor line (the plant calls this
        at every RK4 stage, so it is written for few numpy calls)."""
        e = self.target - q
        mag = np.abs(e)
        mag -= self.band
        on = mag > 0.0
        on &= self.driving
        tau = np.copysign(mag, e)
        tau *= self.k
        tau -= self.c * qd
        tau *= on
        s = self.slope * qd
        return np.clip(tau, self._neg_stall - s, self.stall - s, out=tau)

    def saturated(self, q, qd) -> np.ndarray:
        """Per servo: the demand is beyond the motor line (the servo is stalled or slewing)."""
        lo, hi = self.limits(qd)
        d = self.demand(q, qd)
        return self.driving & ((d <= lo) | (d >= hi))

    def saturated_many(self, pulse_us, attached, q, qd) -> np.ndarray:
        """saturated() over recorded rows (ticks x servos): the pulse held by each servo, its
        attached flag, and the shaft's angle and speed at that tick."""
        pulse_us, q, qd = (np.asarray(a, dtype=float) for a in (pulse_us, q, qd))
        ok = np.asarray(attached, dtype=bool) & (pulse_us >= self._vlo) & (pulse_us <= self._vhi)
        target = self._a0 + (pulse_us - self._p0) * self.rpu
        e = target - q
        mag = np.abs(e) - self.band
        d = np.where(ok & (mag > 0), np.copysign(mag, e) * self.k - self.c * qd, 0.0)
        s = self.slope * qd
        return ok & ((d <= -self.stall - s) | (d >= self.stall - s))

