/* Received frames: the byte path's gate, signature checks in steps, what each message does. */
/* Commands and trajectories are handed to their units; parameters and the signing key are
   answered here. */
#include "app_internal.h" /* app, app_on_*, RX_SLACK_MS */
#include "hal.h"       /* hal_millis */
#include "link.h"      /* link_*, link_event_t, EV_* */
#include "params.h"    /* params_*, P_* */
#include "sign.h"      /* sign_setup, sign_state, AUTH_* */

#define SEV_WARNING 4u  /* MAV_SEVERITY_WARNING */
#define SEV_INFO 6u     /* MAV_SEVERITY_INFO */

/* STATUSTEXTs, in flash. */
static const char CORE_FLASH txt_refused[] = "Scout: SETUP_SIGNING refused: not signed with key";
static const char CORE_FLASH txt_key_set[] = "Scout: signing key set";
static const char CORE_FLASH txt_signing_off[] = "Scout: signing off";

/* ---- parameters ---- */

/* After PARAM_SET of parameter idx: only the part of the configuration it feeds (a whole one
   would delay a 5 ms control update). */
static void apply_param(uint8_t idx)
{
    if (idx >= P_GENERAL_COUNT) {
        control_configure_channel(&app.cfg, app.pv, (uint8_t)((idx - P_GENERAL_COUNT) / PARAM_CH_FIELDS));
    } else {
        control_configure_general(&app.cfg, app.pv);
        link_set_sysid((uint8_t)app.pv[P_SYSID]);
    }
}

void app_send_param(uint8_t idx)
{
    char name[PARAM_NAME_LEN + 1];
    params_name(idx, name);
    link_send_param_value(name, app.pv[idx], P_COUNT, idx);
}

static void on_param(const link_event_t *ev)
{
    int16_t idx = ev->kind == EV_PARAM_READ && ev->u.param.index >= 0 ? ev->u.param.index
                                                                      : params_find(ev->u.param.id);
    if (idx < 0 || idx >= P_COUNT) {
        link_stats.rx_ignored++;
        return;
    }
    if (ev->kind == EV_PARAM_SET && app.state != SCOUT_STATE_RUNNING && app.state != SCOUT_STATE_HOLD &&
        params_set(app.pv, (uint8_t)idx, ev->u.param.value)) {
        apply_param((uint8_t)idx);
        params_save_begin(app.pv);
        app.saving = 1;
    }
    app_send_param((uint8_t)idx); /* the value now in force: new, or unchanged when refused */
}

/* ---- signing ---- */

/* A frame refused for its signature: nothing is done; answer so that a host that forgot to sign
   learns why. Replays (and link duplicates) are dropped silently, like duplicate items. */
static void on_refused(const link_event_t *ev)
{
    int16_t idx;
    if (ev->auth == AUTH_REPLAY)
        return;
    switch (ev->kind) {
    case EV_COMMAND:
        link_send_command_ack(ev->sysid, ev->compid, ev->u.cmd.command, ev->u.cmd.nonce, SCOUT_CMD_ERR_AUTH,
                              app.state);
        break;
    case EV_TRAJ_COUNT:
        link_send_traj_ack(ev->sysid, ev->compid, ev->u.count.id, SCOUT_TRAJ_ERR_AUTH, 0, 255, 0);
        break;
    case EV_TRAJ_ITEM:
        link_send_traj_ack(ev->sysid, ev->compid, ev->u.item.id, SCOUT_TRAJ_ERR_AUTH, ev->u.item.seq, 255,
                           0);
        break;
    case EV_STREAM_OPEN:
        link_send_stream_ack(ev->sysid, ev->compid, ev->u.count.id, SCOUT_STREAM_ERR_AUTH, 0, 0, 0, 0, 255);
        break;
    case EV_STREAM_ITEM:
        link_send_stream_ack(ev->sysid, ev->compid, ev->u.sitem.id, SCOUT_STREAM_ERR_AUTH, ev->u.sitem.seq,
                             0, 0, 0, 255);
        break;
    case EV_PARAM_SET:
        idx = params_find(ev->u.param.id);
        if (idx >= 0 && idx < P_COUNT)
            app_send_param((uint8_t)idx); /* the value in force, unchanged: as for a refused set */
        break;
    case EV_SETUP_SIGNING:
        link_send_text(SEV_WARNING, txt_refused);
        break;
    default: /* HEARTBEAT: does not count as the host's */
        break;
    }
}

static void on_setup_signing(const link_event_t *ev)
{
    sign_setup(ev->u.setup.key, ev->u.setup.timestamp);
    app.sign_saving = 1;
    link_send_text(SEV_INFO, sign_state() == SCOUT_SIGNING_ON ? txt_key_set : txt_signing_off);
}

static void dispatch(const link_event_t *ev)
{
    uint32_t now = hal_millis();
    if (ev->auth != AUTH_OFF && ev->auth != AUTH_OK) {
        on_refused(ev);
        return;
    }
    switch (ev->kind) {
    case EV_HEARTBEAT:
        app.host_seen = 1;
        app.last_host_hb = now;
        break;
    case EV_COMMAND:
        app_on_command(ev, now);
        break;
    case EV_TRAJ_COUNT:
        app_on_count(ev, now);
        break;
    case EV_TRAJ_ITEM:
        app_on_item(ev, now);
        break;
    case EV_STREAM_OPEN:
        app_on_stream_open(ev);
        break;
    case EV_STREAM_ITEM:
        app_on_stream_item(ev);
        break;
    case EV_PARAM_SET:
    case EV_PARAM_READ:
        on_param(ev);
        break;
    case EV_PARAM_LIST:
        app.param_stream = 0;
        break;
    case EV_SETUP_SIGNING:
        on_setup_signing(ev);
        break;
    default:
        break;
    }
}

/* One step of the held frame's signature check; at the verdict, act on the frame. Returns 1
   while the check goes on. */
uint8_t app_verify_step(void)
{
    link_event_t ev;
    if (link_verify(&ev) != LINK_EVENT)
        return link_pending();
    dispatch(&ev);
    return 0;
}

uint8_t app_rx_ready(void)
{
    return !link_pending() &&
           (app.state == SCOUT_STATE_BOOT || (int32_t)(app.next_due - hal_millis()) >= RX_SLACK_MS);
}

uint8_t app_rx_byte(uint8_t c)
{
    uint8_t r;
    while (app_verify_step()) /* bytes pushed regardless: the held frame goes first, in order */
        ;
    r = link_rx_byte(c, dispatch);
    if (r == LINK_VERIFY)
        app.verify_since = (uint16_t)hal_millis(); /* checked by app_poll when there is room */
    return r != LINK_NONE;
}
