/* The app's state and schedule: start-up, boot, the control update, each pass's housekeeping. */
/* The other jobs work on the same state (app_internal.h): app_commands.c (SCOUT_COMMAND),
   app_rx.c (received frames), app_traj.c (upload and stream), app_telemetry.c (reports). */
#include <string.h>    /* memset */
#include "app_internal.h" /* app, app_* of the other units */
#include "reset.h"     /* reset_allows_warm_resume */
#include "hal.h"       /* hal_* */
#include "link.h"      /* link_* senders */
#include "control.h"   /* control_* */
#include "upload.h"    /* upload_* */
#include "stream.h"    /* stream_*, STREAM_* */
#include "params.h"    /* params_*, P_* */
#include "sign.h"      /* sign_poll */

#define SEV_CRITICAL 2u /* MAV_SEVERITY_CRITICAL */
#define REBOOT_WAIT_MS 1000u /* longest wait for EEPROM records to be written before a reboot */
/* A signature check goes in steps of at most half a SHA-256 compression (measured on simavr:
   24k-28k cycles, 1.5-1.8 ms, a little more with the interrupts of a run; 4 steps per frame).
   A step starts only when the next control update is due SIG_STEP_SLACK_MS or more from now
   (now is the ms tick, up to 1 ms old), so it ends before that update is due; after
   SIG_WAIT_MAX_MS a step runs anyway: a control period under 4 ms leaves no room, and signed
   commands must not be locked out (the update it delays counts as an overrun). */
#define SIG_STEP_SLACK_MS 3
#define SIG_WAIT_MAX_MS 100u

app_t app;

/* STATUSTEXTs, in flash. */
static const char CORE_FLASH txt_link_lost[] = "Scout: host heartbeat lost, holding";

uint8_t app_link_alive(uint32_t now)
{
    return app.host_seen && (uint32_t)(now - app.last_host_hb) <= (uint32_t)app.pv[P_HB_TIMEOUT_MS];
}

void app_freeze_all(void)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        hal_servo_hold(c);
}

void app_attach_measured(void)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        hal_servo_attach(c, control_measured_ticks(&app.ctl, &app.cfg, c));
}

void app_apply_params(void)
{
    control_configure(&app.cfg, app.pv);
    link_set_sysid((uint8_t)app.pv[P_SYSID]);
}

/* After a watchdog / reset-pin reset: exactly the pulses of before it, attached before the
   servo timers start, so that no frame is missed (a servo that misses pulses goes limp). */
static void warm_resume(void)
{
    uint16_t ticks[SCOUT_CH];
    uint8_t warm = reset_allows_warm_resume(app.reset_cause);
    uint8_t mask = hal_servo_resume_record(ticks), c;
    if (!warm || !mask)
        return;
    for (c = 0; c < SCOUT_CH; c++)
        if (mask & (1u << c))
            hal_servo_attach(c, ticks[c]);
    app.warm = 1;
}

/* Start-up in two parts: the first (fast) re-attaches the pulses of before a warm reset, so the
   servo timers can start before the second (parameters, link, ~8 ms) runs. */
void app_init_early(uint8_t reset_cause)
{
    memset(&app, 0, sizeof app);
    app.reset_cause = reset_cause;
    app.state = SCOUT_STATE_BOOT;
    warm_resume();
}

void app_init_late(void)
{
    app.param_status = params_load(app.pv);
    if (app.param_status != SCOUT_PARAM_LOADED)
        params_defaults(app.pv);
    link_init((uint8_t)app.pv[P_SYSID]);
    app_apply_params();
    control_reset(&app.ctl);
    upload_init(&app.up);
    app.param_stream = P_COUNT;
    app.next_hb = hal_millis();
}

void app_init(uint8_t reset_cause)
{
    app_init_early(reset_cause);
    app_init_late();
}

uint8_t app_state(void)
{
    return app.state;
}

/* ---- boot: first potentiometer window, then hold without a jump ---- */

static void boot_finish(uint32_t now)
{
    uint16_t sums[SCOUT_CH], count;

    if (!hal_adc_read(sums, &count))
        return;
    app.adc_count = count;
    control_measure(&app.ctl, &app.cfg, sums);
    if (app.warm) {
        app.state = SCOUT_STATE_IDLE; /* the pulses already continue (warm_resume) */
    } else if (app.pv[P_BOOT_HOLD] != 0.0f) {
        app_attach_measured();
        app.state = SCOUT_STATE_IDLE;
    } else {
        app.state = SCOUT_STATE_DETACHED;
    }
    app.next_due = now + 1u; /* a fresh tick: the update runs in the next loop pass */
}

/* ---- the control update ---- */

uint8_t app_control_due(void)
{
    return app.state != SCOUT_STATE_BOOT && (int32_t)(hal_millis() - app.next_due) >= 0;
}

void app_control_update(void)
{
    uint16_t sums[SCOUT_CH], count;
    uint32_t now = hal_millis(), c0, late, period = app.cfg.period_ms;
    uint8_t c, attached;

    /* Schedule: update k is due at first + k * period; a late start is an overrun, and whole
       periods missed are skipped (each counted) so the phase is kept. */
    late = now - app.next_due;
    if (late >= 1u)
        app.overruns++;
    if (late >= period) {
        app.overruns = (uint16_t)(app.overruns + late / period);
        app.next_due += (late / period) * period;
    }
    app.next_due += period;
    app.update_ms = now;

    hal_marker_update(1);
    c0 = hal_cycles();
    hal_adc_pause(1); /* sampling for the next update waits for this one's end */
    hal_adc_read(sums, &count);
    app.adc_stale = count == app.adc_count;
    app.adc_count = count;
    control_measure(&app.ctl, &app.cfg, sums);
    if (app_running()) {
        const traj_t *t = &app.bank[app.active];
        uint32_t rel;
        if (app_streaming())
            rel = stream_clock(&app.st, t, now, &app.t0, &app.traj_ms);
        else
            rel = app.traj_ms = now - app.t0;
        control_run(&app.ctl, &app.cfg, t, rel);
        attached = hal_servo_attached();
        for (c = 0; c < SCOUT_CH; c++)
            if (attached & (1u << c))
                hal_servo_command(c, app.ctl.target[c], app.ctl.speed[c]);
        if (app.state == SCOUT_STATE_RUNNING && rel >= traj_end_ms(t) &&
            (!app_streaming() || stream_done(&app.st, t, rel)))
            app.state = SCOUT_STATE_DONE;
    }
    hal_marker_update(0);
    app.cycles_last = hal_cycles() - c0;
    hal_adc_pause(0);
    if (app.cycles_last > app.cycles_max)
        app.cycles_max = app.cycles_last;
    app.updates++;

    if (app.pv[P_TELEM_HZ] > 0.0f &&
        (uint32_t)(now - app.last_telem) >= (uint32_t)(1000u / (uint16_t)app.pv[P_TELEM_HZ])) {
        app.last_telem = now;
        app_send_telemetry();
    }
}

/* ---- housekeeping ---- */

void app_poll(void)
{
    uint32_t now = hal_millis();
    upload_out_t out;
    uint8_t n;

    if (app.state == SCOUT_STATE_BOOT)
        boot_finish(now);
    /* the pots' block for the next update (the ADC idles in between: fewer wake-ups) */
    if ((int32_t)(app.next_due - now) <= (int32_t)HAL_ADC_BLOCK_MS)
        hal_adc_start();

    if (link_pending() &&
        (app.state == SCOUT_STATE_BOOT || (int32_t)(app.next_due - now) >= SIG_STEP_SLACK_MS ||
         (uint16_t)((uint16_t)now - app.verify_since) >= SIG_WAIT_MAX_MS)) {
        app_verify_step();
        now = hal_millis(); /* a step takes ~2 ms: a heartbeat it took is newer than now was */
    }

    upload_poll(&app.up, now, &out);
    app_send_upload(&out);
    app_stream_poll(now);

    if (app_running() && !app_link_alive(now)) {
        app_freeze_all();
        app.hold_at = now;
        app.hold_by_link = 1;
        app.state = SCOUT_STATE_HOLD;
        app.link_losses++;
        link_send_text(SEV_CRITICAL, txt_link_lost);
        app_send_status(now);
    }

    if ((int32_t)(now - app.next_hb) >= 0) {
        app.next_hb += 1000u;
        if ((int32_t)(now - app.next_hb) >= 0)
            app.next_hb = now + 1000u;
        link_send_heartbeat(app.state, hal_servo_attached() != 0,
                            app.state == SCOUT_STATE_HOLD && app.hold_by_link);
        app_send_status(now);
        hal_led((uint8_t)(now / 1000u) & 1u);
    }

    for (n = 0; n < 4 && app.param_stream < P_COUNT &&
                hal_uart_tx_space() >= LINK_PARAM_VALUE_FRAME + TELEM_RESERVE;
         n++)
        app_send_param(app.param_stream++);

    if (app.saving)
        app.saving = params_save_poll(app.pv);
    app.sign_saving = sign_poll(now); /* after the parameters: one EEPROM write at a time */

    /* reboot once the ACK left and the EEPROM records (parameters, signing timestamp) are
       written, or REBOOT_WAIT_MS later at the latest */
    if (app.reboot && (int32_t)(now - app.reboot_at) >= 0 &&
        ((!app.saving && !app.sign_saving) ||
         (int32_t)(now - app.reboot_at) >= (int32_t)REBOOT_WAIT_MS))
        hal_reboot();
}
