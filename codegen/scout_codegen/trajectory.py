"""Cartesian task trajectories (data files of exact expressions in t) and their joint-space samples.

A trajectory file gives, per task axis, either `position` expressions or `velocity`
expressions plus `start` (integrated exactly). Optional `angular_velocity` or `angle` gives
the orientation of a planar end effector (psi, rotation about the plane's normal).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

TRAJ_DIR = Path(__file__).resolve().parent.parent / "trajectories"
_T = sp.Symbol("t", real=True)


class TrajectoryError(ValueError):
    """A trajectory file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class Trajectory:
    name: str
    description: str
    duration: float
    robot: str
    pos_expr: tuple      # sympy expressions in t: task position (and angle, if any)
    path: str

    @property
    def dim(self) -> int:
        return len(self.pos_expr)

    def _fns(self):
        if not hasattr(self, "_cache"):
            p = sp.Matrix(self.pos_expr)
            v, a = p.diff(_T), p.diff(_T, 2)
            fns = tuple(sp.lambdify(_T, list(m), "numpy") for m in (p, v, a))
            object.__setattr__(self, "_cache", fns)
        return self._cache

    def _eval(self, k: int, t):
        t = np.asarray(t, dtype=float)
        out = self._fns()[k](t)
        return np.array([np.broadcast_to(np.asarray(x, dtype=float), t.shape) for x in out]).T

    def position(self, t):
        return self._eval(0, t)

    def velocity(self, t):
        return self._eval(1, t)

    def acceleration(self, t):
        return self._eval(2, t)

    def times(self, points: int) -> np.ndarray:
        """`points` waypoint times, evenly spaced, the last at the end of the motion."""
        return np.linspace(0.0, self.duration, points)


def _parse(path: str, where: str, s):
    if not isinstance(s, (str, int, float)) or isinstance(s, bool):
        raise TrajectoryError(f"{path}: {where}: expected an expression in t, got {s!r}")
    try:
        e = sp.sympify(s, locals={"t": _T}) if isinstance(s, str) else sp.Rational(repr(float(s)))
    except (sp.SympifyError, SyntaxError, TypeError) as exc:
        raise TrajectoryError(f"{path}: {where}: cannot parse {s!r}: {exc}") from None
    extra = e.free_symbols - {_T}
    if extra:
        raise TrajectoryError(f"{path}: {where}: unknown symbol(s) {sorted(map(str, extra))}; "
                              "only t is allowed")
    return e


def load_trajectory(name_or_path) -> Trajectory:
    p = Path(name_or_path)
    if not (p.suffix == ".toml" or p.exists()):
        cand = TRAJ_DIR / f"{name_or_path}.toml"
        if not cand.exists():
            known = ", ".join(list_trajectories())
            raise TrajectoryError(f"{name_or_path}: no such trajectory (known: {known})")
        p = cand
    path = str(p)
    try:
        data = tomllib.loads(p.read_text())
    except OSError as e:
        raise TrajectoryError(f"{path}: cannot read: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise TrajectoryError(f"{path}: not valid TOML: {e}") from None
    allowed = {"name", "description", "robot", "duration", "start", "velocity", "position",
               "angle", "angular_velocity", "start_angle"}
    for k in data:
        if k not in allowed:
            raise TrajectoryError(f"{path}: {k}: unknown field (allowed: {', '.join(sorted(allowed))})")
    dur = data.get("duration")
    if isinstance(dur, bool) or not isinstance(dur, (int, float)) or not dur > 0:
        raise TrajectoryError(f"{path}: duration: expected a positive number of seconds, got {dur!r}")
    if ("position" in data) == ("velocity" in data):
        raise TrajectoryError(f"{path}: position/velocity: give exactly one of them")
    if "position" in data:
        pos = [_parse(path, f"position[{i}]", s) for i, s in enumerate(data["position"])]
    else:
        start = data.get("start")
        if not isinstance(start, list) or len(start) != len(data["velocity"]):
            raise TrajectoryError(f"{path}: start: expected {len(data['velocity'])} numbers "
                                  "(one per velocity axis)")
        vel = [_parse(path, f"velocity[{i}]", s) for i, s in enumerate(data["velocity"])]
        pos = [_parse(path, f"start[{i}]", s0) + sp.integrate(v, (_T, 0, _T))
               for i, (s0, v) in enumerate(zip(start, vel))]
    if "angle" in data:
        pos.append(_parse(path, "angle", data["angle"]))
    elif "angular_velocity" in data:
        a0 = _parse(path, "start_angle", data.get("start_angle", 0))
        pos.append(a0 + sp.integrate(_parse(path, "angular_velocity", data["angular_velocity"]),
                                     (_T, 0, _T)))
    return Trajectory(name=str(data.get("name", p.stem)), description=str(data.get("description", "")),
                      duration=float(dur), robot=str(data.get("robot", "")),
                      pos_expr=tuple(sp.expand(e) for e in pos), path=path)


def list_trajectories() -> list[str]:
    return sorted(x.stem for x in TRAJ_DIR.glob("*.toml"))
