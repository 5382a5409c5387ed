"""The potentiometer sampling (firmware/src/avr/adc.c) on simavr: every block is the sum of
ADC_OVERSAMPLE conversions of each channel, exactly, also when a control update pauses the
sampling (hal_adc_pause: the conversion under way is taken, the next one waits) in the middle
of a block, across its last conversion or between blocks; a block always has its 24
conversions, none taken twice or lost."""
import subprocess

import numpy as np

from scout_codegen.emit_contract import contract_header
from scout_model.model import load_robot
from scout_hil.bridge import Bridge
from scout_bench.law_bench import CORE, F_CPU, _symbol

# (wait after the block's start, pause) in us: a block is 24 conversions of 104 us = 2.5 ms. The
# fixed cases end a block inside a pause and then pause again at once for less than one
# conversion (a flag simavr leaves set must not be taken twice); the rest spread over the block.
CASES = ([(2400, 500), (0, 50), (2450, 300), (0, 20), (2480, 150), (5, 90), (0, 0), (3000, 200)]
         + [(k * 67 % 2700, 20 + k * 131 % 1400) for k in range(40)])
N = len(CASES)
MV = [600, 1250, 1900, 2550, 3200, 4400]     # per channel: counts = mV * 1023 / 5000

ADC_BENCH = r"""
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include "core/hal.h"
#include "avr/periph.h"
#define N @N@
static const uint16_t wait_a[N] = {@WAIT@}, pause_b[N] = {@PAUSE@};
volatile uint16_t got[N][SCOUT_CH], convs[N];
static void wait_us(uint16_t us) { while (us--) __builtin_avr_delay_cycles(F_CPU / 1000000UL - 4); }
int main(void)
{
    uint16_t k, c0, c1, sums[SCOUT_CH];
    uint8_t c;
    DDRA = 1;
    adc_init();                     /* a first block */
    sei();
    wait_us(3000);
    for (k = 0; k < N; k++) {
        hal_adc_read(sums, &c0);
        hal_adc_start();
        wait_us(wait_a[k]);
        hal_adc_pause(1);
        wait_us(pause_b[k]);
        hal_adc_pause(0);
        do {                                        /* the block's end: 24 conversions on */
            hal_adc_read(sums, &c1);
        } while ((uint16_t)(c1 - c0) < SCOUT_CH * ADC_OVERSAMPLE);
        wait_us(300);                               /* a conversion too many would show */
        hal_adc_read(sums, &c1);
        convs[k] = (uint16_t)(c1 - c0);
        for (c = 0; c < SCOUT_CH; c++)
            got[k][c] = sums[c];
    }
    PORTA = 1;
    for (;;) sleep_mode();
}
"""


def test_blocks_are_exact_across_paused_updates(tmp_path, bridge_exe):
    src = tmp_path / "adc_bench.c"
    src.write_text(ADC_BENCH.replace("@N@", str(N)).replace("@WAIT@", ", ".join(str(w) for w, _ in CASES))
                   .replace("@PAUSE@", ", ".join(str(p) for _, p in CASES)))
    robot = load_robot("scout3")       # the generated header src/core includes
    (tmp_path / "scout_contract.h").write_text(contract_header(robot, robot.spec.digest))
    elf = tmp_path / "adc_bench.elf"
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", f"-DF_CPU={F_CPU}UL", "-Os", "-std=gnu11",
                    "-Wall", "-Wextra", "-Werror", f"-I{CORE}", f"-I{tmp_path}", "-o", str(elf),
                    str(src), str(CORE / "avr" / "adc.c")], check=True)
    with Bridge(elf, uart="stream") as br:
        for _ in range(2000):
            if any(idx == 0 and level for _, idx, level in br.tick(MV, cycles=16000).markers):
                break
        else:
            raise AssertionError("adc bench did not finish")
        got = np.frombuffer(br.peek(_symbol(elf, "got"), N * 12), "<u2").reshape(N, 6)
        convs = np.frombuffer(br.peek(_symbol(elf, "convs"), N * 2), "<u2")
    assert convs.tolist() == [24] * N
    want = [4 * (mv * 1023 // 5000) for mv in MV]
    assert got.tolist() == [want] * N
