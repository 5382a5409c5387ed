"""Load and validate a robot description (TOML) into an immutable RobotSpec.

The description is data: D-H table, links (mass, COM, inertia), joints (type, limits,
friction, actuator line, servo and potentiometer calibration), payload, arm placement,
control weights, optional flexible-joint parameters. Every check names the file and the
field, so a typo in a description is a one-line error, not a traceback.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

from .files import read_toml

ROBOTS_DIR = Path(__file__).resolve().parent.parent / "robots"


class RobotDescriptionError(ValueError):
    """A robot description is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class DH:
    d: float
    a: float
    alpha_deg: float
    theta_offset_deg: float = 0.0

    @property
    def alpha(self) -> float:
        return math.radians(self.alpha_deg)

    @property
    def theta_offset(self) -> float:
        return math.radians(self.theta_offset_deg)


@dataclass(frozen=True)
class Link:
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]                 # principal moments Ixx, Iyy, Izz about the COM
    inertia_products: tuple[float, float, float] = (0.0, 0.0, 0.0)   # Ixy, Ixz, Iyz

    def inertia_matrix(self) -> list[list[float]]:
        ixx, iyy, izz = self.inertia
        ixy, ixz, iyz = self.inertia_products
        return [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]


@dataclass(frozen=True)
class Friction:
    viscous: float
    coulomb: float
    static: float
    stribeck_velocity: float


@dataclass(frozen=True)
class Actuator:
    stall_torque: float
    no_load_speed: float


@dataclass(frozen=True)
class Servo:
    model: str
    pulse_min_us: float
    pulse_max_us: float
    angle_at_min: float
    angle_at_max: float
    deadband_us: float
    datasheet_stall_torque: float
    datasheet_no_load_speed: float
    stall_error_us: float
    rotor_inertia: float = 0.0
    # the amplifier's bridge in the PWM off-time: "coast" (open) or "brake" (motor shorted);
    # hil_sim/scout_hil/servo.py says what each does to the motor's back-EMF damping
    drive: str = "coast"

    @property
    def rad_per_us(self) -> float:
        return (self.angle_at_max - self.angle_at_min) / (self.pulse_max_us - self.pulse_min_us)

    def pulse_to_angle(self, pulse_us: float) -> float:
        return self.angle_at_min + (pulse_us - self.pulse_min_us) * self.rad_per_us

    def angle_to_pulse(self, angle: float) -> float:
        return self.pulse_min_us + (angle - self.angle_at_min) / self.rad_per_us

    def stiffness(self, stall_torque: float) -> float:
        """Servo loop stiffness (N m/rad): `stall_torque` reached at `stall_error_us` of error."""
        return stall_torque / (self.stall_error_us * abs(self.rad_per_us))


@dataclass(frozen=True)
class Pot:
    gain: float          # V/rad
    offset: float        # V at angle 0
    noise_v: float = 0.0


@dataclass(frozen=True)
class Joint:
    name: str
    type: str            # "revolute" | "prismatic"
    limits: tuple[float, float]
    friction: Friction
    actuator: Actuator
    servo: Servo | None = None
    pot: Pot | None = None

    @property
    def revolute(self) -> bool:
        return self.type == "revolute"


@dataclass(frozen=True)
class Arm:
    name: str
    base: tuple[float, float, float]
    initial_q: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Flexible:
    rotor_inertia: tuple[float, ...]
    stiffness: tuple[float, ...]


@dataclass(frozen=True)
class ControlWeights:
    Q_diag: tuple[float, ...]
    R_diag: tuple[float, ...]
    Qbar_diag: tuple[float, ...]


@dataclass(frozen=True)
class RobotSpec:
    name: str
    description: str
    path: str
    gravity: tuple[float, float, float]
    dh: tuple[DH, ...]
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    payload_mass: float
    arms: tuple[Arm, ...]
    control: ControlWeights
    flexible: Flexible | None
    digest: str = field(compare=False)   # sha256 of the file's bytes (the disk cache keys models by dynamics.model_key)

    @property
    def n(self) -> int:
        return len(self.joints)


# ---------------------------------------------------------------------------------------------
# Validation helpers: each raises RobotDescriptionError("<file>: <field>: <problem>").

class _Ctx:
    def __init__(self, path: str):
        self.path = path

    def fail(self, where: str, problem: str):
        raise RobotDescriptionError(f"{self.path}: {where}: {problem}")

    def table(self, d, where: str, required: set[str], optional: set[str] = frozenset()):
        if not isinstance(d, dict):
            self.fail(where, f"expected a table, got {type(d).__name__}")
        unknown = sorted(set(d) - required - set(optional))
        if unknown:
            self.fail(f"{where}.{unknown[0]}" if where else unknown[0],
                      f"unknown field (allowed: {', '.join(sorted(required | set(optional)))})")
        missing = sorted(required - set(d))
        if missing:
            self.fail(f"{where}.{missing[0]}" if where else missing[0], "missing field")
        return d

    def num(self, d, key: str, where: str, *, default=None, positive=False, nonneg=False):
        if key not in d:
            if default is None:
                self.fail(f"{where}.{key}", "missing field")
            return float(default)
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f"{where}.{key}", f"expected a number, got {type(v).__name__} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(f"{where}.{key}", f"must be finite, got {v}")
        if positive and v <= 0:
            self.fail(f"{where}.{key}", f"must be > 0, got {v}")
        if nonneg and v < 0:
            self.fail(f"{where}.{key}", f"must be >= 0, got {v}")
        return v

    def vec(self, d, key: str, where: str, length: int | None, *, nonneg=False, positive=False):
        if key not in d:
            self.fail(f"{where}.{key}", "missing field")
        v = d[key]
        if not isinstance(v, list):
            self.fail(f"{where}.{key}", f"expected an array of numbers, got {type(v).__name__}")
        if length is not None and len(v) != length:
            self.fail(f"{where}.{key}", f"expected {length} numbers, got {len(v)}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
                self.fail(f"{where}.{key}[{i}]", f"expected a finite number, got {x!r}")
            if nonneg and x < 0:
                self.fail(f"{where}.{key}[{i}]", f"must be >= 0, got {x}")
            if positive and x <= 0:
                self.fail(f"{where}.{key}[{i}]", f"must be > 0, got {x}")
            out.append(float(x))
        return tuple(out)

    def string(self, d, key: str, where: str, default=None):
        if key not in d:
            if default is None:
                self.fail(f"{where}.{key}", "missing field")
            return default
        if not isinstance(d[key], str):
            self.fail(f"{where}.{key}", f"expected a string, got {type(d[key]).__name__}")
        return d[key]

    def array_of_tables(self, d, key: str):
        v = d.get(key)
        if v is None:
            self.fail(key, "missing field")
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v) or not v:
            self.fail(key, "expected a non-empty array of tables ([[" + key + "]])")
        return v


def _dataclass_from(ctx: _Ctx, cls, d, where: str, *, strings=(), positive=(), nonneg=()):
    names = {f.name for f in fields(cls)}
    required = {f.name for f in fields(cls) if _is_required(f)}
    ctx.table(d, where, required, names - required)
    kw = {}
    for f in fields(cls):
        if f.name not in d and not _is_required(f):
            continue
        if f.name in strings:
            kw[f.name] = ctx.string(d, f.name, where)
        else:
            kw[f.name] = ctx.num(d, f.name, where, positive=f.name in positive, nonneg=f.name in nonneg)
    return cls(**kw)


def _is_required(f) -> bool:
    from dataclasses import MISSING
    return f.default is MISSING and f.default_factory is MISSING


def _check_inertia(ctx: _Ctx, link: Link, where: str):
    import numpy as np
    eig = np.linalg.eigvalsh(np.array(link.inertia_matrix()))
    if eig.min() <= 0:
        ctx.fail(f"{where}.inertia", f"inertia matrix is not positive definite (eigenvalues {eig})")
    # A rigid body's principal moments obey the triangle inequality.
    a, b, c = sorted(eig)
    if a + b < c * (1 - 1e-9):
        ctx.fail(f"{where}.inertia", f"principal moments {tuple(eig)} violate the triangle "
                                     "inequality: no rigid body has them")


SERVO_DRIVES = ("coast", "brake")
TOP_REQUIRED = {"name", "gravity", "dh", "links", "joints"}
TOP_OPTIONAL = {"description", "payload", "arms", "control", "flexible"}


def resolve_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    cand = ROBOTS_DIR / f"{name_or_path}.toml"
    if cand.exists():
        return cand
    known = ", ".join(sorted(x.stem for x in ROBOTS_DIR.glob("*.toml")))
    raise RobotDescriptionError(f"{name_or_path}: no such robot description (known: {known})")


def load_spec(name_or_path: str | Path) -> RobotSpec:
    path = resolve_path(name_or_path)
    data, raw = read_toml(path, RobotDescriptionError)
    ctx = _Ctx(str(path))
    ctx.table(data, "", TOP_REQUIRED, TOP_OPTIONAL)

    name = ctx.string(data, "name", "")
    gravity = ctx.vec(data, "gravity", "", 3)
    dh = tuple(_dataclass_from(ctx, DH, row, f"dh[{i}]")
               for i, row in enumerate(ctx.array_of_tables(data, "dh")))
    links = []
    for i, row in enumerate(ctx.array_of_tables(data, "links")):
        w = f"links[{i}]"
        ctx.table(row, w, {"mass", "com", "inertia"}, {"inertia_products"})
        link = Link(mass=ctx.num(row, "mass", w, nonneg=True),
                    com=ctx.vec(row, "com", w, 3),
                    inertia=ctx.vec(row, "inertia", w, 3),
                    inertia_products=ctx.vec(row, "inertia_products", w, 3)
                    if "inertia_products" in row else (0.0, 0.0, 0.0))
        _check_inertia(ctx, link, w)
        links.append(link)

    joints = []
    for i, row in enumerate(ctx.array_of_tables(data, "joints")):
        w = f"joints[{i}]"
        ctx.table(row, w, {"name", "type", "limits", "friction", "actuator"}, {"servo", "pot"})
        jtype = ctx.string(row, "type", w)
        if jtype not in ("revolute", "prismatic"):
            ctx.fail(f"{w}.type", f"must be 'revolute' or 'prismatic', got {jtype!r}")
        limits = ctx.vec(row, "limits", w, 2)
        if limits[0] >= limits[1]:
            ctx.fail(f"{w}.limits", f"lower limit {limits[0]} must be below upper {limits[1]}")
        fr = _dataclass_from(ctx, Friction, row["friction"], f"{w}.friction",
                             nonneg=("viscous", "coulomb", "static"), positive=("stribeck_velocity",))
        act = _dataclass_from(ctx, Actuator, row["actuator"], f"{w}.actuator",
                              positive=("stall_torque", "no_load_speed"))
        servo = None
        if "servo" in row:
            if isinstance(row["servo"], dict) and "damping" in row["servo"]:
                ctx.fail(f"{w}.servo.damping", "not a servo field: the servo's damping is its "
                         "motor's back-EMF (stall torque / no-load speed) and the gear train's "
                         "viscous friction is the joint's friction.viscous; remove it")
            servo = _dataclass_from(ctx, Servo, row["servo"], f"{w}.servo", strings=("model", "drive"),
                                    positive=("pulse_min_us", "pulse_max_us", "stall_error_us",
                                              "datasheet_stall_torque", "datasheet_no_load_speed"),
                                    nonneg=("deadband_us", "rotor_inertia"))
            if servo.drive not in SERVO_DRIVES:
                ctx.fail(f"{w}.servo.drive", f"must be one of {SERVO_DRIVES}, got {servo.drive!r}")
            if servo.pulse_min_us >= servo.pulse_max_us:
                ctx.fail(f"{w}.servo.pulse_max_us", "must be above pulse_min_us")
            if servo.angle_at_min == servo.angle_at_max:
                ctx.fail(f"{w}.servo.angle_at_max", "must differ from angle_at_min")
        pot = None
        if "pot" in row:
            pot = _dataclass_from(ctx, Pot, row["pot"], f"{w}.pot", nonneg=("noise_v",))
            if pot.gain == 0:
                ctx.fail(f"{w}.pot.gain", "must not be 0")
        joints.append(Joint(name=ctx.string(row, "name", w), type=jtype, limits=limits,
                            friction=fr, actuator=act, servo=servo, pot=pot))

    n = len(joints)
    if len(dh) != n:
        ctx.fail("dh", f"the D-H table has {len(dh)} rows but there are {n} joints")
    if len(links) != n:
        ctx.fail("links", f"there are {len(links)} links but {n} joints")

    payload = 0.0
    if "payload" in data:
        ctx.table(data["payload"], "payload", {"mass"})
        payload = ctx.num(data["payload"], "mass", "payload", nonneg=True)

    arms = []
    if "arms" in data:
        for i, row in enumerate(ctx.array_of_tables(data, "arms")):
            w = f"arms[{i}]"
            ctx.table(row, w, {"name", "base"}, {"initial_q"})
            arms.append(Arm(name=ctx.string(row, "name", w), base=ctx.vec(row, "base", w, 3),
                            initial_q=ctx.vec(row, "initial_q", w, n) if "initial_q" in row else None))
    else:
        arms.append(Arm(name="arm", base=(0.0, 0.0, 0.0)))

    flexible = None
    if "flexible" in data:
        ctx.table(data["flexible"], "flexible", {"rotor_inertia", "stiffness"})
        flexible = Flexible(rotor_inertia=ctx.vec(data["flexible"], "rotor_inertia", "flexible", n,
                                                  positive=True),
                            stiffness=ctx.vec(data["flexible"], "stiffness", "flexible", n,
                                              positive=True))

    nx = 4 * n if flexible is not None else 2 * n     # state size per arm
    c = data.get("control", {"Q_diag": [1.0] * n + [0.0] * (nx - n), "R_diag": [1.0] * n,
                             "Qbar_diag": [1.0] * n})
    ctx.table(c, "control", {"Q_diag", "R_diag"}, {"Qbar_diag"})
    control = ControlWeights(Q_diag=ctx.vec(c, "Q_diag", "control", nx, nonneg=True),
                             R_diag=ctx.vec(c, "R_diag", "control", n, positive=True),
                             Qbar_diag=ctx.vec(c, "Qbar_diag", "control", n, positive=True)
                             if "Qbar_diag" in c else (1.0,) * n)

    return RobotSpec(name=name, description=data.get("description", ""), path=str(path),
                     gravity=gravity, dh=dh, links=tuple(links), joints=tuple(joints),
                     payload_mass=payload, arms=tuple(arms), control=control, flexible=flexible,
                     digest=hashlib.sha256(raw).hexdigest())
