"""The viscous + Stribeck friction b_Coulomb(qd) of the emitted laws, as a table each C and Python
unit carries: sgn(v) [bd + (bs - bd) exp(-|v|/eps)] sampled every eps/4 over |v| <= 8 eps and
interpolated linearly. One table per distinct (bd, bs, eps) of the robot's joints.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from .c_literal import c_float

# Constant tables live in flash on the AVR (8 KiB of RAM), plain arrays elsewhere.
C_FLASH = """#ifdef __AVR__
#include <avr/pgmspace.h>   /* PROGMEM, pgm_read_float, pgm_read_word: tables stay in flash */
#define SCOUT_TABLE_READ(p) pgm_read_float(p)
#define SCOUT_TABLE_WORD(p) ((int16_t)pgm_read_word(p))
#else
#define PROGMEM
#define SCOUT_TABLE_READ(p) (*(p))
#define SCOUT_TABLE_WORD(p) (*(p))
#endif"""


COULOMB_POINTS = 33        # table over |v| in [0, 8 eps]: linear-interpolation error < 5e-5 N m here


def coulomb_groups(robot) -> list[tuple[float, float, float]]:
    """Distinct (bd, bs, eps) friction laws of the joints (one table each)."""
    out = []
    for j in range(robot.n):
        key = (float(robot.bd[j]), float(robot.bs[j]), float(robot.eps[j]))
        if key not in out:
            out.append(key)
    return out


def coulomb_calls(robot, qd):
    """b_Coulomb(qd) = sgn(qd) [bd + (bs - bd) exp(-|qd|/eps)] as a call of the unit's table
    helper scout_coulomb_k (expf costs ~2 300 cycles on the AVR; the table ~600)."""
    groups = coulomb_groups(robot)
    out = []
    for j in range(robot.n):
        key = (float(robot.bd[j]), float(robot.bs[j]), float(robot.eps[j]))
        out.append(sp.Function(f"scout_coulomb_{groups.index(key)}")(qd[j]))
    return out


def coulomb_c(robot) -> str:
    L = []
    for k, (bd, bs, eps) in enumerate(coulomb_groups(robot)):
        vals = [bd + (bs - bd) * np.exp(-i / 4.0) for i in range(COULOMB_POINTS)]
        L.append(f"""/* sgn(v) [{bd:g} + ({bs - bd:g}) exp(-|v|/{eps:g})]: linear interpolation over |v| in
 * [0, {8 * eps:g}] (step eps/4); beyond, the exponential is below 3.4e-4 of its amplitude. */
static const float scout_coulomb_tab{k}[{COULOMB_POINTS}] PROGMEM = {{{", ".join(c_float(v) for v in vals)}}};
static float scout_coulomb_{k}(float v)
{{
    if (v == 0.0F) return 0.0F;
    const float a = (v > 0.0F ? v : -v) * {c_float(4.0 / eps)};
    float m;
    if (a >= {c_float(COULOMB_POINTS - 1)}) {{
        m = SCOUT_TABLE_READ(&scout_coulomb_tab{k}[{COULOMB_POINTS - 1}]);
    }} else {{
        const int i = (int)a;
        const float m0 = SCOUT_TABLE_READ(&scout_coulomb_tab{k}[i]);
        m = m0 + (a - (float)i) * (SCOUT_TABLE_READ(&scout_coulomb_tab{k}[i + 1]) - m0);
    }}
    return v > 0.0F ? m : -m;
}}""")
    return C_FLASH + "\n\n" + "\n".join(L)


def coulomb_py(robot) -> str:
    L = []
    for k, (bd, bs, eps) in enumerate(coulomb_groups(robot)):
        vals = [float(np.float32(bd + (bs - bd) * np.exp(-i / 4.0))) for i in range(COULOMB_POINTS)]
        L.append(f"""_COULOMB_TAB{k} = {vals!r}


def scout_coulomb_{k}(v):
    if v == 0.0:
        return 0.0
    a = abs(v) * {4.0 / eps!r}
    if a >= {float(COULOMB_POINTS - 1)!r}:
        m = _COULOMB_TAB{k}[-1]
    else:
        i = int(a)
        m = _COULOMB_TAB{k}[i] + (a - i) * (_COULOMB_TAB{k}[i + 1] - _COULOMB_TAB{k}[i])
    return m if v > 0.0 else -m
""")
    return "\n".join(L)


class CoulombCallPrinting:
    """For a sympy printer: the table helper's call printed as it is (C and Python alike)."""

    def _print_Function(self, e):
        if e.func.__name__.startswith("scout_coulomb_"):
            return f"{e.func.__name__}({self._print(e.args[0])})"
        return super()._print_Function(e)
