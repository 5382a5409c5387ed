"""Firmware-in-the-loop: the bridge (simulated Mega) and the plant advanced together, tick by tick.

Channel map (the firmware's pin header, firmware/src/board.h): servo i and ADC channel i belong
to arm i // 3, joint i % 3, arms in the description's order (left, right). Per tick of `tick_us`:
the pots' millivolts go to the bridge, the bridge runs the firmware for the tick and reports the
latest complete pulse per servo, the servos take those pulses, the plant integrates over the tick.

With `pipeline=True` (default) the plant integrates tick k while the bridge simulates it (both
cores busy); a pulse measured in tick k then drives the servo from tick k+1 on (a servo acts on
a pulse only once the pulse has ended, so this is the causal order). `pipeline=False` runs them
one after the other and applies tick k's pulses already during tick k. Either way a run is a
pure function of its inputs (deterministic).

Arms not simulated (`arms=("left",)`) keep their pots at their start pose; their servo pulses
are still measured (TickReply) but drive nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scout_model.payload import NONE, Payload

from .bridge import Bridge
from .protocol import (MAX_PAYLOAD, NO_RESET, RESET_KINDS, RUN_RECORD, RUN_UNTIL_FRAME,
                       TICK_REPLY_FIXED, TickReply, parse_tick_reply)
from .grasp import GraspedObject
from .plant import ArmPlant, Plant
from .pot import PotBank, PotParams
from .servo import ServoBank, ServoParams

F_US = 1e6 / 16e6


class Block(np.ndarray):
    """Rows of several ticks at once in a Record field (a RUN's), beside single rows."""


@dataclass
class Record:
    """Per-tick arrays of a run: a row per tick appended by HilSim.step, Blocks of rows by
    HilSim.run_ticks; read them with arrays()."""
    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    qd: list = field(default_factory=list)
    pulse_us: list = field(default_factory=list)
    attached: list = field(default_factory=list)
    adc_mv: list = field(default_factory=list)
    xo: list = field(default_factory=list)        # the coupling's state (the held object)

    def add_block(self, **rows) -> None:
        for k, v in rows.items():
            getattr(self, k).append(np.asarray(v).view(Block))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for k, v in self.__dict__.items():
            if not any(isinstance(x, Block) for x in v):
                out[k] = np.asarray(v)
                continue
            parts = [x.view(np.ndarray) if isinstance(x, Block) else np.asarray(x)[None]
                     for x in v]
            out[k] = np.concatenate(parts)
        return out


def _default_q0(robot, arm) -> np.ndarray:
    if getattr(arm, "initial_q", None):
        return np.asarray(arm.initial_q, dtype=float)
    return np.array([0.5 * (j.limits[0] + j.limits[1]) for j in robot.joints])


def _arm_indices(robot, arms) -> list[int]:
    names = [a.name for a in robot.arms]
    if arms is None:
        return list(range(len(names)))
    if isinstance(arms, str):
        arms = names if arms == "both" else [arms]
    out = []
    for a in arms:
        i = names.index(a) if isinstance(a, str) else int(a)
        if not 0 <= i < len(names):
            raise ValueError(f"no arm {a!r} (arms: {names})")
        out.append(i)
    if sorted(set(out)) != out:
        raise ValueError("arms must be distinct and in the description's order")
    return out


class HilSim:
    """The firmware ELF on the simulated Mega, closed through the servo, pot and arm models.

    robot: a scout_codegen Robot (default `load_robot("scout3")`); arms: which arms of the
    description are simulated (names, indices or "both"; default all); payload: a Payload,
    point masses at the simulated arms' end effectors (lumped into their models) or one object
    all simulated arms hold (the grasp model); servo_set: "study" or "datasheet" servo line; q0: start pose per arm of the description; stiffness_scale /
    damping_scale: every servo's loop stiffness and damping scaled (the sensitivity study, see
    ServoParams.from_joint); drive: every servo's amplifier drive style ("coast", "brake", or
    "pd"; default the description's);
    pot_errors / servo_overrides: {(arm, joint): {field: value}} for PotParams and ServoParams;
    flexible: the flexible-joint plant (needs a description with [flexible]); plant_kw: more
    Plant options (stops, k_stop, ...); the remaining keywords go to Bridge (uart, pace, ...).
    """

    def __init__(self, elf, robot=None, *, arms=None, payload: Payload = NONE, q0=None,
                 tick_us: int = 1000, substeps: int = 1, seed: int = 0, servo_set: str = "study",
                 stiffness_scale: float = 1.0, damping_scale: float = 1.0, drive=None, pot_errors=None,
                 servo_overrides=None, pipeline: bool = True, model_eval: str = "compiled",
                 flexible: bool = False, record: bool = True, plant_kw=None, **bridge_kw):
        if robot is None:
            from scout_model import load_robot
            robot = load_robot("scout3_flex" if flexible else "scout3")
        self.robot = robot
        desc = list(robot.arms)
        self.arm_idx = _arm_indices(robot, arms)
        n = robot.n
        self.n = n
        self.n_ch = len(desc) * n
        self.q0_all = np.concatenate([_default_q0(robot, a) if q0 is None else
                                      np.asarray(q0[i], dtype=float) for i, a in enumerate(desc)])
        if not isinstance(payload, Payload):
            raise TypeError(f"payload must be a scout_hil.Payload, not {type(payload).__name__}")
        self.payload = payload
        self.grasp = (GraspedObject(payload.held, gravity=robot.spec.gravity) if payload.grasped
                      else None)
        per_arm = payload.masses(self.arm_idx, len(desc))
        plant_arms, params, pots = [], [], []
        for k, ai in enumerate(self.arm_idx):
            arm = desc[ai]
            for ji, joint in enumerate(robot.joints):
                over = (servo_overrides or {}).get((ai, ji), {})
                params.append(ServoParams.from_joint(joint, servo_set, stiffness_scale=stiffness_scale,
                                                     damping_scale=damping_scale, drive=drive,
                                                     **over))
            plant_arms.append(ArmPlant(arm.name, robot.with_payload(per_arm[k]),
                                       self.q0_all[ai * n:(ai + 1) * n], arm.base))
        for ai in range(len(desc)):
            for ji, joint in enumerate(robot.joints):
                pots.append(PotParams.from_joint(joint, **(pot_errors or {}).get((ai, ji), {})))
        self.pots = PotBank(pots, seed=seed)
        self.plant = Plant(plant_arms, ServoBank(params), None, model_eval=model_eval,
                           coupling=self.grasp, flexible=flexible, **(plant_kw or {}))
        self._ch = np.concatenate([np.arange(ai * n, (ai + 1) * n) for ai in self.arm_idx])
        self._q_all = self.q0_all.copy()
        if tick_us <= 0 or substeps < 1:
            raise ValueError("tick_us > 0 and substeps >= 1")
        self.bridge = Bridge(elf, **bridge_kw)
        self.cycles = int(round(tick_us * self.bridge.f_cpu / 1e6))
        self.dt = self.cycles / self.bridge.f_cpu
        self._us = 1e6 / self.bridge.f_cpu
        self.substeps = substeps
        if self.grasp is not None:
            self.substeps = max(substeps, self.grasp.substeps(self.dt, len(self.arm_idx)))
        self.pipeline = pipeline
        self.record = Record() if record else None
        self.k = 0
        self.last: TickReply | None = None
        self.resets: list[tuple[int, int, int]] = []      # (cycle, kind, MCUSR) of every reset
        self.on_reply = None                              # callable(sim, reply) after each tick
        self._adc = self.adc_mv()
        self._last_key = None
        self._stream = self.bridge.uart_mode == "stream"
        self._resets: list[tuple[int, str]] = []
        self._pending: TickReply | None = None     # the in-flight tick's reply, read early
        self._plant_in_bridge = False
        if pipeline:
            self.bridge.send_tick(self._adc, self.cycles)

    @property
    def t(self) -> float:
        return self.k * self.dt

    def adc_mv(self) -> np.ndarray:
        """Millivolts of all pot channels (arms not simulated: their start pose)."""
        self._q_all[self._ch] = self.plant._x[:self.plant.N]
        return self.pots.millivolts(self._q_all)

    def _apply(self, r: TickReply) -> None:
        sv = r.servos
        key = [(sv[c][1], sv[c][3] & 1) for c in self._ch]
        if key != self._last_key:          # pulses change at most once per 20 ms frame
            self._last_key = key
            self._pulse = np.array([k[0] for k in key], dtype=float) * self._us
            self._attached = np.array([k[1] for k in key], dtype=bool)
            self.plant.command(self._pulse, self._attached)
        pulse, attached = self._pulse, self._attached
        if r.resets:
            self.resets.extend(r.resets)
        if self.record is not None:
            rec = self.record
            rec.t.append(self.t)
            rec.q.append(self.plant._x[:self.plant.N].copy())
            rec.qd.append(self.plant.qd)
            rec.pulse_us.append(pulse)
            rec.attached.append(attached)
            rec.adc_mv.append(self._adc)
            rec.xo.append(self.plant.xo.copy())

    def schedule_reset(self, cycle: int, kind: str = "pin") -> None:
        """A reset at an absolute CPU cycle (in a tick not yet sent), a kind of
        protocol.RESET_KINDS: "pin", "watchdog", "brown-out", "power-on" or "port-open"."""
        first = (self.k + 1 if self.pipeline else self.k) * self.cycles
        if cycle < first:
            raise ValueError(f"cycle {cycle} is in a tick already sent (next starts at {first})")
        self._resets.append((int(cycle), kind))
        self._resets.sort()

    def _reset_for(self, j: int):
        """(reset_at, kind) for tick index j from schedule_reset, or (None, "pin")."""
        if self._resets and self._resets[0][0] < (j + 1) * self.cycles:
            c, kind = self._resets.pop(0)
            return c - j * self.cycles, kind
        return None, "pin"

    def step(self, uart_in: bytes = b"", reset_at: int | None = None,
             reset_kind: str = "pin") -> TickReply:
        """One tick. With pipelining, uart_in and reset_at go into the next tick sent."""
        if reset_at is None and self._resets:
            reset_at, reset_kind = self._reset_for(self.k + 1 if self.pipeline else self.k)
        if self.pipeline:
            # tick k+1's pots depend on the plant through tick k, which ran on the pulses of
            # tick k-1: all known before tick k's reply, so tick k+1 goes out the moment that
            # reply comes and the bridge never waits on the work below
            self.plant.step(self.dt, self.substeps)
            adc = self.adc_mv()
            r = self._pending or self.bridge.recv_reply()
            self._pending = None
            if reset_at is None and (not uart_in or self._stream):
                self.bridge.send_tick_fast(adc.tolist(), self.cycles, bytes(uart_in))
            else:
                self.bridge.send_tick(adc, self.cycles, uart_in, reset_at, reset_kind)
            self.k += 1
            self._apply(r)
            self._adc = adc
        else:
            r = self.bridge.tick(self._adc, self.cycles, uart_in, reset_at, reset_kind)
            self._apply(r)
            self.plant.step(self.dt, self.substeps)
            self.k += 1
            self._adc = self.adc_mv()
        self.last = r
        if self.on_reply is not None:
            self.on_reply(self, r)
        return r

    # -- runs of ticks with the plant in the bridge ------------------------------------------
    @property
    def batch_max(self) -> int:
        """The most ticks one RUN may take (1: the plant cannot go to the bridge)."""
        if self.plant._c is None or not self.pipeline or self.on_reply is not None:
            return 1
        p, N = self.plant, self.plant.N
        state = p.nx_arm + len(p.xo) + 1 + 4 * N
        row = 4 * N + self.n_ch + len(p.xo) if self.record is not None else 0
        fixed = 8 + 8 * (state + 3 * p.A + self.n_ch) + TICK_REPLY_FIXED
        n_reply = (MAX_PAYLOAD - fixed) // (8 * row) if row else 1000
        n_request = (MAX_PAYLOAD - 32 - 8 * (state + self.n_ch) - 1024) // (8 * self.n_ch)
        return max(1, min(1000, n_reply, n_request))

    def run_ticks(self, n: int, uart_in: bytes = b"", until_frame: bool = True) -> TickReply:
        """Up to n ticks (at least one) as step() would run them one by one, with the plant
        stepped inside the bridge (PROTOCOL.md "RUN"): the same bits, one exchange. Stops early
        at a tick with a reset, or (until_frame, stream mode) one in which the firmware ended a
        MAVLink frame or sent a byte outside one: its reply comes back as step() would have
        returned it (the next tick running); the firmware's bytes of a frame not yet whole,
        and the marker edges, come with a later reply than step() would give them in.
        Returns the last reply step() would have returned. One tick at a time when the plant
        cannot go to the bridge (numpy plant, not pipelined, an on_reply hook that wants every
        tick: it sees every reply as step() gives it)."""
        n = min(int(n), self.batch_max)
        if n <= 1:
            return self.step(uart_in)
        reset_at, kind = self._reset_for(self.k + 1) if self._resets else (None, "pin")
        if self._resets:                  # the next reset's tick must begin a RUN of its own
            n = max(1, min(n, self._resets[0][0] // self.cycles - (self.k + 1)))
        r_k = self._pending or self.bridge.recv_reply()
        self._pending = r_k
        if n <= 1 or r_k.resets or (until_frame and r_k.frame_end) or \
                len(uart_in) > 1024:
            return self.step(uart_in, reset_at, kind)
        self._pending = None
        if not self._plant_in_bridge:
            c = self.plant._c
            self.bridge.load_plant(*c.libraries(), c.blob(self.pots, self._q_all, self._ch))
            self._plant_in_bridge = True
        word = NO_RESET if reset_at is None else reset_at | (RESET_KINDS[kind] << 24)
        state = np.concatenate([self.plant._c.state(self.plant), self._adc])
        flags = (RUN_RECORD if self.record is not None else 0) | (RUN_UNTIL_FRAME if until_frame else 0)
        p = self.bridge.run(n, self.cycles, word, bytes(uart_in), flags, self.dt, self.substeps,
                            state, self.pots.peek_noise(n))
        last = self._take_run(p, r_k)
        if r_k.uart_out and last is not r_k:
            # the bytes of a frame not yet whole: with the reply returned, as they would have
            # been a few ticks earlier, before the host could act on them
            last = self.last = last._replace(uart_out=r_k.uart_out + last.uart_out)
        return last

    def _take_run(self, p: bytes, r_k: TickReply) -> TickReply:
        done, n_prev = np.frombuffer(p, "<u4", 2)
        done, n_prev = int(done), int(n_prev)
        plant, N = self.plant, self.plant.N
        n_state = (plant.nx_arm + len(plant.xo) + 1 + 4 * N + 3 * plant.A) + self.n_ch
        v = np.frombuffer(p, "<f8", n_state, 8)
        used = plant._c.set_state(plant, v)
        self.pots.skip_noise(done)
        k0 = self.k
        self.k += done
        off = 8 + 8 * n_state
        if self.record is not None:
            nxo = len(plant.xo)
            row = 4 * N + self.n_ch + nxo
            rows = np.frombuffer(p, "<f8", done * row, off).reshape(done, row)
            off += 8 * done * row
            a = 4 * N + self.n_ch
            # t as step() computes it: k * dt, k the tick count after the tick
            self.record.add_block(t=np.arange(k0 + 1, k0 + 1 + done) * self.dt,
                                  q=rows[:, :N].copy(), qd=rows[:, N:2 * N].copy(),
                                  pulse_us=rows[:, 2 * N:3 * N].copy(),
                                  attached=rows[:, 3 * N:4 * N] != 0.0,
                                  adc_mv=rows[:, 4 * N:a].astype(np.int64), xo=rows[:, a:].copy())
        last = parse_tick_reply(p[off:off + n_prev]) if done > 1 else r_k
        if last.resets and last is not r_k:       # the tick the RUN stopped for
            self.resets.extend(last.resets)
        self._adc = v[used:used + self.n_ch].astype(np.int64)
        sv = last.servos
        key = [(sv[c][1], sv[c][3] & 1) for c in self._ch]
        self._last_key = key
        self._pulse = np.array([k[0] for k in key], dtype=float) * self._us
        self._attached = np.array([k[1] for k in key], dtype=bool)
        self.bridge.cycle = last.cycle
        self.last = last
        return last

    def run(self, seconds: float, on_tick=None) -> None:
        """Advance `seconds`; on_tick(sim, reply) may return bytes for the UART (stream mode).
        Without on_tick the plant runs in the bridge (run_ticks)."""
        n = int(round(seconds / self.dt))
        if on_tick is None:
            end = self.k + n
            while self.k < end:
                self.run_ticks(end - self.k, until_frame=False)
            return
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
