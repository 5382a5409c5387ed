"""Firmware-in-the-loop: the bridge (simulated Mega) and the plant advanced together, tick by tick.

Channel map (must agree with the firmware's pin header): servo i and ADC channel i belong to
arm i // 3, joint i % 3, arms in the description's order (left, right). Per tick of `tick_us`:
the pots' millivolts go to the bridge, the bridge runs the firmware for the tick and reports
the latest pulse per servo, the servos take those pulses, the plant integrates over the tick.
With `pipeline=True` the plant integrates tick k while the bridge simulates it (both cores
busy); the servos then see each pulse one tick later. Either way a run is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bridge import Bridge, TickReply
from .plant import ArmPlant, Plant
from .pot import PotBank, PotParams
from .servo import ServoBank, ServoParams


@dataclass
class Record:
    """Per-tick arrays of a run (rows appended by HilSim.step when recording)."""
    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    qd: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    pulse_us: list = field(default_factory=list)
    attached: list = field(default_factory=list)
    adc_mv: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


def _default_q0(robot, arm) -> np.ndarray:
    if getattr(arm, "initial_q", None):
        return np.asarray(arm.initial_q, dtype=float)
    return np.array([0.5 * (j.limits[0] + j.limits[1]) for j in robot.joints])


class HilSim:
    """The firmware ELF on the simulated Mega, closed through the servo, pot and arm models.

    robot: a scout_codegen Robot (default `load_robot("scout3")`); payload: kg at each arm's
    end effector; numbers: "study" or "datasheet" servo line; q0: start pose per arm;
    stiffness_scale / damping_scale: every servo's loop stiffness and damping scaled (the
    sensitivity study); pot_errors / servo_overrides: {(arm, joint): {field: value}} for
    PotParams (gain_error, offset_error_v) and ServoParams (e.g. pulse_error_us); coupling:
    see plant.py (the two-arm grasp); the remaining keywords go to Bridge (uart, pace, ...).
    """

    def __init__(self, elf, robot=None, *, payload=(0.0, 0.0), q0=None, tick_us: int = 1000,
                 substeps: int = 1, seed: int = 0, numbers: str = "study",
                 stiffness_scale: float = 1.0, damping_scale: float = 1.0,
                 pot_errors=None, servo_overrides=None, pipeline: bool = False,
                 model_eval: str = "step", coupling=None, record: bool = True, **bridge_kw):
        if robot is None:
            from scout_codegen import load_robot
            robot = load_robot("scout3")
        self.robot = robot
        arms_desc = list(robot.arms)
        if len(payload) != len(arms_desc):
            raise ValueError(f"one payload per arm ({len(arms_desc)})")
        arms, params, pots = [], [], []
        for ai, arm in enumerate(arms_desc):
            for ji, joint in enumerate(robot.joints):
                over = (servo_overrides or {}).get((ai, ji), {})
                params.append(ServoParams.from_joint(joint, numbers, stiffness_scale=stiffness_scale,
                                                     damping_scale=damping_scale, **over))
                pots.append(PotParams.from_joint(joint, **(pot_errors or {}).get((ai, ji), {})))
            start = _default_q0(robot, arm) if q0 is None else np.asarray(q0[ai], dtype=float)
            arms.append(ArmPlant(arm.name, robot.with_payload(payload[ai]), start, arm.base))
        self.plant = Plant(arms, ServoBank(params), PotBank(pots, seed=seed), model_eval=model_eval,
                           coupling=coupling)
        self.n_servo = self.plant.N
        if tick_us <= 0 or substeps < 1:
            raise ValueError("tick_us > 0 and substeps >= 1")
        self.bridge = Bridge(elf, **bridge_kw)
        self.cycles = int(round(tick_us * self.bridge.f_cpu / 1e6))
        self.dt = self.cycles / self.bridge.f_cpu
        self.substeps = substeps
        self.pipeline = pipeline
        self.record = Record() if record else None
        self.k = 0
        self.last: TickReply | None = None
        if pipeline:
            self.bridge.send_tick(self.plant.adc_mv(), self.cycles)

    @property
    def t(self) -> float:
        return self.k * self.dt

    def _apply(self, r: TickReply) -> None:
        us = 1e6 / self.bridge.f_cpu
        sv = r.servos[:self.n_servo]
        pulse = np.array([s.width_cycles * us for s in sv])
        attached = np.array([s.flags & 1 for s in sv], dtype=bool)
        self.plant.command(pulse, attached)
        if self.record is not None:
            rec = self.record
            q, qd = self.plant.q, self.plant.qd
            rec.t.append(self.t)
            rec.q.append(q)
            rec.qd.append(qd)
            rec.tau.append(self.plant.servos.torque(q, qd))
            rec.pulse_us.append(pulse)
            rec.attached.append(attached)

    def step(self, uart_in: bytes = b"", reset_at: int | None = None) -> TickReply:
        """One tick. With pipelining, uart_in and reset_at go into the next tick sent."""
        if self.pipeline:
            self.plant.step(self.dt, self.substeps)
            r = self.bridge.recv_reply()
            self.k += 1
            self._apply(r)
            adc = self.plant.adc_mv()
            self.bridge.send_tick(adc, self.cycles, uart_in, reset_at)
        else:
            adc = self.plant.adc_mv()
            r = self.bridge.tick(adc, self.cycles, uart_in, reset_at)
            self._apply(r)
            self.plant.step(self.dt, self.substeps)
            self.k += 1
        if self.record is not None:
            self.record.adc_mv.append(adc)
        self.last = r
        return r

    def run(self, seconds: float, on_tick=None) -> None:
        """Advance `seconds`; on_tick(sim, reply) may return bytes for the UART (stream mode)."""
        n = int(round(seconds / self.dt))
        out = b""
        for _ in range(n):
            r = self.step(out)
            out = (on_tick(self, r) or b"") if on_tick else b""

    def close(self) -> str:
        return self.bridge.close()

    def __enter__(self) -> "HilSim":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
