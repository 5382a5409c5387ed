"""The control update as the ATmega2560 runs it (simavr: firmware/bench/update_bench.c around the
firmware's src/core logic, whose AVR build takes fixmath.h's inline assembler products and
division, and the generated law) gives bit for bit what the same C gives built for the host,
whose pieces tests/firmware/test_fw_logic.py checks against their formulas; and fixmath.h's
AVR primitives equal Python's exact integer results, edge cases included."""
import random
import subprocess

import numpy as np
import pytest

from scout_model.model import load_robot
from scout_hil.bridge import Bridge
from scout_hil.line_traj import line_waypoints
from scout_bench.law_bench import (CORE, CORE_SOURCES, F_CPU, UPDATE_HARNESS, _symbol,
                                 run_update_bench, update_data, update_sums)

LAW = "psa1g40q"


def host_digest(workdir) -> int:
    """The bench's digest from the host build of the same sources (update_data.h and the law
    that run_update_bench wrote into workdir)."""
    exe = workdir / "update_host"
    srcs = [str(CORE / "core" / f"{n}.c") for n in CORE_SOURCES] + [str(workdir / "scout_law.c"),
                                                                   str(UPDATE_HARNESS)]
    subprocess.run(["gcc", "-std=gnu11", "-O1", "-Wall", "-Wextra", "-Werror", "-Wno-unused-function",
                    "-fsanitize=undefined", "-fno-sanitize-recover=undefined",
                    f"-I{CORE}", f"-I{workdir}", "-o", str(exe), *srcs, "-lm"], check=True)
    return int(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)


def synthetic():
    """Waypoints that reach every branch of the interpolation: a start after t = 0, segments of
    1 ms to 59 s (the velocity factor's shift from 9 to 25), steps beyond 3.3 rad (the Q15
    branch, saturated velocities), feed-forward; and times before, inside and after them."""
    rng = random.Random(16)
    t_wp = [100, 101, 108, 207, 307, 408, 1408, 1500, 60000]
    items = []
    for k, t in enumerate(t_wp):
        if k in (2, 3):       # 101 -> 108 -> 207: a full-range step and back
            q = [30000 if k == 2 else -30000] * 3 + [-32000 if k == 2 else 32000] * 3
        else:
            q = [rng.randint(-20000, 20000) for _ in range(6)]
        ff = [rng.randint(-127, 127) for _ in range(6)]
        items.append((t, q, ff))
    times = (list(range(0, 100, 20)) + list(range(100, 320)) + list(range(320, 1500, 37))
             + [1499, 1500, 1501, 30000, 59999, 60000, 60001, 65535])
    return items, times


def random_sums(rng, n):
    """ADC sums (4 samples of 0..1023) wandering over the whole range, with jumps: the
    estimator's saturated differences."""
    rows, cur = [], [2046] * 6
    for k in range(n):
        cur = [min(4092, max(0, v + rng.randint(-300, 300))) for v in cur]
        if k % 50 == 7:
            cur = [0 if v > 2046 else 4092 for v in cur]
        rows.append(list(cur))
    return rows


@pytest.mark.parametrize("act_mode,handoff", [(0, 0), (1, 2), (0, 1)])
def test_update_on_the_mcu_equals_the_host_build(tmp_path, bridge_exe, act_mode, handoff):
    robot = load_robot("scout3")
    items, times = synthetic()
    data = update_data(5, items, random_sums(random.Random(act_mode * 3 + handoff), len(times)),
                       ff_scale=0.05, act_mode=act_mode, handoff=handoff, times=times)
    r = run_update_bench(robot, LAW, tmp_path, data)
    assert len(r["spans"][3]) == len(times)
    assert r["digest"] == host_digest(tmp_path)


def test_line_traj_update_on_the_mcu_equals_the_host_build(tmp_path, bridge_exe):
    """The bench's own data (law_cycles' stage costs): line_traj every 5 ms."""
    robot = load_robot("scout3")
    items = line_waypoints()
    data = update_data(5, items, update_sums(robot, 5, items))
    r = run_update_bench(robot, LAW, tmp_path, data)
    assert r["digest"] == host_digest(tmp_path)


FIXMATH_BENCH = r"""
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include "core/fixmath.h"
#include "cases.h"
volatile int32_t out_muls[N], out_mulsu[N];
volatile uint32_t out_mulu[N];
volatile uint16_t out_div[ND];
int main(void)
{
    uint16_t k;
    for (k = 0; k < N; k++) {
        const uint16_t a = pgm_read_word(&in_a[k]), b = pgm_read_word(&in_b[k]);
        out_muls[k] = fx_muls((int16_t)a, (int16_t)b);
        out_mulu[k] = fx_mulu(a, b);
        out_mulsu[k] = fx_mulsu((int16_t)a, b);
    }
    for (k = 0; k < ND; k++) {   /* the step counts the firmware uses, as constants */
        const uint16_t hi = pgm_read_word(&dv_hi[k]), lo = pgm_read_word(&dv_lo[k]),
                       d = pgm_read_word(&dv_d[k]);
        out_div[k] = pgm_read_word(&dv_steps[k]) == 16 ? fx_udiv(hi, lo, d, 16) : fx_udiv(hi, lo, d, 8);
    }
    DDRA = 1;
    PORTA = 1;
    for (;;) sleep_mode();
}
"""


def test_fixmath_primitives_on_the_mcu(tmp_path, bridge_exe):
    rng = random.Random(2560)
    edge = [0, 1, 2, 0x7F, 0x80, 0xFF, 0x100, 0x7FFF, 0x8000, 0x8001, 0xFF00, 0xFFFE, 0xFFFF]
    pairs = [(a, b) for a in edge for b in edge] + [(rng.randrange(65536), rng.randrange(65536))
                                                  for _ in range(150)]
    div = []   # (hi, lo, d, steps) with hi < d: floor((hi 2^steps + (lo >> (16 - steps))) / d)
    for d in [1, 2, 3, 100, 255, 256, 4093, 32767, 32768, 65534, 65535]:
        for hi in {0, d - 1, d // 2}:
            for lo in (0, 1, 0x00FF, 0x8000, 0xFF00, 0xFFFF):
                div += [(hi, lo, d, 16), (hi, lo, d, 8)]
    for _ in range(100):
        d = rng.randrange(1, 65536)
        div.append((rng.randrange(d), rng.randrange(65536), d, rng.choice((8, 16))))
    hdr = (f"#include <avr/pgmspace.h>\n#define N {len(pairs)}\n#define ND {len(div)}\n"
           + "".join(f"static const uint16_t {n}[] PROGMEM = {{{', '.join(str(v[i]) for v in rows)}}};\n"
                     for rows, names in ((pairs, ("in_a", "in_b")), (div, ("dv_hi", "dv_lo", "dv_d", "dv_steps")))
                     for i, n in enumerate(names)))
    (tmp_path / "cases.h").write_text(hdr)
    (tmp_path / "fixmath_bench.c").write_text(FIXMATH_BENCH)
    elf = tmp_path / "fixmath_bench.elf"
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", f"-DF_CPU={F_CPU}UL", "-Os", "-std=gnu11",
                    "-Wall", "-Wextra", "-Werror", f"-I{CORE}", f"-I{tmp_path}", "-o", str(elf),
                    str(tmp_path / "fixmath_bench.c")], check=True)
    with Bridge(elf, uart="stream") as br:
        for _ in range(1000):
            if any(idx == 0 and level for _, idx, level in br.tick([0] * 6, cycles=160000).markers):
                break
        else:
            pytest.fail("fixmath bench did not finish")

        def read(name, n, fmt):
            return np.frombuffer(br.peek(_symbol(elf, name), n * np.dtype(fmt).itemsize), fmt).tolist()
        muls, mulu = read("out_muls", len(pairs), "<i4"), read("out_mulu", len(pairs), "<u4")
        mulsu, q = read("out_mulsu", len(pairs), "<i4"), read("out_div", len(div), "<u2")

    def s16(v):
        return v - 65536 if v >= 32768 else v
    assert muls == [s16(a) * s16(b) for a, b in pairs]
    assert mulu == [a * b for a, b in pairs]
    assert mulsu == [s16(a) * b for a, b in pairs]
    assert q == [((hi << st) + (lo >> (16 - st))) // d for hi, lo, d, st in div]
