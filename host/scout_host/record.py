"""A run's records, written as they arrive so that a Ctrl-C, a dropped link or a crash leaves
valid files:

- run.tlog: every MAVLink frame, both directions, in pymavlink's telemetry-log format (each
  record an 8-byte big-endian microsecond UNIX timestamp and the raw frame, written with one
  write() call), readable by mavlogdump and `mavutil.mavlink_connection`;
- telemetry.csv: SCOUT_TELEMETRY decoded to SI units, with each arm's end-effector position
  (the model's fk), the desired one and the error, one flushed line per message;
- status.csv: SCOUT_STATUS (1 Hz health and counters); events.log: what the host did and saw.
At the end `finish()` adds telemetry.npz (the CSV's columns as arrays).
"""
from __future__ import annotations

import csv
import io
import math
import os
import struct
import time
from pathlib import Path

import numpy as np

from .link.contract import CHANNELS, QD_UNIT, Q_UNIT, U_UNIT

TRAJ_STATES = (3, 4, 5)     # SCOUT_STATE RUNNING, HOLD, DONE: states with a trajectory time

TICK_US = 0.5               # servo timer ticks (F_CPU / 8) in telemetry pulse widths


def telemetry_columns(arm_names) -> list[str]:
    cols = ["host_time_s", "phase", "time_boot_ms", "traj_time_ms", "state", "flags", "wp_index",
            "cycles"]
    for group in ("q", "qd", "q_des", "u", "pulse_us", "target_us", "speed"):
        cols += [f"{group}_{c}" for c in CHANNELS]
    for a in arm_names:
        cols += [f"ee_{a}_{x}" for x in "xyz"] + [f"ee_des_{a}_{x}" for x in "xyz"] + [f"err_{a}_mm"]
    return cols


STATUS_COLUMNS = ["host_time_s", "time_boot_ms", "state", "flags", "reset_cause", "param_status",
                  "traj_id", "traj_count", "period_ms", "cycles_max", "updates", "overruns",
                  "rx_bad", "rx_ignored", "rx_overflow", "tx_dropped", "link_losses", "stack_free"]


class Tlog:
    """Append-only .tlog; each record is one os.write (no half records on an interrupt)."""

    def __init__(self, path):
        self.path = Path(path)
        self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        self.records = 0

    def tap(self, direction: str, frame: bytes) -> None:
        if self.fd is None:
            return
        os.write(self.fd, struct.pack(">Q", int(time.time() * 1e6)) + frame)
        self.records += 1

    def close(self) -> None:
        if self.fd is not None:
            os.fsync(self.fd)
            os.close(self.fd)
            self.fd = None


def telemetry_channels(m) -> dict:
    """A SCOUT_TELEMETRY's per-channel values in SI units, named as telemetry.csv's columns
    (q_L1, qd_L1, ..., speed_R3): the wire's units (the contract's) applied once, here."""
    groups = {"q": np.asarray(m.q) * Q_UNIT, "qd": np.asarray(m.qd) * QD_UNIT,
              "q_des": np.asarray(m.q_des) * Q_UNIT, "u": np.asarray(m.u) * U_UNIT,
              "pulse_us": np.asarray(m.pulse) * TICK_US,
              "target_us": np.asarray(m.pulse_target) * TICK_US, "speed": np.asarray(m.speed)}
    return {f"{g}_{c}": int(x) if g == "speed" else float(x)
            for g, v in groups.items() for c, x in zip(CHANNELS, v)}


class LineCsv:
    """CSV with a header, one flushed line per row (a run cut short keeps every row written):
    the Recorder's telemetry.csv and status.csv, the streaming run's stream.csv."""

    def __init__(self, path, columns):
        self.f = open(path, "w", newline="", buffering=1)
        self.columns = columns
        self._write(columns)

    def _write(self, row) -> None:
        s = io.StringIO()
        csv.writer(s, lineterminator="\n").writerow(row)
        self.f.write(s.getvalue())
        self.f.flush()

    def row(self, values) -> None:
        self._write(values)

    def close(self) -> None:
        if not self.f.closed:
            self.f.flush()
            os.fsync(self.f.fileno())
            self.f.close()


def _fmt(x) -> str:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.6g}"
    return str(x)


class Recorder:
    """Listens to a Link; the run sets `phase` and `reference` (desired end-effector positions
    per arm at trajectory time t, or None) as it goes."""

    def __init__(self, run_dir, robot, link=None):
        self.dir = Path(run_dir)
        self.robot = robot
        self.arm_names = [a.name for a in robot.arms]
        self.bases = [np.asarray(a.base, dtype=float) for a in robot.arms]
        self.n = robot.n
        self.tlog = Tlog(self.dir / "run.tlog")
        self.tel = LineCsv(self.dir / "telemetry.csv", telemetry_columns(self.arm_names))
        self.status = LineCsv(self.dir / "status.csv", STATUS_COLUMNS)
        self.events = open(self.dir / "events.log", "a", buffering=1)
        self.t0 = time.monotonic()
        self.phase = "idle"
        self.reference = None          # callable(t_s) -> (A, 3) or None
        self.active = [True] * len(self.arm_names)
        self.last_telemetry = None
        self.last_status = None
        self.peak_err_mm = {}
        self.telemetry_rows = 0
        self.on_telemetry = []         # callables(row dict) for live displays
        if link is not None:
            self.attach(link)

    def attach(self, link) -> None:
        link.taps.append(self.tlog.tap)
        link.listeners.append(self.on_message)

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def event(self, text: str) -> None:
        stamp = time.strftime("%H:%M:%S")
        self.events.write(f"{stamp} +{self.elapsed():8.3f} s  {text}\n")

    def set_phase(self, phase: str, reference=None, active=None) -> None:
        self.phase = phase
        self.reference = reference
        if active is not None:
            self.active = list(active)
        self.peak_err_mm = {}
        self.event(f"phase {phase}")

    # -- messages ------------------------------------------------------------------------
    def on_message(self, msg) -> None:
        t = msg.get_type()
        if t == "SCOUT_TELEMETRY":
            self._telemetry(msg)
        elif t == "SCOUT_STATUS":
            self.last_status = msg
            self.status.row([_fmt(round(self.elapsed(), 4))] + [str(getattr(msg, c))
                                                                for c in STATUS_COLUMNS[1:]])
        elif t == "STATUSTEXT":
            text = msg.text.decode(errors="replace") if isinstance(msg.text, bytes) else msg.text
            self.event(f"firmware: {text.rstrip(chr(0))}")

    def _telemetry(self, m) -> None:
        q = np.asarray(m.q, dtype=float) * Q_UNIT
        row = {"host_time_s": round(self.elapsed(), 4), "phase": self.phase,
               "time_boot_ms": m.time_boot_ms, "traj_time_ms": m.traj_time_ms, "state": m.state,
               "flags": m.flags, "wp_index": m.wp_index, "cycles": m.cycles}
        row.update(telemetry_channels(m))
        # only while a trajectory runs (RUNNING, HOLD, DONE) does traj_time_ms mean anything: a
        # row after STOP (traj_time 0) would be compared with the trajectory's start
        on_traj = m.state in TRAJ_STATES
        des = self.reference(m.traj_time_ms * 1e-3) if self.reference is not None and on_traj \
            else None
        for a, name in enumerate(self.arm_names):
            ee = self.bases[a] + self.robot.ee_position(q[a * self.n:(a + 1) * self.n])
            for x, v in zip("xyz", ee):
                row[f"ee_{name}_{x}"] = float(v)
            if des is not None and self.active[a]:
                d = np.asarray(des[a], dtype=float)
                err = float(np.linalg.norm(ee - d) * 1e3)
                self.peak_err_mm[name] = max(self.peak_err_mm.get(name, 0.0), err)
            else:
                d, err = np.full(3, np.nan), math.nan
            for x, v in zip("xyz", d):
                row[f"ee_des_{name}_{x}"] = float(v)
            row[f"err_{name}_mm"] = err
        self.tel.row([_fmt(row[c]) for c in self.tel.columns])
        self.telemetry_rows += 1
        self.last_telemetry = m
        for cb in self.on_telemetry:
            cb(row)

    # -- end -----------------------------------------------------------------------------
    def close(self) -> None:
        self.tlog.close()
        self.tel.close()
        self.status.close()
        if not self.events.closed:
            self.events.close()

    def finish(self) -> Path | None:
        """Close the streams and add telemetry.npz; returns its path."""
        self.close()
        data = load_csv(self.dir / "telemetry.csv")
        if not data:
            return None
        path = self.dir / "telemetry.npz"
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **data)
        os.replace(tmp, path)
        return path


def load_csv(path) -> dict[str, np.ndarray]:
    """Columns of a telemetry or status CSV as arrays (string columns kept as strings); a last
    line cut short by a crash is skipped."""
    path = Path(path)
    if not path.exists():
        return {}
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    head, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    out = {}
    for j, name in enumerate(head):
        col = [r[j] for r in body]
        try:
            out[name] = np.array([float(x) for x in col])
        except ValueError:
            out[name] = np.array(col)
    return out


def write_json_atomic(path, obj) -> None:
    import json
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")
    os.replace(tmp, path)


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
