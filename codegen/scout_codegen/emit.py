"""Emit a control law (PSA of order N, or the closed form) as a straight-line C99 unit and as Python.

The law is first built as one Program (program.py) from the shared symbolic model; C and Python
are two printings of that same program, so they cannot drift. The C unit uses float
arithmetic, no allocation, and only sinf/cosf/sqrtf/expf from libm:

    void scout_law_gain(const float x[NX], float G[NJ][NX]);
    void scout_law_control(const float x[NX], const float xdes[NX], float u[NJ]);
        u = -G(x) (x - xdes) + g(q) + b_Coulomb(qd_des)      (N m)

x = [q; qd] (rad, rad/s) of one arm in the model's joint angles, xdes the desired state.
Every unit also has the firmware's integer entry point scout_law_control_q (emit_units.py).
"""
from __future__ import annotations

# the stages, one module each: lowering to a program, its C and Python printings
from .emit_c_unit import emit_c
from .emit_coulomb import COULOMB_POINTS
from .emit_py import emit_python
from .law_program import LawProgram, build_program, description_digest, law_op_counts

__all__ = ["COULOMB_POINTS", "LawProgram", "build_program", "description_digest", "emit_c",
           "emit_python", "law_op_counts"]
