"""Potentiometer model: joint angle -> volts (offset, gain error, seeded noise) -> millivolts for the ADC.

volts = (offset + offset_error_v) + gain * (1 + gain_error) * angle + noise, clipped to 0..AVcc.
The description's `pot = {gain, offset, noise_v}` is what the firmware is told; `gain_error`
and `offset_error_v` are the plant's own deviation from it (what a calibration must find).
The 10-bit conversion itself happens in the simulated ADC: counts = mV * 1023 / 5000.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

AVCC_MV = 5000


@dataclass(frozen=True)
class PotParams:
    gain: float               # V/rad
    offset: float             # V at angle 0
    noise_v: float = 0.0      # standard deviation of the additive noise
    gain_error: float = 0.0   # relative
    offset_error_v: float = 0.0

    @classmethod
    def from_joint(cls, joint, **errors) -> "PotParams":
        p = joint.pot
        if p is None:
            raise ValueError(f"joint {joint.name!r} has no potentiometer description")
        return cls(gain=p.gain, offset=p.offset, noise_v=p.noise_v, **errors)


def adc_counts(mv) -> np.ndarray:
    """What the firmware reads for these millivolts (AVcc = 5 V, 10 bits, as simavr converts)."""
    return (np.asarray(mv, dtype=np.int64) * 1023) // AVCC_MV


class PotBank:
    """Potentiometers of several joints, one seeded noise stream for the bank."""

    def __init__(self, params: list[PotParams], seed: int = 0):
        self.params = list(params)
        a = lambda name: np.array([getattr(p, name) for p in self.params], dtype=float)
        self.gain = a("gain") * (1.0 + a("gain_error"))
        self.offset = a("offset") + a("offset_error_v")
        self.noise = a("noise_v")
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self._block = np.zeros((0, len(self.params)))
        self._i = 0

    def _noise(self) -> np.ndarray:
        """The next noise row (drawn 1024 rows at a time: the same stream as row by row)."""
        if self._i >= len(self._block):
            self._block = self.rng.standard_normal((1024, len(self.params))) * self.noise
            self._i = 0
        self._i += 1
        return self._block[self._i - 1]

    def peek_noise(self, n: int) -> np.ndarray:
        """The next n noise rows, not yet taken (skip_noise takes them): for a plant stepped
        elsewhere (the bridge), which may use fewer. Drawn in the same blocks, so the same
        stream."""
        while len(self._block) - self._i < n:
            more = self.rng.standard_normal((1024, len(self.params))) * self.noise
            self._block = np.concatenate([self._block[self._i:], more])
            self._i = 0
        return self._block[self._i:self._i + n]

    def skip_noise(self, n: int) -> None:
        self._i += n

    def volts(self, q) -> np.ndarray:
        v = self.gain * np.asarray(q, dtype=float)
        v += self.offset
        v += self._noise()
        np.maximum(v, 0.0, out=v)
        return np.minimum(v, AVCC_MV / 1000.0, out=v)

    def millivolts(self, q) -> np.ndarray:
        v = self.volts(q)
        v *= 1000.0
        return np.rint(v, out=v).astype(np.int64)
