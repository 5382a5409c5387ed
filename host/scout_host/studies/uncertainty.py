"""Monte-Carlo uncertainty of one run: sensor noise on the state the law measures, and a plant
whose parameters differ from the description the law (and planner, and load sharing) use.

Everything is drawn from the seed, so a run is the same wherever it runs (inline, the process
pool, a Dask worker) and at every payload of a DLCC search (common random numbers):
  parameters:  numpy.random.default_rng([seed, 0, arm]).standard_normal((4, n)) = z; the plant's
               link i mass is scaled by 1 + mass_sigma z[0, i], its inertia by 1 + inertia_sigma
               z[1, i], joint j's friction coefficients by 1 + friction_sigma z[2, j], the payload
               by 1 + payload_sigma z[3, 0] (z clipped to +-3, so a sigma <= 0.3 keeps every
               scale positive). The plant is model.perturbed_robot: the perturbed description's
               own model.
  noise:       default_rng([seed, 1, arm]).standard_normal((steps + 1, n)) = w; angle noise
               n_q = sigma_q w with sigma_q,j = noise_scale * noise_v,j / |gain_j| / sqrt(oversample)
               (the description's potentiometer noise, averaged over the firmware's
               ADC_OVERSAMPLE = 4 conversions); velocity noise n_qd = est(n_q), the firmware's
               filtered-difference estimator (firmware/src/core/estimator.c, time constant
               vel_tau) applied to the angle noise. The estimator is linear, so its output on the
               measured angle is est(q) + est(n_q); we keep the noise part and leave out est(q)'s
               lag (the 1 ms torque loop of these studies, with poles near 200 rad/s, is not the
               firmware's servo-speed regime). ADC quantisation is not modelled.
Both are linear in their sigmas for a fixed seed, which the tests use (noise scaling).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scout_model.model import perturbed_robot


@dataclass(frozen=True)
class Uncertainty:
    seed: int
    noise_scale: float = 0.0      # x the description's potentiometer noise
    vel_tau: float = 0.02         # s: the firmware's velocity filter (param VEL_TAU_MS = 20)
    oversample: int = 4           # ADC conversions averaged per reading (firmware ADC_OVERSAMPLE)
    mass_sigma: float = 0.0       # relative standard deviations of the plant's parameters
    inertia_sigma: float = 0.0
    friction_sigma: float = 0.0
    payload_sigma: float = 0.0

    def check(self) -> None:
        for name in ("mass_sigma", "inertia_sigma", "friction_sigma", "payload_sigma"):
            v = getattr(self, name)
            if not 0.0 <= v <= 0.3:
                raise ValueError(f"uncertainty.{name}: must be in [0, 0.3] (3 sigma keeps scales "
                                 f"positive), got {v}")
        if self.noise_scale < 0 or self.vel_tau < 0 or self.oversample < 1:
            raise ValueError(f"uncertainty: noise_scale >= 0, vel_tau >= 0, oversample >= 1 "
                             f"(got {self.noise_scale}, {self.vel_tau}, {self.oversample})")


def parameter_scales(u: Uncertainty, n: int, arm: int) -> dict:
    """The plant's scale factors for arm index `arm` (see the module doc)."""
    z = np.clip(np.random.default_rng([u.seed, 0, arm]).standard_normal((4, n)), -3.0, 3.0)
    return {"mass": 1.0 + u.mass_sigma * z[0], "inertia": 1.0 + u.inertia_sigma * z[1],
            "friction": 1.0 + u.friction_sigma * z[2], "payload": 1.0 + u.payload_sigma * z[3, 0]}


def plant(robot, u: Uncertainty, arm: int):
    """The perturbed plant of `robot` (its payload the law's, times the payload scale)."""
    s = parameter_scales(u, robot.n, arm)
    return perturbed_robot(robot, s["mass"], s["inertia"], s["friction"],
                           payload=robot.payload * s["payload"])


def angle_sigma(robot, u: Uncertainty) -> np.ndarray:
    """Per joint standard deviation (rad) of one angle reading."""
    pots = [j.pot for j in robot.joints]
    if any(p is None for p in pots):
        missing = next(j.name for j in robot.joints if j.pot is None)
        raise ValueError(f"{robot.spec.path}: joint {missing!r} has no pot (noise_v): sensor noise "
                         "needs the potentiometer description")
    return u.noise_scale * np.array([p.noise_v / abs(p.gain) for p in pots]) / np.sqrt(u.oversample)


def velocity_estimate(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """The firmware's estimator on samples x (K, n): first sample primes (0), then
    v += alpha ((x_k - x_k-1) / dt - v), alpha = dt / (tau + dt) (1 for tau = 0)."""
    a = 1.0 if tau <= 0 else dt / (tau + dt)
    v = np.zeros_like(x)
    for k in range(1, len(x)):
        v[k] = v[k - 1] + a * ((x[k] - x[k - 1]) / dt - v[k - 1])
    return v


def sensor_noise(robot, u: Uncertainty, arm: int, steps: int, dt: float) -> np.ndarray:
    """(steps + 1, 2n) noise on [q; qd] of a rigid arm (see the module doc)."""
    if robot.flexible is not None:
        raise ValueError(f"{robot.name}: sensor noise is modelled for rigid joints only")
    w = np.random.default_rng([u.seed, 1, arm]).standard_normal((steps + 1, robot.n))
    nq = w * angle_sigma(robot, u)
    return np.hstack([nq, velocity_estimate(nq, dt, u.vel_tau)])
