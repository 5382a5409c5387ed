"""What the simulated arms carry: one form from `scout-host run --load` to the plant.

Either each simulated arm holds its own point mass at its end effector (lumped into that arm's
model), or all of them hold one object through a grasp (the simulator's grasp model, hil_sim/scout_hil/grasp.py: stiff
spring-dampers at each end effector), which is how two arms carry a shared load."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Payload:
    per_arm: tuple[float, ...] = ()     # kg at each simulated arm's end effector; () = none
    held: float | None = None           # kg of one object every simulated arm holds

    def __post_init__(self):
        if self.held is not None and self.per_arm:
            raise ValueError("a payload is either point masses per arm or one held object")
        for kg in self.per_arm + (() if self.held is None else (self.held,)):
            if not kg >= 0.0:
                raise ValueError(f"payload {kg!r} kg: must be a number >= 0")

    @classmethod
    def point_masses(cls, *kg: float) -> Payload:
        """Each simulated arm its own point mass (one number: the same for every arm)."""
        return cls(per_arm=tuple(float(k) for k in kg))

    @classmethod
    def held_object(cls, kg: float) -> Payload:
        return cls(held=float(kg))

    @classmethod
    def for_arms(cls, kg: float, active) -> Payload:
        """A run's load: an arm running alone carries it as a point mass, arms running together
        hold it as one object; idle arms carry nothing."""
        active = [bool(a) for a in active]
        if kg > 0 and sum(active) > 1:
            return cls.held_object(kg)
        return cls.point_masses(*(kg if a else 0.0 for a in active))

    @property
    def grasped(self) -> bool:
        return self.held is not None

    def masses(self, simulated: list[int], n_desc: int) -> list[float]:
        """kg lumped into the model of each simulated arm (description indices `simulated` of
        `n_desc` arms): one number for every arm, one per simulated arm, or one per arm of the
        description; 0 for a held object."""
        if self.grasped or not self.per_arm:
            return [0.0] * len(simulated)
        if len(self.per_arm) == 1:
            return [self.per_arm[0]] * len(simulated)
        if len(self.per_arm) == len(simulated):
            return list(self.per_arm)
        if len(self.per_arm) == n_desc:
            return [self.per_arm[i] for i in simulated]
        raise ValueError(f"one payload per simulated arm ({len(simulated)}), got "
                         f"{len(self.per_arm)}")

    def describe(self) -> str:
        if self.grasped:
            return f"both arms holding {self.held:g} kg (grasp model)"
        if any(self.per_arm):
            return "payload " + " / ".join(f"{p:g}" for p in self.per_arm) + " kg"
        return "no payload"


NONE = Payload()
