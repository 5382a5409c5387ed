"""The plant's compiled back end: plant_rhs.c and plant_tick.c (plant_t declared once in
plant.h) built into the model cache directory and loaded with ctypes; a whole step in one call.
scout-bridge loads the same library to step the plant itself (PROTOCOL.md "PLANT and RUN")."""

from __future__ import annotations

import numpy as np

class CompiledPlant:
    """plant_rhs.c and plant_tick.c loaded with ctypes: a whole step in one call (the held arms,
    the RK4 stages, each stage's servo loops, stops, grasp and scout_model's compiled qdd). The
    same library and plant_t are what scout-bridge steps when it runs the plant itself
    (sim.HilSim.run_ticks)."""

    MAX_CH, MAX_ARMS, MAX_N = 16, 4, 8

    def __init__(self, plant: "Plant", robot):
        import ctypes

        from scout_model.compiled import compiled_dynamics
        lib = _build_rhs()
        A, n, N = plant.A, plant.n, plant.N
        if N > self.MAX_CH or A > self.MAX_ARMS or n > self.MAX_N:
            raise ValueError("plant_rhs.c handles at most 4 arms, 8 joints each, 16 channels")
        if plant.coupling is not None and not hasattr(plant.coupling, "K"):
            raise ValueError("the compiled plant knows the GraspedObject coupling only: use "
                             "model_eval='stage' for another coupling")
        C, D = self.MAX_CH, ctypes.c_double
        fields = [("A", ctypes.c_int), ("n", ctypes.c_int), ("N", ctypes.c_int),
                  ("flexible", ctypes.c_int), ("grasp", ctypes.c_int), ("any_held", ctypes.c_int),
                  ("nx", ctypes.c_int), ("accel", ctypes.c_void_p), ("kin", ctypes.c_void_p),
                  ("payload", D * self.MAX_ARMS), ("base", D * (3 * self.MAX_ARMS))]
        fields += [(f, D * C) for f in ("target", "band", "k", "c", "slope", "stall", "mode",
                                        "driving", "stop_lo", "stop_hi")]
        fields += [("k_stop", D), ("d_stop", D), ("k_flex", D * C), ("j_rotor", D * C),
                   ("free", D * C), ("m", D), ("g", D * 3), ("K", D), ("D", D),
                   ("r", D * (3 * self.MAX_ARMS)), ("x", D * (4 * C + 6)), ("xdot", D * (4 * C + 6)),
                   ("tau_servo", D * C), ("F", D * (3 * self.MAX_ARMS))]
        fields += [(f, D * C) for f in ("vlo", "vhi", "a0", "p0", "rpu", "pulse_us", "ever",
                                        "pot_gain", "pot_offset", "q_all")]
        fields += [("ch", ctypes.c_int * C), ("n_adc", ctypes.c_int), ("t", D)]
        S = type("plant_t", (ctypes.Structure,), {"_fields_": fields})
        lib.plant_size.restype = ctypes.c_size_t
        if lib.plant_size() != ctypes.sizeof(S):
            raise RuntimeError(f"plant_t is {lib.plant_size()} bytes in C, {ctypes.sizeof(S)} "
                               "in plant.py: the two declarations differ")
        P = S()
        self.P = P
        P.A, P.n, P.N, P.flexible = A, n, N, int(plant.flexible)
        key = (robot.name, robot.spec.digest)
        if key not in _DYN:                 # compiled_dynamics prints the model (sympy) first
            _DYN[key] = compiled_dynamics(robot)
        self._dyn = _DYN[key]
        P.accel = ctypes.cast(self._dyn._lib.scout_accel_many, ctypes.c_void_p).value
        v = lambda name: np.ctypeslib.as_array(getattr(P, name))
        self.v = v
        v("payload")[:A] = plant.payloads
        v("base")[:3 * A] = np.concatenate([a.base for a in plant.arms])
        s = plant.servos
        for name, val in (("band", s.band), ("k", s.k), ("c", s.c), ("slope", s.slope),
                          ("stall", s.stall), ("mode", s.mode), ("stop_lo", plant.stop_lo),
                          ("stop_hi", plant.stop_hi), ("vlo", s._vlo), ("vhi", s._vhi),
                          ("a0", s._a0), ("p0", s._p0), ("rpu", s.rpu)):
            v(name)[:N] = val
        P.k_stop, P.d_stop = plant.k_stop, plant.d_stop
        if plant.flexible:
            v("k_flex")[:N] = plant.k_flex
            v("j_rotor")[:N] = plant.j_rotor
        cp = plant.coupling
        if cp is not None:
            from .kin import Kinematics
            self._kin = Kinematics(robot, [a.base for a in plant.arms])
            P.kin = ctypes.cast(self._kin._fn, ctypes.c_void_p).value
            P.grasp = 1
            P.m, P.K, P.D = cp.m, cp.K, cp.D
            v("g")[:] = cp.g
            v("r")[:3 * A] = np.asarray(cp.r).ravel()
        nx = plant.nx_arm + len(plant.xo)
        P.nx = nx
        self._Fv = v("F")[:3 * A]
        self.A = A
        fn = lib.plant_rhs
        fn.argtypes = [ctypes.c_void_p]
        fn.restype = ctypes.c_int
        self._fn = fn
        self._step = lib.plant_step
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_int]
        self._step.restype = ctypes.c_int
        self._ref = ctypes.addressof(P)
        self.lib = lib
        self._xall = v("x")[:nx]
        self._sv = {f: v(f)[:N] for f in ("target", "driving", "ever")}

    @property
    def F(self) -> np.ndarray:
        return self._Fv.reshape(self.A, 3)

    def libraries(self) -> tuple[str, str, str]:
        """The files of the plant's, the model's and the kinematics' libraries ("" for none)."""
        kin = getattr(self, "_kin", None)
        return self.lib._name, self._dyn._lib._name, kin.path if kin is not None else ""

    def blob(self, pots, q_all, ch) -> bytes:
        """plant_t as bytes, with the pots of every ADC channel (PotBank), the start pose of
        the channels not simulated and the channel of each servo: what scout-bridge steps."""
        import ctypes
        n = len(q_all)
        v, P = self.v, self.P
        v("pot_gain")[:n] = pots.gain
        v("pot_offset")[:n] = pots.offset
        v("q_all")[:n] = q_all
        v("ch")[:len(ch)] = ch
        P.n_adc = n
        return ctypes.string_at(ctypes.addressof(P), ctypes.sizeof(P))

    @staticmethod
    def state(plant: "Plant") -> np.ndarray:
        """The state a RUN carries (PROTOCOL.md): x, t, the servos' target, driving, last
        pulse, ever driven."""
        s = plant.servos
        return np.concatenate([plant.x, [plant.t], s.target, s.driving, s.pulse_us,
                               s.ever_driven])

    @staticmethod
    def set_state(plant: "Plant", v: np.ndarray) -> int:
        """state() (and the grasp force after it) back from a RUN_REPLY; returns the count of
        values taken."""
        nx, N, s = plant.nx_arm + len(plant.xo), plant.N, plant.servos
        plant._set_x(v[:nx].copy())
        plant.t = float(v[nx])
        o = nx + 1
        s.target = v[o:o + N].copy()
        s.driving = v[o + N:o + 2 * N] != 0.0
        s.pulse_us = v[o + 2 * N:o + 3 * N].copy()
        s.ever_driven = v[o + 3 * N:o + 4 * N] != 0.0
        o += 4 * N
        if plant.coupling is not None:
            plant.F = v[o:o + 3 * plant.A].reshape(plant.A, 3).copy()
        return o + 3 * plant.A

    def step(self, plant: "Plant", dt: float, substeps: int) -> None:
        """Plant.step in one call of plant_tick.c's plant_step (the same bits as rk4_step over
        plant_rhs, the way step() did it stage by stage)."""
        sv, s = self._sv, plant.servos
        self._xall[:] = plant.x
        self.P.t = plant.t
        sv["target"][:] = s.target
        sv["driving"][:] = s.driving
        sv["ever"][:] = s.ever_driven
        if self._step(self._ref, dt, substeps):
            raise FloatingPointError("mass matrix not positive definite")
        plant._set_x(self._xall.copy())
        plant.t = self.P.t
        if plant.coupling is not None:
            plant.F = self.F.copy()


_RHS_LIB = None
_DYN: dict = {}


def _build_rhs():
    """plant_rhs.c compiled into the model cache directory (keyed by its hash), loaded once."""
    global _RHS_LIB
    if _RHS_LIB is not None:
        return _RHS_LIB
    from pathlib import Path

    from scout_model.compiled import shared_library
    here = Path(__file__).parent
    # one translation unit: the header in front, the units' own #include of it dropped (the
    # cache key is the hash of this text, so a change of the header rebuilds the library)
    units = ((here / f).read_text().replace('#include "plant.h"', "")
             for f in ("plant_rhs.c", "plant_tick.c"))
    src = (here / "plant.h").read_text() + "".join(units)
    _RHS_LIB = shared_library("plant-rhs", src, ("-Wall", "-Wextra", "-Werror",
                                                 "-ffp-contract=off"))
    return _RHS_LIB
