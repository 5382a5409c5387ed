"""C and Python text of the grid PSA law's gain (laws.GridPSALaw): constant tables in flash and
a node lookup, so the MCU evaluates G = G0[node] + sum_m z_m D[node][m] with no trig, no inverse.

On the AVR the table lives in program memory (PROGMEM, read with pgm_read_float); it must stay
below 64 KiB so that 16-bit LPM addresses reach it (checked here).
"""
from __future__ import annotations

import numpy as np

from .c_literal import c_float as _f

AVR_NEAR_FLASH = 64 * 1024


def _table(law, dtype=np.float32) -> np.ndarray:
    """[node][1 + nz][nj * nx] values: G0 then the coefficient of each z_m."""
    rows = []
    for idx, G0, D in law.all_nodes():
        rows.append(np.vstack([G0.ravel()] + [d.ravel() for d in D]))
    return np.asarray(rows, dtype=dtype)




def c_preamble(law) -> str:
    T = _table(law)
    if T.nbytes >= AVR_NEAR_FLASH - 4096:
        raise ValueError(f"{law.name}: gain table is {T.nbytes} bytes; it must stay below "
                         f"{AVR_NEAR_FLASH - 4096} (near flash): use a coarser grid")
    nodes, nm, nk = T.shape
    dims = " x ".join(map(str, law.shape))
    arrays = []
    for m in range(nm):
        # One array per coefficient: the AVR limits an object to 32 KiB.
        body = ",\n".join("  {" + ", ".join(_f(v) for v in T[n, m]) + "}" for n in range(nodes))
        what = "G0" if m == 0 else f"coefficient of z[{m - 1}]"
        arrays.append(f"/* {what} */\nstatic const float scout_law_t{m}[{nodes}][{nk}] PROGMEM = {{\n{body}\n}};")
    index = ", ".join(f"&scout_law_t{m}[0][0]" for m in range(nm))
    return f"""/* Gain tables: {nodes} nodes ({dims} grid, spacing {law.h:g} rad over x[{'], x['.join(map(str, law.select))}]),
 * per node G0 and the coefficient of each z_m, row-major {law.n} x {law.nx}: {T.nbytes} bytes in all. */
{chr(10).join(arrays)}
static const float *const scout_law_tables[{nm}] = {{{index}}};
#define SCOUT_LAW_TABLE_ROW {nk}
"""


def strides(law) -> list[int]:
    """Row-major strides of the grid (node = sum i_k stride_k), as law.all_nodes() orders them."""
    out, stride = [], 1
    for m in reversed(law.shape):
        out.insert(0, stride)
        stride *= m
    return out


def c_node_lookup(law, store) -> list[str]:
    """C lines that find the nearest node (clamped to the grid) into `node` and hand each
    selecting joint's offset from it to store(k, c_expression) -> a C statement."""
    L = []
    for k, (i, lo, size, st) in enumerate(zip(law.select, law.lo, law.shape, strides(law))):
        L += ["    {",
              f"        float f = (x[{i}] - ({_f(lo)})) * {_f(1 / law.h)} + 0.5F;",
              "        if (f < 0.0F) f = 0.0F;",
              f"        if (f > {_f(size - 1)}) f = {_f(size - 1)};",
              "        const int i = (int)f;",
              f"        node += i * {st};",
              "        " + store(k, f"x[{i}] - ({_f(lo)} + {_f(law.h)} * (float)i)"),
              "    }"]
    return L


def c_gain_lines(law) -> str:
    nsel, nz = len(law.select), len(law.zidx)
    L = ["    /* nearest grid node (clamped to the grid), then z = offsets from it and velocities */",
         "    int node = 0;", f"    float z[{nz}];"]
    L += c_node_lookup(law, lambda k, e: f"z[{k}] = {e};")
    for k, i in enumerate(law.zidx[nsel:]):
        L.append(f"    z[{nsel + k}] = x[{i}];")
    L += ["    for (int k = 0; k < SCOUT_LAW_NJ * SCOUT_LAW_NX; k++) {",
          "        const int at = node * SCOUT_LAW_TABLE_ROW + k;",
          "        float a = SCOUT_TABLE_READ(scout_law_tables[0] + at);",
          f"        for (int m = 0; m < {nz}; m++)",
          "            a += z[m] * SCOUT_TABLE_READ(scout_law_tables[m + 1] + at);",
          "        G[k / SCOUT_LAW_NX][k % SCOUT_LAW_NX] = a;",
          "    }"]
    return "\n".join(L)


def py_preamble(law) -> str:
    T = _table(law, np.float64)
    rows = ",\n".join("    [" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in node) + "]"
                      for node in T)
    return f"TABLE = [\n{rows}\n]\n"


def py_gain_lines(law) -> str:
    """Python mirror of c_gain_lines (float64 tables; the C unit holds them rounded to float32)."""
    nsel = len(law.select)
    L = ["    node = 0", "    z = []"]
    for i, lo, size, st in zip(law.select, law.lo, law.shape, strides(law)):
        L += [f"    f = min(max((x[{i}] - ({float(lo)!r})) * {1 / law.h!r} + 0.5, 0.0), {float(size - 1)!r})",
              "    i = int(f)",
              f"    node += i * {st}",
              f"    z.append(x[{i}] - ({float(lo)!r} + {law.h!r} * i))"]
    L += [f"    z += [x[k] for k in {law.zidx[nsel:]!r}]",
          "    T = TABLE[node]",
          "    flat = [T[0][k] + sum(z[m] * T[m + 1][k] for m in range(len(z))) for k in range(NJ * NX)]",
          "    G = [flat[j * NX:(j + 1) * NX] for j in range(NJ)]"]
    return "\n".join(L)
