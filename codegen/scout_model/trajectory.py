"""Cartesian task trajectories (data files of exact expressions in t) and their joint-space samples.

A trajectory file gives, per task axis, either `position` expressions or `velocity`
expressions plus `start` (integrated exactly). Optional `angular_velocity` or `angle` gives
the orientation of a planar end effector (psi, rotation about the plane's normal).

User trajectories can also be points with times: a TOML file with `points = [[t, x, y, z],
...]` or a CSV file of rows `t,x,y,z` (an optional header row names the columns). The points
are joined by a clamped cubic spline (zero velocity at both ends, rest to rest), built with
exact rationals, so position, velocity and acceleration are exact piecewise polynomials in t;
before t = 0 and after the last point the trajectory rests at its end points.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from .files import read_toml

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
    knots: tuple = ()    # points trajectories: the times of the given points (s)
    spline: object = None  # points trajectories beyond EXACT_POINTS_MAX: NumericSpline

    @property
    def dim(self) -> int:
        return len(self.pos_expr) if self.pos_expr else self.spline.dim

    def _fns(self):
        if not hasattr(self, "_cache"):
            if not self.pos_expr:
                object.__setattr__(self, "_cache", tuple(
                    (lambda t, d=d: self.spline(t, d)) for d in range(3)))
                return self._cache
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
    if p.suffix == ".csv":
        return _load_csv(p)
    if not (p.suffix == ".toml" or p.exists()):
        cand = TRAJ_DIR / f"{name_or_path}.toml"
        if not cand.exists():
            known = ", ".join(list_trajectories())
            raise TrajectoryError(f"{name_or_path}: no such trajectory (known: {known})")
        p = cand
    path = str(p)
    data, _ = read_toml(p, TrajectoryError)
    allowed = {"name", "description", "robot", "duration", "start", "velocity", "position",
               "angle", "angular_velocity", "start_angle"}
    if "points" in data:
        return _points_from_toml(path, p, data)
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


# ---------------------------------------------------------------------------------------------
# Points with times -> clamped cubic spline (exact rationals).

def _rational(path: str, where: str, v) -> sp.Rational:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TrajectoryError(f"{path}: {where}: expected a number, got {v!r}")
    f = float(v)
    if f != f or f in (float("inf"), float("-inf")):
        raise TrajectoryError(f"{path}: {where}: must be finite, got {v!r}")
    return sp.Rational(repr(f)) if isinstance(v, float) else sp.Integer(v)


def _check_times(path: str, rows: list, where) -> None:
    """rows[i][0] are the times: the first 0, then strictly increasing."""
    if rows[0][0] != 0:
        raise TrajectoryError(f"{path}: {where(0)}: the first point's time must be 0 s, "
                              f"got {float(rows[0][0])} s")
    for i in range(1, len(rows)):
        if not rows[i][0] > rows[i - 1][0]:
            raise TrajectoryError(f"{path}: {where(i)}: time {float(rows[i][0])} s is not after the "
                                  f"previous point's {float(rows[i - 1][0])} s (times must increase "
                                  "strictly)")


def clamped_spline(ts, ys) -> sp.Expr:
    """Clamped cubic spline through (ts[i], ys[i]) with zero slope at both ends, as a sympy
    Piecewise in t (exact for rational inputs); constant before ts[0] and after ts[-1]."""
    n = len(ts) - 1
    h = [ts[i + 1] - ts[i] for i in range(n)]
    m = [sp.Integer(0)] * (n + 1)                    # slopes at the knots, m_0 = m_n = 0
    if n >= 2:                                       # Thomas algorithm on the interior slopes
        a = [1 / h[i - 1] for i in range(1, n)]
        b = [2 * (1 / h[i - 1] + 1 / h[i]) for i in range(1, n)]
        c = [1 / h[i] for i in range(1, n)]
        d = [3 * ((ys[i] - ys[i - 1]) / h[i - 1] ** 2 + (ys[i + 1] - ys[i]) / h[i] ** 2)
             for i in range(1, n)]
        for k in range(1, n - 1):
            w = a[k] / b[k - 1]
            b[k] -= w * c[k - 1]
            d[k] -= w * d[k - 1]
        x = [sp.Integer(0)] * (n - 1)
        x[-1] = d[-1] / b[-1]
        for k in range(n - 3, -1, -1):
            x[k] = (d[k] - c[k] * x[k + 1]) / b[k]
        m[1:n] = x
    pieces = [(ys[0], _T < ts[0])]
    for i in range(n):                               # cubic Hermite segment i
        s = (_T - ts[i]) / h[i]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        seg = sp.expand(h00 * ys[i] + h10 * h[i] * m[i] + h01 * ys[i + 1] + h11 * h[i] * m[i + 1])
        pieces.append((seg, _T < ts[i + 1]))
    pieces.append((ys[-1], True))
    return sp.Piecewise(*pieces)


# Up to this many points the spline is a sympy Piecewise (exact for the file's rationals); its
# construction and derivatives grow too slow beyond (15 s for 200 points), so longer files (a
# streamed trajectory: thousands of points) get the same spline in floats.
EXACT_POINTS_MAX = 64


class NumericSpline:
    """clamped_spline in float64: slopes by the same tridiagonal system, cubic Hermite pieces,
    constant before the first and after the last knot."""

    def __init__(self, ts, ys):
        self.t = np.asarray(ts, dtype=float)
        self.y = np.asarray(ys, dtype=float)             # (N, dim)
        self.dim = self.y.shape[1]
        h = np.diff(self.t)
        n = len(h)
        m = np.zeros_like(self.y)
        if n >= 2:
            a, c = 1 / h[:-1], 1 / h[1:]
            b = 2 * (1 / h[:-1] + 1 / h[1:])
            d = 3 * (np.diff(self.y, axis=0)[:-1] / h[:-1, None] ** 2
                     + np.diff(self.y, axis=0)[1:] / h[1:, None] ** 2)
            b, d = b.copy(), d.copy()
            for k in range(1, n - 1):
                w = a[k] / b[k - 1]
                b[k] -= w * c[k - 1]
                d[k] -= w * d[k - 1]
            x = np.zeros_like(d)
            x[-1] = d[-1] / b[-1]
            for k in range(n - 3, -1, -1):
                x[k] = (d[k] - c[k] * x[k + 1]) / b[k]
            m[1:n] = x
        self.m = m

    def __call__(self, t, deriv: int = 0):
        shape = np.shape(t)
        return [v.reshape(shape) for v in self._eval(np.ravel(np.asarray(t, dtype=float)), deriv)]

    def _eval(self, t, deriv: int):
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        h = (self.t[i + 1] - self.t[i])[:, None]
        s = ((t - self.t[i])[:, None] / h)
        inside = ((t >= self.t[0]) & (t < self.t[-1]))[:, None]
        y0, y1, m0, m1 = self.y[i], self.y[i + 1], self.m[i] * h, self.m[i + 1] * h
        if deriv == 0:
            v = ((2 * s**3 - 3 * s**2 + 1) * y0 + (s**3 - 2 * s**2 + s) * m0
                 + (-2 * s**3 + 3 * s**2) * y1 + (s**3 - s**2) * m1)
            out = np.where(t[:, None] < self.t[0], self.y[0], self.y[-1])
            return np.where(inside, v, out).T
        if deriv == 1:
            v = ((6 * s**2 - 6 * s) * y0 + (3 * s**2 - 4 * s + 1) * m0
                 + (-6 * s**2 + 6 * s) * y1 + (3 * s**2 - 2 * s) * m1) / h
        else:
            v = ((12 * s - 6) * y0 + (6 * s - 4) * m0 + (-12 * s + 6) * y1 + (6 * s - 2) * m1) / h**2
        return np.where(inside, v, 0.0).T


def _points_trajectory(path: str, p: Path, rows: list, meta: dict, where) -> Trajectory:
    if len(rows) < 2:
        raise TrajectoryError(f"{path}: points: need at least 2 points (t, x, y, z), got {len(rows)}")
    dim = len(rows[0]) - 1
    if dim < 1:
        raise TrajectoryError(f"{path}: {where(0)}: expected a time and at least one coordinate")
    for i, r in enumerate(rows):
        if len(r) != dim + 1:
            raise TrajectoryError(f"{path}: {where(i)}: expected {dim + 1} numbers (t and {dim} "
                                  f"coordinates, as in the first point), got {len(r)}")
    _check_times(path, rows, where)
    ts = [r[0] for r in rows]
    if len(rows) <= EXACT_POINTS_MAX:
        pos = tuple(clamped_spline(ts, [r[1 + k] for r in rows]) for k in range(dim))
        spline = None
    else:
        pos = ()
        spline = NumericSpline([float(t) for t in ts], [[float(v) for v in r[1:]] for r in rows])
    return Trajectory(name=str(meta.get("name", p.stem)), description=str(meta.get("description", "")),
                      duration=float(ts[-1]), robot=str(meta.get("robot", "")), pos_expr=pos,
                      path=path, knots=tuple(float(t) for t in ts), spline=spline)


def _points_from_toml(path: str, p: Path, data: dict) -> Trajectory:
    allowed = {"name", "description", "robot", "points"}
    for k in data:
        if k not in allowed:
            raise TrajectoryError(f"{path}: {k}: not allowed with points (a points trajectory "
                                  f"takes only {', '.join(sorted(allowed))}; its duration is the "
                                  "last point's time)")
    pts = data["points"]
    if not isinstance(pts, list) or not all(isinstance(r, list) for r in pts):
        raise TrajectoryError(f"{path}: points: expected an array of [t, x, y, z] arrays")
    rows = [[_rational(path, f"points[{i}][{j}]", v) for j, v in enumerate(r)]
            for i, r in enumerate(pts)]
    return _points_trajectory(path, p, rows, data, lambda i: f"points[{i}]")


def _load_csv(p: Path) -> Trajectory:
    """CSV of t,x,y,z rows (seconds, metres); '#' starts a comment; an optional header row."""
    path = str(p)
    try:
        text = p.read_text()
    except OSError as e:
        raise TrajectoryError(f"{path}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError:
        raise TrajectoryError(f"{path}: not a text file") from None
    rows, lines, header = [], [], None
    for ln, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c.strip() for c in line.split(",")]
        if not rows and header is None and not _numeric(cells[0]):
            header = cells
            if header[0].lower() not in ("t", "time", "t_s"):
                raise TrajectoryError(f"{path}: line {ln}: the first column must be the time t, "
                                      f"got header {cells[0]!r}")
            continue
        vals = []
        for j, c in enumerate(cells):
            if not _numeric(c):
                raise TrajectoryError(f"{path}: line {ln} (point {len(rows)}): column {j + 1}: "
                                      f"expected a number, got {c!r}")
            name = f" ({header[j]})" if header is not None and j < len(header) else ""
            vals.append(_rational(path, f"line {ln} (point {len(rows)}): column {j + 1}{name}",
                                  float(c)))
        rows.append(vals)
        lines.append(ln)
    if header is not None and rows and len(header) != len(rows[0]):
        raise TrajectoryError(f"{path}: header names {len(header)} columns but the first point has "
                              f"{len(rows[0])}")
    return _points_trajectory(path, p, rows, {}, lambda i: f"line {lines[i]} (point {i})"
                              if i < len(lines) else "points")


def _numeric(c: str) -> bool:
    try:
        float(c)
    except ValueError:
        return False
    return True


def list_trajectories() -> list[str]:
    return sorted(x.stem for x in TRAJ_DIR.glob("*.toml"))
