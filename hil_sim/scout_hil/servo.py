"""Hobby-servo model: pulse -> target angle, deadband, a voltage-driven DC motor behind a gear.

Per joint (experiment.md, "Servo and sensor facts for the simulator"), at the output shaft:

- calibration: target = angle_at_min + (pulse - pulse_min_us) * rad_per_us (the servo's own
  map; `pulse_error_us` shifts it to model a servo that differs from the firmware's calibration);
- deadband: `deadband_us` is the total width; inside +-deadband_us/2 of pulse error the amplifier
  gives no drive; outside, the error counts from the band's edge, so the drive is continuous;
- amplifier: the motor voltage follows the error beyond the band and is clipped at the supply,
      u = V / V_supply = sign(e) min(1, k (|e| - band) / stall),
  with k = stall / (stall_error_us * |rad_per_us|): full supply at `stall_error_us` of error
  (no datasheet gives it: a description field). u is the PWM duty with its direction;
- motor (current in step with the voltage: no armature inductance, the spec gives none; this
  holds while L/R is far below the mechanical time constants J / (stall / w_nl), 8..35 ms for
  Scout's joints at line_traj's start with 0..0.09 kg):
      tau = (Kt / R)(V - Ke w) = stall u - (stall / w_nl) w    while the bridge conducts,
  Kt / R and Ke at the shaft from the stall torque and no-load speed in use, so the motor line
  [-stall - (stall/w_nl) w, stall - (stall/w_nl) w] is the |u| = 1 case and the motor's own
  damping is stall / w_nl at every speed the bridge conducts at;
- drive style, what the bridge does in the PWM off-time (description field `drive`):
  "brake" (locked-antiphase, or sign-magnitude with the off-time shorting the motor): the motor
  sees the average voltage u V_supply all the time, tau = stall u - (stall/w_nl) w, inside the
  deadband too (a shorted motor brakes);
  "coast" (the bridge opens in the off-time): the current collapses through the freewheel
  diodes at once (L/R is far below the PWM period: an analog servo powers its motor once per
  20 ms frame for a time proportional to the error), so the motor makes torque only during the
  on-time, tau = |u| (stall sign(u) - (stall/w_nl) w): the back-EMF damping scales with the
  duty and vanishes inside the deadband (the diodes would conduct again only with the back-EMF
  above the supply, beyond the no-load speed: not modelled);
- gear friction: the joint's friction (the arm model's b(qd), the study's Table VI), not here;
- no pulses (detached, or a reset in progress): the amplifier is off, the bridge open, tau = 0.

Default drive: the description's ("coast" for Scout's analog Hitec servos, scout3.toml says
why). drive="pd" is the P+D loop clipped to the motor line that experiment.md's reference model
used, tau = clip(k (e - band) - c qd) with c = PD_LOOP_DAMPING: the back-EMF acts only on the
clip there. It has no physical basis; the bench runs it to show its figures beside the motor's.

Which stall torque / no-load speed: `servo_set="study"` takes the study's actuator line
(`joint.actuator`: 0.55 / 0.96 / 0.96 N m, 5.85 / 3 / 3 rad/s); `servo_set="datasheet"` takes the
servo's datasheet figures at 4.8 V (`joint.servo.datasheet_*`). See experiment.md for why they differ.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scout_model.robot import SERVO_DRIVES, Servo

SERVO_SETS = ("study", "datasheet")     # whose stall torque / no-load speed (see above)
DRIVES = SERVO_DRIVES + ("pd",)
DRIVE_CODES = {"coast": 0, "brake": 1, "pd": 2}      # plant_rhs.c's plant_t.mode
PD_LOOP_DAMPING = 0.02      # N m s/rad: experiment.md's reference model (ASSUMED there), drive="pd"


@dataclass(frozen=True)
class ServoParams(Servo):
    """The description's servo (calibration, deadband, loop gain, drive style:
    scout_model.robot.Servo) with what the plant adds: the motor line in use, the loop scaled
    for a sensitivity study, a calibration offset the firmware does not know, the pulse widths a
    servo accepts."""
    stall_torque: float = 0.0       # N m: the motor line in use ("study" or "datasheet")
    no_load_speed: float = 0.0      # rad/s
    loop_damping: float = 0.0       # N m s/rad, drive="pd" only
    pulse_error_us: float = 0.0     # plant-side calibration offset (the firmware does not know it)
    valid_pulse_us: tuple[float, float] = (400.0, 2700.0)  # shorter/longer pulses are ignored

    @property
    def stiffness(self) -> float:
        """N m/rad of the internal loop at standstill (outside the deadband, below the clip)."""
        return Servo.stiffness(self, self.stall_torque)

    @property
    def motor_damping(self) -> float:
        """N m s/rad: the motor's back-EMF damping at full duty, Kt Ke / R = stall / w_nl."""
        return self.stall_torque / self.no_load_speed

    def pulse_to_angle(self, pulse_us: float) -> float:
        return Servo.pulse_to_angle(self, pulse_us - self.pulse_error_us)

    def angle_to_pulse(self, angle: float) -> float:
        return Servo.angle_to_pulse(self, angle) + self.pulse_error_us

    @classmethod
    def from_joint(cls, joint, servo_set: str = "study", *, stiffness_scale: float = 1.0,
                   damping_scale: float = 1.0, drive: str | None = None,
                   **overrides) -> "ServoParams":
        """From a robot description joint (`joint.servo`, `joint.actuator`). drive: None keeps
        the description's. damping_scale scales the damping of the loop in use: the motor's
        stall / w_nl at the same stall torque (its no-load speed / scale) for "coast" and
        "brake", PD_LOOP_DAMPING for "pd"."""
        if servo_set not in SERVO_SETS:
            raise ValueError(f"servo_set must be one of {SERVO_SETS}, got {servo_set!r}")
        s = joint.servo
        if s is None:
            raise ValueError(f"joint {joint.name!r} has no servo description")
        drive = s.drive if drive is None else drive
        if drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {drive!r}")
        if servo_set == "study":
            stall, w_nl = joint.actuator.stall_torque, joint.actuator.no_load_speed
        else:
            stall, w_nl = s.datasheet_stall_torque, s.datasheet_no_load_speed
        if stiffness_scale <= 0 or damping_scale < 0 or (damping_scale == 0 and drive != "pd"):
            raise ValueError("stiffness_scale must be > 0 and damping_scale >= 0 (> 0 for a motor "
                             "drive: its no-load speed is w_nl / damping_scale)")
        kw = {f.name: getattr(s, f.name) for f in fields(Servo)}
        kw.update(stall_error_us=s.stall_error_us / stiffness_scale, drive=drive,
                  stall_torque=stall, no_load_speed=w_nl)
        if drive == "pd":
            kw["loop_damping"] = PD_LOOP_DAMPING * damping_scale
        else:
            kw["no_load_speed"] = w_nl / damping_scale
        kw.update(overrides)
        return cls(**kw)


class ServoBank:
    """The servos of one arm (or of every arm), vectorised over their channels.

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
        self._kr = self.k / self.stall                   # duty per rad beyond the band
        self.c = a("loop_damping")
        self.mode = np.array([DRIVE_CODES[p.drive] for p in self.params], dtype=float)
        self._brake = self.mode == DRIVE_CODES["brake"]
        self._pd = self.mode == DRIVE_CODES["pd"]
        self._any_pd = bool(self._pd.any())
        self._all_pd = bool(self._pd.all())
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
        """The torque the loop asks for before the supply / motor line clips it, N m: the stall
        torque times the voltage the amplifier would apply unclipped (motor drives; the back-EMF
        comes on top), or the P+D torque (drive "pd")."""
        return self._demand(self.target, self.driving, q, qd)

    def _demand(self, target, on, q, qd):
        e = target - q
        mag = np.abs(e) - self.band
        d = np.where(on & (mag > 0.0), np.copysign(mag, e) * self.k, 0.0)
        if self._any_pd:
            d -= np.where(self._pd & on & (mag > 0.0), self.c * qd, 0.0)
        return d

    def duty(self, q) -> np.ndarray:
        """The amplifier's output u = V / V_supply in [-1, 1] (0 inside the band or limp)."""
        e = self.target - q
        mag = np.abs(e) - self.band
        on = self.driving & (mag > 0.0)
        return np.where(on, np.copysign(np.minimum(self._kr * mag, 1.0), e), 0.0)

    def limits(self, qd) -> tuple[np.ndarray, np.ndarray]:
        """The stall-torque / no-load-speed line at shaft speed qd (|u| = 1)."""
        s = self.slope * qd
        return -self.stall - s, self.stall - s

    def torque(self, q, qd) -> np.ndarray:
        """Shaft torque at (q, qd) (the plant's numpy reference calls this at every RK4 stage;
        plant_rhs.c's servo_torque is the same equations for the compiled plant)."""
        e = self.target - q
        mag = np.abs(e)
        mag -= self.band
        on = mag > 0.0
        on &= self.driving
        if self._all_pd:
            return self._torque_pd(e, mag, on, qd)
        u = np.minimum(self._kr * mag, 1.0)
        u *= on                                  # |u|, the duty
        # share of the time the motor's terminals are closed: the duty (coast), all the time
        # while pulsed (brake)
        closed = np.where(self._brake, self.driving, u)
        tau = np.copysign(u, e)
        tau *= self.stall
        tau -= closed * self.slope * qd
        if self._any_pd:
            tau = np.where(self._pd, self._torque_pd(e, mag, on, qd), tau)
        return tau

    def _torque_pd(self, e, mag, on, qd):
        tau = np.copysign(mag, e)
        tau *= self.k
        tau -= self.c * qd
        tau *= on
        s = self.slope * qd
        return np.clip(tau, self._neg_stall - s, self.stall - s, out=tau)

    def saturated(self, q, qd) -> np.ndarray:
        """Per servo: on its motor line (amplifier at the supply, or the P+D demand beyond the
        line): the servo is stalled or slewing."""
        return self.driving & self._on_line(self.demand(q, qd), qd)

    def _on_line(self, d, qd):
        motor = np.abs(d) >= self.stall
        if not self._any_pd:
            return motor
        s = self.slope * qd
        return np.where(self._pd, (d <= -self.stall - s) | (d >= self.stall - s), motor)

    def saturated_many(self, pulse_us, attached, q, qd) -> np.ndarray:
        """saturated() over recorded rows (ticks x servos): the pulse held by each servo, its
        attached flag, and the shaft's angle and speed at that tick."""
        pulse_us, q, qd = (np.asarray(a, dtype=float) for a in (pulse_us, q, qd))
        ok = np.asarray(attached, dtype=bool) & (pulse_us >= self._vlo) & (pulse_us <= self._vhi)
        target = self._a0 + (pulse_us - self._p0) * self.rpu
        return ok & self._on_line(self._demand(target, ok, q, qd), qd)
