/* Stage costs of the firmware's control update on the ATmega2560 (run in simavr, interrupts off).
 *
 * The real logic (src/core: control.c, estimator.c, traj.c, servo.c, speed_map.c, params.c) and
 * the generated law, driven over a trajectory and potentiometer sums from update_data.h
 * (written by scout_hil.law_bench): every UB_PERIOD_MS of trajectory time one update, as
 * app_control_update runs it. Marker pulses per update, in this order:
 *   PA2  control_measure        potentiometer sums -> angles, velocity estimate (6 joints)
 *   PA2  traj_sample + handoff  the same calls control_run makes first (timed alone)
 *   PA3  control_run            interpolation, both laws, feed-forward, speed and pulse mapping
 *   PA1  (inside control_run)   the law of both arms (hal_marker_law)
 * PA0 rises when all updates are done. The commands are kept in `ub_target` / `ub_speed`.
 */
#include <avr/io.h>        /* DDRA, PORTA */
#include <avr/pgmspace.h>  /* memcpy_P, pgm_read_word */
#include <avr/sleep.h>     /* sleep_mode: idle once done */
#include <string.h>        /* memcpy */
#include "core/control.h"  /* control_*, traj_* */
#include "core/hal.h"      /* the hal functions the logic calls */
#include "core/params.h"   /* params_defaults */
#include "update_data.h"   /* UB_N, UB_PERIOD_MS, ub_items, ub_sums */

/* ---- the few hal functions the linked logic calls ---- */
void hal_flash_read(void *dst, const void *src, uint16_t n) { memcpy_P(dst, src, n); }
void hal_marker_law(uint8_t on) { if (on) PORTA |= _BV(PA1); else PORTA &= (uint8_t)~_BV(PA1); }
uint8_t hal_eeprom_read_byte(uint16_t addr) { (void)addr; return 0xFF; }
uint8_t hal_eeprom_ready(void) { return 1; }
void hal_eeprom_write_byte(uint16_t addr, uint8_t v) { (void)addr; (void)v; }

static float pv[P_COUNT];
static control_cfg_t cfg;
static control_state_t st;
static traj_t traj;
volatile uint16_t ub_target[SCOUT_CH];
volatile uint8_t ub_speed[SCOUT_CH];

int main(void)
{
    uint16_t k, sums[SCOUT_CH];
    uint8_t c;
    DDRA = 0x0F;
    PORTA = 0;
    params_defaults(pv);
    pv[P_PERIOD_MS] = UB_PERIOD_MS;
    if (!control_configure(&cfg, pv))
        for (;;) sleep_mode();
    traj.id = 1;
    traj.count = UB_ITEMS;
    traj.ff_scale = 0.0f;
    memcpy_P(traj.wp, ub_items, sizeof ub_items);
    control_reset(&st);
    for (k = 0; k < UB_N; k++) {
        traj_sample_t d;
        int16_t qh[SCOUT_CH];
        uint8_t seg = st.seg;
        uint32_t t_ms = (uint32_t)k * UB_PERIOD_MS;
        for (c = 0; c < SCOUT_CH; c++)
            sums[c] = pgm_read_word(&ub_sums[k][c]);
        PORTA |= _BV(PA2);
        control_measure(&st, &cfg, sums);
        PORTA &= (uint8_t)~_BV(PA2);
        PORTA |= _BV(PA2);
        traj_sample(&traj, t_ms, &seg, &d);
        traj_handoff(&traj, (int32_t)t_ms + cfg.lead_ms, cfg.handoff, qh);
        PORTA &= (uint8_t)~_BV(PA2);
        PORTA |= _BV(PA3);
        control_run(&st, &cfg, &traj, t_ms);
        PORTA &= (uint8_t)~_BV(PA3);
        for (c = 0; c < SCOUT_CH; c++) {
            ub_target[c] = st.target[c];
            ub_speed[c] = st.speed[c];
        }
    }
    PORTA |= _BV(PA0);
    for (;;) sleep_mode();
}
