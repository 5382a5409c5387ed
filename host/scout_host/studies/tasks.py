"""One closed-loop run as a picklable description (RunSpec), and the task a sweep maps: evaluate.

Two ways of carrying a payload, both the study's:
  mode "alone": one arm whose model carries the payload as a point mass at its end effector
                (the single-arm DLCC; the law knows the payload through its model);
  mode "coop":  the arms' own models carry nothing; the object (a lumped mass, or for planar
                tasks a box of dimensions object_dims with I_zz = m (b^2 + l^2) / 12) exerts
                the wrench of its desired motion, shared by OLD (share "old", weights
                Qbar_i = qbar_scale_i * the description's Qbar) or equally (share "equal").
An `uncertainty` (uncertainty.Uncertainty: a seed and sigmas) makes the run one Monte-Carlo
sample: the law measures the state with sensor noise, and the plant's parameters differ from the
description's; None (the default) is the nominal run.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from scout_model.cooperative import RigidObject
from scout_model.model import load_robot
from scout_model.multiarm import simulate_arms
from scout_model.trajectory import load_trajectory

from .uncertainty import Uncertainty, plant, sensor_noise


@dataclass(frozen=True)
class RunSpec:
    robot: str                      # description name (codegen/robots)
    traj: str                       # trajectory name (codegen/trajectories)
    arms: tuple = (0,)              # indices into the description's [[arms]]
    mode: str = "coop"              # "alone" | "coop"
    payload: float = 0.0            # kg
    law: str = "exact"
    structure: str = "independent"
    share: str = "old"
    qbar_scale: tuple = ()          # per arm (default 1)
    ik_task: str = "position"
    angle_offsets: tuple = ()       # per arm (rad), planar grippers' angle relative to psi
    object_dims: tuple = ()         # (b, l) m of a planar box; () = lumped mass
    dt: float = 1e-3
    gain_period: float | None = None
    duration: float | None = None
    flex_reference: str = "deflection"
    seed_from_initial_q: bool = False
    uncertainty: Uncertainty | None = None

    def with_payload(self, kg: float) -> "RunSpec":
        return replace(self, payload=float(kg))

    def describe(self) -> dict:
        return asdict(self)


def run(spec: RunSpec):
    """The MultiRun of one spec (full arrays, for tables and figures)."""
    base = load_robot(spec.robot)
    m = len(spec.arms)
    robot = base.with_payload(spec.payload if spec.mode == "alone" else 0.0)
    if spec.mode == "alone" and m != 1:
        raise ValueError("mode 'alone' runs one arm")
    obj = None
    if spec.mode == "coop" and spec.payload > 0:
        obj = (RigidObject.planar_box(spec.payload, *spec.object_dims) if spec.object_dims
               else RigidObject.lumped(spec.payload))
    arms = [base.arms[i] for i in spec.arms]
    qbar = [np.asarray(base.spec.control.Qbar_diag) * (spec.qbar_scale[k] if spec.qbar_scale else 1.0)
            for k in range(m)]
    q0s = [a.initial_q for a in arms] if spec.seed_from_initial_q else None
    traj = load_trajectory(spec.traj)
    plants = noise = None
    u = spec.uncertainty
    if u is not None:
        u.check()
        if spec.mode != "alone" and u.payload_sigma > 0:
            raise ValueError("uncertainty.payload_sigma: the payload is in the arm's model only in "
                             "mode 'alone' (in 'coop' the object is a wrench)")
        steps = int(round((traj.duration if spec.duration is None else spec.duration) / spec.dt))
        # streams keyed by the description's arm index: an arm draws the same alone or in coop
        plants = [plant(robot, u, i) for i in spec.arms]
        noise = [sensor_noise(robot, u, i, steps, spec.dt) for i in spec.arms]
    return simulate_arms([robot] * m, traj, law=spec.law, plants=plants, measurement_noise=noise,
                         structure=spec.structure, obj=obj, bases=[a.base for a in arms], q0s=q0s,
                         angle_offsets=list(spec.angle_offsets) or None, ik_task=spec.ik_task,
                         Qbars=qbar, share=spec.share, dt=spec.dt, gain_period=spec.gain_period,
                         duration=spec.duration, flex_reference=spec.flex_reference)


def evaluate(spec: RunSpec) -> dict | None:
    """The sweep task: the run's summary (plain floats), or None when it diverged."""
    from .runner import single_thread_blas
    single_thread_blas()
    try:
        res = run(spec)
    except (FloatingPointError, np.linalg.LinAlgError):   # diverged, or no Riccati solution
        return None
    s = res.summary()
    s["payload"] = spec.payload
    s = {k: (float(v) if isinstance(v, (np.floating, float)) and v is not None else v) for k, v in s.items()}
    if not all(math.isfinite(e) for e in s["peak_error_mm"]):
        return None
    return s


def evaluate_full(spec: RunSpec):
    """The whole MultiRun (arrays included; picklable), for the runs a table's figures show."""
    from .runner import single_thread_blas
    single_thread_blas()
    return run(spec)
