/* What the app reports: the flags word, the telemetry of a control update and the status. */
#include <string.h>    /* memset */
#include "app_internal.h" /* app, app_running, app_streaming, app_link_alive, TELEM_RESERVE */
#include "hal.h"       /* hal_* */
#include "link.h"      /* link_send_telemetry, link_send_status, link_stats */
#include "upload.h"    /* upload_active */
#include "stream.h"    /* STREAM_DRY */
#include "params.h"    /* P_TELEM_HZ */
#include "scout_law.h" /* generated: SCOUT_LAW_NAME */

static uint16_t flags_now(uint32_t now)
{
    uint16_t f = 0;
    if (hal_servo_attached())
        f |= SCOUT_FLAG_ATTACHED;
    if (app.loaded)
        f |= SCOUT_FLAG_TRAJ_LOADED;
    if (upload_active(&app.up))
        f |= SCOUT_FLAG_UPLOAD_ACTIVE;
    if (!app_link_alive(now))
        f |= SCOUT_FLAG_LINK_LOST;
    if (app.state == SCOUT_STATE_HOLD && app.hold_by_link)
        f |= SCOUT_FLAG_HOLD_LINK;
    if (app.ctl.flags & CTL_CLAMPED)
        f |= SCOUT_FLAG_CLAMPED;
    if (app.overruns)
        f |= SCOUT_FLAG_OVERRUN;
    if (app.param_status != SCOUT_PARAM_LOADED)
        f |= SCOUT_FLAG_PARAM_DEFAULTS;
    if (app.saving || app.sign_saving)
        f |= SCOUT_FLAG_EEPROM_BUSY;
    if (app.warm)
        f |= SCOUT_FLAG_WARM_RESUME;
    if (app.ctl.flags & CTL_SPEED_SAT)
        f |= SCOUT_FLAG_SPEED_SAT;
    if (app.adc_stale)
        f |= SCOUT_FLAG_ADC_STALE;
    if (app_streaming())
        f |= SCOUT_FLAG_STREAMING;
    if (app_streaming() && (app.st.flags & STREAM_DRY))
        f |= SCOUT_FLAG_STREAM_DRY;
    return f;
}

/* At TELEM_HZ, after the control update's marker and cycle count: not part of its cost. */
void app_send_telemetry(void)
{
    link_telemetry_t t;
    uint8_t c;
    if (hal_uart_tx_space() < LINK_TELEMETRY_FRAME + TELEM_RESERVE) {
        link_stats.tx_dropped++;
        return;
    }
    t.time_boot_ms = app.update_ms;
    t.traj_time_ms = (app_running() || app.state == SCOUT_STATE_HOLD) ? app.traj_ms : 0;
    t.cycles = app.cycles_last;
    t.flags = flags_now(app.update_ms);
    t.state = app.state;
    t.wp_index = app.ctl.seg;
    for (c = 0; c < SCOUT_CH; c++) {
        t.q[c] = app.ctl.est[c].q;
        t.qd[c] = app.ctl.est[c].qd;
        t.q_des[c] = app.ctl.q_des[c];
        t.u[c] = app.ctl.u_mnm[c];
        t.pulse[c] = hal_servo_pulse(c);
        t.pulse_target[c] = hal_servo_target(c);
        t.speed[c] = app.ctl.speed[c];
    }
    link_send_telemetry(&t);
}

void app_send_status(uint32_t now)
{
    link_status_t s;
    uint8_t i;
    static const char CORE_FLASH law_name[] = SCOUT_LAW_NAME;
    s.time_boot_ms = now;
    s.state = app.state;
    s.flags = flags_now(now);
    s.reset_cause = app.reset_cause;
    s.param_status = app.param_status;
    s.traj_id = app.loaded ? app.bank[app.active].id : 0;
    s.traj_count = app.loaded ? app.bank[app.active].count : 0;
    s.period_ms = app.cfg.period_ms;
    s.cycles_max = app.cycles_max;
    s.updates = app.updates;
    s.overruns = app.overruns;
    s.rx_overflow = hal_uart_rx_overflow();
    s.link_losses = app.link_losses;
    s.stack_free = hal_stack_free();
    s.ram_static = hal_ram_static();
    memset(s.law, 0, sizeof s.law);
    for (i = 0; i < sizeof s.law && i + 1u < sizeof law_name; i++)
        hal_flash_read(&s.law[i], &law_name[i], 1);
    link_send_status(&s);
}
