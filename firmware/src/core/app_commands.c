/* SCOUT_COMMAND: what each command does in each run state, and the answer to a retry. */
#include <string.h>    /* memset */
#include "app_internal.h" /* app, app_running, app_streaming, app_link_alive, ... */
#include "hal.h"       /* hal_servo_detach */
#include "link.h"      /* link_send_command_ack, link_stats */
#include "upload.h"    /* upload_active */
#include "stream.h"    /* STREAM_* */
#include "params.h"    /* params_*, P_* */

#define REBOOT_DELAY_MS 50u /* lets the ACK leave before the watchdog reset */

/* Every joint within START_TOL_RAD of waypoint 0 (0 = no check): START cannot lunge. */
static uint8_t near_start(const traj_t *t)
{
    float tol = app.pv[P_START_TOL] * Q_UNITS_PER_RAD; /* [1e-4 rad] */
    uint8_t c;
    if (tol <= 0.0f)
        return 1;
    for (c = 0; c < SCOUT_CH; c++) {
        float d = (float)((int32_t)app.ctl.est[c].q - t->wp[0].q[c]);
        if (d > tol || d < -tol)
            return 0;
    }
    return 1;
}

/* A stream cannot be run again (its queue is consumed): it ends with its run. */
static void stream_end(void)
{
    if (app_streaming())
        app.loaded = 0;
    app.st.flags = 0;
}

static void detach_all(void)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        hal_servo_detach(c);
}

static uint8_t command(uint8_t cmd, uint16_t traj_id, uint32_t now)
{
    switch (cmd) {
    case SCOUT_CMD_START:
        if (app.state == SCOUT_STATE_BOOT || app.state == SCOUT_STATE_RUNNING)
            return SCOUT_CMD_ERR_STATE;
        if (upload_active(&app.up))
            return SCOUT_CMD_ERR_BUSY;
        if (!app.loaded || !app.bank[app.active].count || (app.st.flags & STREAM_STARTED))
            return SCOUT_CMD_ERR_NO_TRAJ;
        if (traj_id != app.bank[app.active].id)
            return SCOUT_CMD_ERR_TRAJ_ID;
        if (!app_link_alive(now))
            return SCOUT_CMD_ERR_LINK;
        if (!near_start(&app.bank[app.active]))
            return SCOUT_CMD_ERR_FAR;
        if (app.state == SCOUT_STATE_DETACHED)
            app_attach_measured();
        app.t0 = now;
        app.ctl.seg = 0;
        if (app_streaming())
            app.st.flags |= STREAM_STARTED;
        app.hold_by_link = 0;
        app.state = SCOUT_STATE_RUNNING;
        app.next_due = now + 1u; /* a fresh tick: the first update runs at once, never late */
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_STOP:
        if (app.state == SCOUT_STATE_BOOT)
            return SCOUT_CMD_ERR_STATE;
        if (app_running() || app.state == SCOUT_STATE_HOLD) {
            app_freeze_all();
            app.state = SCOUT_STATE_IDLE;
            if (app.st.flags & STREAM_STARTED)
                stream_end();
        }
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_HOLD:
        if (app.state == SCOUT_STATE_BOOT)
            return SCOUT_CMD_ERR_STATE;
        if (app_running()) {
            app_freeze_all();
            app.hold_at = now;
            app.hold_by_link = 0;
            app.state = SCOUT_STATE_HOLD;
        } else if (app.state == SCOUT_STATE_DETACHED) {
            app_attach_measured();
            app.state = SCOUT_STATE_IDLE;
        }
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_RESUME:
        if (app.state == SCOUT_STATE_RUNNING)
            return SCOUT_CMD_ACCEPTED;
        if (app.state != SCOUT_STATE_HOLD)
            return SCOUT_CMD_ERR_STATE;
        if (upload_active(&app.up))
            return SCOUT_CMD_ERR_BUSY;
        if (!app_link_alive(now))
            return SCOUT_CMD_ERR_LINK;
        app.t0 += now - app.hold_at;
        app.hold_by_link = 0;
        app.state = SCOUT_STATE_RUNNING;
        app.next_due = now + 1u; /* a fresh tick: the first update runs at once, never late */
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_ATTACH:
        if (app.state == SCOUT_STATE_BOOT)
            return SCOUT_CMD_ERR_STATE;
        if (app.state == SCOUT_STATE_DETACHED) {
            app_attach_measured();
            app.state = SCOUT_STATE_IDLE;
        }
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_DETACH:
        if (app.state == SCOUT_STATE_BOOT || app.state == SCOUT_STATE_RUNNING)
            return SCOUT_CMD_ERR_STATE;
        detach_all();
        app.state = SCOUT_STATE_DETACHED;
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_PARAM_RESET:
        if (app.state == SCOUT_STATE_RUNNING || app.state == SCOUT_STATE_HOLD)
            return SCOUT_CMD_ERR_STATE;
        params_defaults(app.pv);
        app_apply_params();
        params_save_begin(app.pv);
        app.saving = 1;
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_RESET_STATS:
        app.cycles_max = 0;
        app.overruns = 0;
        app.link_losses = 0;
        app.up.ignored = 0;
        memset(&link_stats, 0, sizeof link_stats);
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_REBOOT:
        if (app.state == SCOUT_STATE_RUNNING)
            return SCOUT_CMD_ERR_STATE;
        app.reboot = 1;
        app.reboot_at = now + REBOOT_DELAY_MS;
        return SCOUT_CMD_ACCEPTED;
    default:
        return SCOUT_CMD_ERR_UNKNOWN;
    }
}

void app_on_command(const link_event_t *ev, uint32_t now)
{
    uint8_t cmd = ev->u.cmd.command;
    /* A repeated (command, nonce) is a retry whose ACK was lost: answer, do not redo. */
    if (!(app.cmd_cached && cmd == app.last_cmd && ev->u.cmd.nonce == app.last_nonce)) {
        app.last_result = command(cmd, ev->u.cmd.traj_id, now);
        app.last_cmd = cmd;
        app.last_nonce = ev->u.cmd.nonce;
        app.cmd_cached = 1;
    }
    link_send_command_ack(ev->sysid, ev->compid, cmd, ev->u.cmd.nonce, app.last_result, app.state);
}
