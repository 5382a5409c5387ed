"""Fixed-point C (and its Python mirror) of the grid PSA law's feedback, for the AVR's 8x8
hardware multiplier: the gain is never formed in float.

Per node the feedback is a bilinear form in z (offsets from the node, velocities) and the
tracking error e:  u_fb,j = -sum_m sum_i zeta'_m B[j][m][i] e_i, zeta'_0 = 1, B[j][0] = G0,
B[j][m] = D_(m-1) (laws.GridPSALaw). In integers, with fixed ranges r_m (z) and rho_i (e):
  zeta_m = z_m / r_m, eps_i = e_i / rho_i          Q15 (clamped to +-1)
  w_mi   = (zeta_m eps_i) >> 16 (w_0i = eps_i >> 1) Q15 / 2
  acc_j  = sum_mi w_mi beta_jmi                     Q29 in int32
  u_fb,j = -Lambda_j acc_j / 2^29,   beta_jmi = B_jmi r_m rho_i / Lambda_j in Q15,
with Lambda_j = max over nodes of sum_mi |B_jmi r_m rho_i|, so acc never overflows int32
(|acc| <= 32767^2 < 2^31). Errors beyond the ranges clamp: the feedback saturates there, far
above any actuator's bound (position range 0.5 rad times a gain of ~100 N m/rad).
Only the (j, m, i) that are non-zero at some node are stored and multiplied (used_terms).
Two entry points share the tables: scout_law_feedback (float x, e: scout_law_gain and the float
scout_law_control, mirrored in Python) and scout_law_feedback_q (the firmware's, from integer
units through Q8 multipliers whose effective ranges are the r, rho above; emit_units.py).
"""
from __future__ import annotations

import numpy as np

from .emit_table import c_node_lookup, strides as grid_strides
from .emit_units import ACC_FRAC, QD_UNITS, Q_UNITS, scale_q8, shift_for
from .c_literal import c_float as _f

AVR_OBJECT_MAX = 32767          # bytes: avr-gcc's largest object
E_POS_RANGE = 0.5               # rad, tracking-error range of the Q15 encoding
VEL_RANGE = 8.0                 # rad/s: velocities and velocity errors (above no-load speeds)


def int_scales(law):
    """Q8 multipliers of the integer entry point (units -> Q15): (z per unit [nm - 1],
    e per unit [nx]). Rounded down, so the effective ranges are never below the nominal ones."""
    nsel = len(law.select)
    kz = [scale_q8(32767 / (law.h / 2 * Q_UNITS))] * nsel + \
         [scale_q8(32767 / (VEL_RANGE * QD_UNITS))] * (len(law.zidx) - nsel)
    ke = [scale_q8(32767 / (E_POS_RANGE * Q_UNITS))] * law.n + [scale_q8(32767 / (VEL_RANGE * QD_UNITS))] * law.n
    return kz, ke


def ranges(law):
    """(r [nm], rho [nx]) in rad and rad/s: the values that a Q15 code of 32767 stands for, as
    the integer multipliers realise them (the float entry point uses the same ranges)."""
    kz, ke = int_scales(law)
    units = [Q_UNITS] * law.n + [QD_UNITS] * law.n
    r = np.array([1.0] + [32767 * 256 / k / units[i] for k, i in zip(kz, law.zidx)])
    rho = np.array([32767 * 256 / k / u for k, u in zip(ke, units)])
    return r, rho


def quantise(law):
    """(beta int16 [node][nj][nm][nx], Lambda [nj], r [nm], rho [nx])."""
    r, rho = ranges(law)
    r, rho = [float(v) for v in r], [float(v) for v in rho]
    nodes = law.all_nodes()
    B = np.array([np.concatenate([G0[:, None, :], np.transpose(D, (1, 0, 2))], axis=1)
                  for _, G0, D in nodes])                     # [node][j][m][i]
    C = B * np.array(r)[None, None, :, None] * np.array(rho)[None, None, None, :]
    lam = np.abs(C).sum(axis=(2, 3)).max(axis=0)               # [j]
    beta = np.rint(C / lam[None, :, None, None] * 32767).astype(np.int16)
    return beta, lam, r, rho


def used_terms(law) -> list[tuple[int, int, int]]:
    """(j, m, i) of every coefficient that is non-zero at some node, in table order. Most are
    zero at every node (dA, dB live in the lower blocks and depend on few entries): 28 of 108
    for scout3, so the MCU multiplies only those. The order is by product (m, i), then joint j:
    each w_mi is formed once and taken at once into every sum that uses it, so the code holds
    one product and the three sums at a time instead of every product (the AVR's registers)."""
    beta = quantise(law)[0]
    nz = np.any(beta != 0, axis=0)
    return sorted((tuple(int(v) for v in t) for t in zip(*np.nonzero(nz))),
                  key=lambda t: (t[1], t[2], t[0]))


def _chunk(law) -> int:
    """Nodes per table object (avr-gcc objects stay below 32 KiB)."""
    return max(1, AVR_OBJECT_MAX // (len(used_terms(law)) * 2))


def c_preamble(law) -> str:
    beta, lam, r, rho = quantise(law)
    terms = used_terms(law)
    nodes = beta.shape[0]
    per = len(terms)
    packed = np.array([[b[t] for t in terms] for b in beta], dtype=np.int16)
    chunk = _chunk(law)
    arrays, index = [], []
    for c0 in range(0, nodes, chunk):
        part = packed[c0:c0 + chunk]
        body = ",\n".join("  {" + ", ".join(str(int(v)) for v in row) + "}" for row in part)
        arrays.append(f"static const int16_t scout_law_b{c0 // chunk}[{len(part)}][{per}] PROGMEM = {{\n{body}\n}};")
        index.append(f"&scout_law_b{c0 // chunk}[0][0]")
    return f"""/* Q15 bilinear-form tables of the feedback, {nodes} nodes x the {per} coefficients (of
 * {beta[0].size} [j][m][i]) that are non-zero somewhere, {packed.nbytes} bytes, in chunks of {chunk}
 * nodes (avr-gcc objects stay below 32 KiB). */
{chr(10).join(arrays)}
static const int16_t *const scout_law_chunks[{len(index)}] = {{{", ".join(index)}}};
#define SCOUT_LAW_CHUNK {chunk}
#define SCOUT_LAW_NODE_WORDS {per}
#define SCOUT_LAW_NM {len(r)}
static const float scout_law_lambda[SCOUT_LAW_NJ] = {{{", ".join(_f(v * 2.0 ** -29) for v in lam)}}};
static const float scout_law_inv_r[SCOUT_LAW_NM] = {{{", ".join(_f(32767 / v) for v in r)}}};
static const float scout_law_inv_rho[SCOUT_LAW_NX] = {{{", ".join(_f(32767 / v) for v in rho)}}};

/* v (already in Q15 units) rounded to nearest (ties to even) and saturated to +-32767, on the
 * float's bits: adding 1.5 * 2^23 leaves round(v) in the low mantissa bits for |v| < 2^22, so
 * there is no libgcc float->int call and no float compare (~300 cycles less on the AVR). */
static int16_t scout_q15(float v)
{{
    union {{ float f; uint32_t u; }} b = {{ v }};
    if ((b.u & 0x7FFFFFFFUL) >= 0x46FFFE00UL)      /* |v| >= 32767, inf or NaN: saturate */
        return (b.u & 0x80000000UL) ? -32767 : 32767;
    b.f = v + 12582912.0F;
    return (int16_t)(uint16_t)(b.u & 0xFFFFUL);
}}

{C_MAC}
"""


def c_feedback(law) -> str:
    """static void scout_law_feedback(x, e, ufb): ufb = G(x) e (the caller negates)."""
    nsel = len(law.select)
    L = ["static void scout_law_feedback(const float x[SCOUT_LAW_NX], const float e[SCOUT_LAW_NX],",
         "                               float ufb[SCOUT_LAW_NJ])", "{",
         "    int node = 0;", "    int16_t zq[SCOUT_LAW_NM];", "    int16_t eq[SCOUT_LAW_NX];",
         "    zq[0] = 0;   /* unused: the constant term takes eps directly */"]
    L += c_node_lookup(law, lambda k, e: f"zq[{k + 1}] = scout_q15(({e}) * scout_law_inv_r[{k + 1}]);")
    for k, i in enumerate(law.zidx[nsel:]):
        L.append(f"    zq[{nsel + 1 + k}] = scout_q15(x[{i}] * scout_law_inv_r[{nsel + 1 + k}]);")
    L += ["    for (int i = 0; i < SCOUT_LAW_NX; i++) eq[i] = scout_q15(e[i] * scout_law_inv_rho[i]);"]
    L += _c_products(law)
    L += [f"    ufb[{j}] = scout_law_lambda[{j}] * (float)acc{j};" for j in range(law.n)] + ["}"]
    return "\n".join(L)


def _c_products(law) -> list[str]:
    """acc{j} = sum over the used (j, m, i) of w_mi beta_jmi, straight-line: w_0i = eps_i / 2,
    w_mi = zeta_m eps_i / 2 in Q15 (the high word of the product; lambda carries the factor 2),
    each product formed once and added at once to the sums that use it, the table read in
    order (used_terms)."""
    terms = used_terms(law)
    if len(quantise(law)[0]) <= _chunk(law):    # one chunk: no division by the chunk size
        L = ["    const int16_t *b = scout_law_chunks[0] + node * SCOUT_LAW_NODE_WORDS;"]
    else:
        L = ["    const int16_t *b = scout_law_chunks[node / SCOUT_LAW_CHUNK]",
             "                       + (node % SCOUT_LAW_CHUNK) * SCOUT_LAW_NODE_WORDS;"]
    L.append("    " + "; ".join(f"int32_t acc{j} = 0" for j in range(law.n)) + ";")
    L.append("    int16_t w;")
    cur = None
    for j, m, i in terms:
        if (m, i) != cur:
            cur = (m, i)
            L.append(f"    w = {f'(int16_t)(eq[{i}] >> 1)' if m == 0 else f'scout_mulhi(zq[{m}], eq[{i}])'};")
        L.append(f"    acc{j} = scout_mac(acc{j}, w, scout_table_next(&b));")
    return L


C_MAC = r"""/* 16 x 16 -> 32 signed products on the AVR's hardware multiplier, inline (the libgcc call,
 * its register moves and a memory accumulator cost three times as much; always_inline: -Os
 * would call it, ~10 cycles more per product, 1.8 k per update of both arms for 2 KB of flash);
 * portable C elsewhere.
 * a * b = aH bH 2^16 + (aH bL + aL bH) 2^8 + aL bL, aH, bH signed: MULS/MULSU/MUL, and after
 * each mixed product C holds its sign bit, which SBC extends into the top byte. */
#ifdef __AVR__
static inline __attribute__((always_inline)) int32_t scout_mac(int32_t acc, int16_t a, int16_t b)
{
    uint8_t z;
    __asm__("clr %[z]\n\t"
            "muls %B[a], %B[b]\n\t" "add %C[s], r0\n\t" "adc %D[s], r1\n\t"
            "mul %A[a], %A[b]\n\t" "add %A[s], r0\n\t" "adc %B[s], r1\n\t"
            "adc %C[s], %[z]\n\t" "adc %D[s], %[z]\n\t"
            "mulsu %B[a], %A[b]\n\t" "sbc %D[s], %[z]\n\t"
            "add %B[s], r0\n\t" "adc %C[s], r1\n\t" "adc %D[s], %[z]\n\t"
            "mulsu %B[b], %A[a]\n\t" "sbc %D[s], %[z]\n\t"
            "add %B[s], r0\n\t" "adc %C[s], r1\n\t" "adc %D[s], %[z]\n\t"
            "clr r1"
            : [s] "+r"(acc), [z] "=&r"(z)
            : [a] "a"(a), [b] "a"(b)
            : "r0");
    return acc;
}
/* (a * b) >> 16, exact (arithmetic shift) */
static inline __attribute__((always_inline)) int16_t scout_mulhi(int16_t a, int16_t b)
{
    return (int16_t)(scout_mac(0, a, b) >> 16);
}
/* (a * b) >> 16 unsigned, exact: the low word's high byte only carries (no libgcc call) */
static inline __attribute__((always_inline)) uint16_t scout_mulhu(uint16_t a, uint16_t b)
{
    uint16_t r;
    uint8_t t, z;
    __asm__("clr %[z]\n\t"
            "mul %B[a], %B[b]\n\t" "movw %A[r], r0\n\t"
            "mul %A[a], %A[b]\n\t" "mov %[t], r1\n\t"
            "mul %B[a], %A[b]\n\t" "add %[t], r0\n\t" "adc %A[r], r1\n\t" "adc %B[r], %[z]\n\t"
            "mul %A[a], %B[b]\n\t" "add %[t], r0\n\t" "adc %A[r], r1\n\t" "adc %B[r], %[z]\n\t"
            "clr r1"
            : [r] "=&r"(r), [t] "=&r"(t), [z] "=&r"(z)
            : [a] "r"(a), [b] "r"(b)
            : "r0");
    return r;
}
/* the next table word, the pointer advanced (LPM Z+; tables lie in the first 64 KiB) */
static inline __attribute__((always_inline)) int16_t scout_table_next(const int16_t **p)
{
    int16_t v;
    __asm__("lpm %A[v], Z+\n\t" "lpm %B[v], Z+" : [v] "=r"(v), "+z"(*p));
    return v;
}
#else
static inline int32_t scout_mac(int32_t acc, int16_t a, int16_t b) { return acc + (int32_t)a * b; }
static inline int16_t scout_mulhi(int16_t a, int16_t b) { return (int16_t)(((int32_t)a * b) >> 16); }
static inline uint16_t scout_mulhu(uint16_t a, uint16_t b) { return (uint16_t)(((uint32_t)a * b) >> 16); }
static inline int16_t scout_table_next(const int16_t **p) { return *(*p)++; }
#endif"""


C_Q15_Q8 = r"""/* v * k / 256 rounded half up and saturated to +-32767, for v within +-32767 and 0 < k < 2^15:
 * a Q8 multiplier turns a value in link units into its Q15 code with one 16x16 multiply. The
 * quotient is bytes 1..2 of v k + 128, in range exactly when byte 3 is the sign extension of
 * byte 2 (and then -32768 becomes -32767). On the AVR inline assembler: the product's four
 * partial products straight into those bytes, the rounding bit from byte 0's top bit, and the
 * saturation on bytes; ~30 cycles, a third of the C's (its 32-bit compares and moves). */
#ifdef __AVR__
static inline __attribute__((always_inline)) int16_t scout_q15_k(int16_t v, int16_t k)
{
    int16_t r;
    uint8_t b3, t, z;
    __asm__("clr %[z]\n\t"
            "mul %A[v], %A[k]\n\t" "mov %A[r], r1\n\t" "mov %B[r], %[z]\n\t" "mov %[b3], %[z]\n\t"
            "lsl r0\n\t" "adc %A[r], %[z]\n\t" "adc %B[r], %[z]\n\t"
            "mulsu %B[v], %A[k]\n\t" "sbc %[b3], %[z]\n\t"
            "add %A[r], r0\n\t" "adc %B[r], r1\n\t" "adc %[b3], %[z]\n\t"
            "mul %A[v], %B[k]\n\t"
            "add %A[r], r0\n\t" "adc %B[r], r1\n\t" "adc %[b3], %[z]\n\t"
            "mulsu %B[v], %B[k]\n\t"
            "add %B[r], r0\n\t" "adc %[b3], r1\n\t"
            "clr r1\n\t"
            "mov %[t], %B[r]\n\t" "lsl %[t]\n\t" "sbc %[t], %[t]\n\t"   /* byte 2's sign, spread */
            "cp %[t], %[b3]\n\t" "brne 1f\n\t"
            "cpi %B[r], 0x80\n\t" "brne 3f\n\t" "cpse %A[r], %[z]\n\t" "rjmp 3f\n\t"
            "ldi %A[r], 0x01\n\t" "rjmp 3f\n"
            "1:\n\t" "ldi %A[r], 0xFF\n\t" "ldi %B[r], 0x7F\n\t" "sbrs %[b3], 7\n\t" "rjmp 3f\n\t"
            "ldi %A[r], 0x01\n\t" "ldi %B[r], 0x80\n"
            "3:"
            : [r] "=&d"(r), [b3] "=&r"(b3), [t] "=&r"(t), [z] "=&r"(z)
            : [v] "a"(v), [k] "a"(k)
            : "r0");
    return r;
}
/* a - b saturated to +-32767 (an overflow has the sign of a): SUB/SBC and the V flag */
static inline __attribute__((always_inline)) int16_t scout_sub_sat(int16_t a, int16_t b)
{
    int16_t d;
    __asm__("movw %A[d], %A[a]\n\t" "sub %A[d], %A[b]\n\t" "sbc %B[d], %B[b]\n\t"
            "brvs 1f\n\t"
            "cpi %B[d], 0x80\n\t" "brne 2f\n\t" "tst %A[d]\n\t" "brne 2f\n\t"
            "ldi %A[d], 0x01\n\t" "rjmp 2f\n"
            "1:\n\t" "ldi %A[d], 0xFF\n\t" "ldi %B[d], 0x7F\n\t" "sbrs %B[a], 7\n\t" "rjmp 2f\n\t"
            "ldi %A[d], 0x01\n\t" "ldi %B[d], 0x80\n"
            "2:"
            : [d] "=&d"(d)
            : [a] "r"(a), [b] "r"(b));
    return d;
}
#else
static inline int16_t scout_q15_k(int16_t v, int16_t k)
{
    const int32_t p = ((int32_t)v * k + 128) >> 8;
    return (int16_t)(p > 32767 ? 32767 : p < -32767 ? -32767 : p);
}
static inline int16_t scout_sub_sat(int16_t a, int16_t b)
{
    const int32_t d = (int32_t)a - b;
    return (int16_t)(d > 32767 ? 32767 : d < -32767 ? -32767 : d);
}
#endif
/* v saturated to +-32767 */
static inline __attribute__((always_inline)) int16_t scout_sat(int16_t v)
{
    return v == -32768 ? -32767 : v;
}"""


def _node_thresholds(lo_u: int, h_u: int, size: int) -> list[int]:
    """T_k, k = 1..size-1: the nearest node of angle x (1e-4 rad) is the number of k with
    x >= T_k, i.e. 2 (x - lo) >= (2k - 1) h (the offset at least half a spacing past node k-1),
    clamped to the grid."""
    return [lo_u - ((-(2 * k - 1) * h_u) // 2) for k in range(1, size)]


def _c_node_search(k: int, i: int, lo_u: int, h_u: int, size: int, st: int, kz: int) -> list[str] | None:
    """The nearest node and the offset from it by comparisons with constants (a binary search
    over the thresholds, ~4 compares) in 16-bit arithmetic, or None if an offset or a node's
    angle might leave int16 (then the loop below)."""
    T = _node_thresholds(lo_u, h_u, size)
    first = sum(t <= -32768 for t in T)            # always passed
    last = first + sum(-32768 < t <= 32767 for t in T)
    leaves = []                                   # (node index, base angle, z range)
    for n in range(first, last + 1):
        xmin = -32768 if n == first else T[n - 1]
        xmax = 32767 if n == last else T[n] - 1
        base = lo_u + n * h_u
        if not (-32768 <= base <= 32767 and -32768 <= xmin - base and xmax - base <= 32767):
            return None
        leaves.append((n, base, xmin - base))
    zsat = any(zmin == -32768 for _, _, zmin in leaves)

    def tree(a, b, ind):
        if a == b:
            n, base, _ = leaves[a]
            return [f"{ind}node += {n * st};" if n else f"{ind}/* node 0 */",
                    f"{ind}z = (int16_t)(uint16_t)((uint16_t)xq[{i}] - (uint16_t)({base}));"]
        m = (a + b + 1) // 2
        return ([f"{ind}if (xq[{i}] < {T[leaves[m][0] - 1]}) {{"] + tree(a, m - 1, ind + "    ")
                + [f"{ind}}} else {{"] + tree(m, b, ind + "    ") + [f"{ind}}}"])
    return (["    {   /* nearest node (clamped to the grid): x >= T_k for k = 1..node */",
             "        int16_t z;"] + tree(0, len(leaves) - 1, "        ")
            + [f"        zq[{k + 1}] = scout_q15_k({'scout_sat(z)' if zsat else 'z'}, {kz});", "    }"])


def out_scales(law):
    """[(K_j, S_j)]: ufb_j in 1/16 milli-N m = (acc_j * K_j) >> S_j, K_j < 2^15, S_j >= 16."""
    _, lam, _, _ = quantise(law)
    out = []
    for v in lam:
        c = float(v) * 2.0 ** -29 * 1000.0 * 2 ** ACC_FRAC     # Q4 milli-N m per unit of acc
        s = shift_for(c)
        if s < 16:
            raise ValueError(f"{law.name}: feedback full scale {v:g} N m is too large for int32 sums")
        out.append((round(c * 2.0 ** s), s))
    return out


def c_out_scale(acc: str, k: int, s: int) -> str:
    """(acc * k) >> s for |acc| < 2^30, 0 < k < 2^15, s >= 16, without a 32 x 32 product:
    acc = hi 2^16 + lo, lo unsigned; (hi k 2^16 + lo k) >> s."""
    lo = f"(int32_t)scout_mulhu((uint16_t){acc}, {k}u)"
    e = f"scout_mac({lo} + {1 << (s - 17) if s > 16 else 0}L, (int16_t)({acc} >> 16), {k})"
    return f"{e} >> {s - 16}" if s > 16 else e


def c_feedback_q(law) -> str:
    """static void scout_law_feedback_q(xq, xdq, ufb): ufb = G(x) (x - xdes) in 1/16 milli-N m
    from the link's integer units; node lookup and every scaling in integers."""
    nsel = len(law.select)
    kz, ke = int_scales(law)
    L = [C_Q15_Q8, "",
         "static void scout_law_feedback_q(const int16_t xq[SCOUT_LAW_NX], const int16_t xdq[SCOUT_LAW_NX],",
         "                                 int32_t ufb[SCOUT_LAW_NJ])", "{",
         "    int node = 0;", "    int16_t zq[SCOUT_LAW_NM];", "    int16_t eq[SCOUT_LAW_NX];",
         "    zq[0] = 0;   /* unused: the constant term takes eps directly */"]
    h_u = int(round(law.h * Q_UNITS))
    for k, (i, lo, size, st) in enumerate(zip(law.select, law.lo, law.shape, grid_strides(law))):
        lo_u = int(round(lo * Q_UNITS))
        fast = _c_node_search(k, i, lo_u, h_u, size, st, kz[k])
        if fast is not None:
            L += fast
            continue
        L += ["    {   /* nearest node (clamped to the grid): step on while the offset is >= h / 2 */",
              f"        int32_t z = (int32_t)xq[{i}] - ({lo_u}L);",
              "        uint8_t i = 0;",
              f"        while (i < {size - 1} && 2 * z >= {h_u}L) {{",
              f"            z -= {h_u};",
              "            i++;",
              "        }",
              f"        node += i * {st};",
              f"        zq[{k + 1}] = scout_q15_k((int16_t)(z > 32767 ? 32767 : z < -32767 ? -32767 : z), {kz[k]});",
              "    }"]
    for k, i in enumerate(law.zidx[nsel:]):
        L.append(f"    zq[{nsel + 1 + k}] = scout_q15_k(scout_sat(xq[{i}]), {kz[nsel + k]});")
    for i in range(law.nx):
        L.append(f"    eq[{i}] = scout_q15_k(scout_sub_sat(xq[{i}], xdq[{i}]), {ke[i]});")
    L += _c_products(law)
    for j, (k, sh) in enumerate(out_scales(law)):
        L.append(f"    ufb[{j}] = {c_out_scale(f'acc{j}', k, sh)};")
    L.append("}")
    return "\n".join(L)


def py_mirror(law) -> str:
    """The same integer arithmetic in Python (float64 where C uses float32)."""
    beta, lam, r, rho = quantise(law)
    nsel = len(law.select)
    rows = ",\n".join("    " + repr([int(v) for v in node.ravel()]) for node in beta)
    sel = "\n".join(
        f"    f = min(max((x[{i}] - ({float(lo)!r})) * {1 / law.h!r} + 0.5, 0.0), {float(size - 1)!r})\n"
        f"    i = int(f)\n    node += i * {st}\n"
        f"    zq[{k + 1}] = _q15((x[{i}] - ({float(lo)!r} + {law.h!r} * i)) * {32767 / r[k + 1]!r})"
        for k, (i, lo, size, st) in enumerate(zip(law.select, law.lo, law.shape, grid_strides(law))))
    vel = "\n".join(f"    zq[{nsel + 1 + k}] = _q15(x[{i}] * {32767 / r[nsel + 1 + k]!r})"
                    for k, i in enumerate(law.zidx[nsel:]))
    return f'''
BETA = [
{rows}
]
LAMBDA = {[float(v * 2.0 ** -29) for v in lam]!r}
INV_RHO = {[float(32767 / v) for v in rho]!r}
NM = {len(r)}


def _q15(v):
    if math.isnan(v):
        return -32767 if math.copysign(1.0, v) < 0 else 32767
    if abs(v) >= 32767.0:
        return 32767 if v > 0 else -32767
    return round(v)          # ties to even, as the C unit's float addition rounds


def feedback(x, e):
    node = 0
    zq = [0] * NM
{sel}
{vel}
    eq = [_q15(e[i] * INV_RHO[i]) for i in range(NX)]
    w = [[v >> 1 for v in eq]] + [[(zq[m] * eq[i]) >> 16 for i in range(NX)] for m in range(1, NM)]
    flat = [v for row in w for v in row]
    b = BETA[node]
    per = NM * NX
    return [LAMBDA[j] * sum(flat[k] * b[j * per + k] for k in range(per)) for j in range(NJ)]
'''
