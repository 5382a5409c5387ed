/* The firmware's behaviour: run states, commands, upload, parameters, safety, scheduling. */
#include <string.h>    /* memset, memcpy */
#include "app.h"       /* declarations, ST_* */
#include "reset.h"     /* reset_allows_warm_resume */
#include "hal.h"       /* hal_* */
#include "link.h"      /* link_* senders, link_event_t */
#include "control.h"   /* control_* */
#include "upload.h"    /* upload_* */
#include "stream.h"    /* stream_*, STREAM_* */
#include "params.h"    /* params_*, P_* */
#include "sign.h"      /* sign_setup, sign_poll, sign_state, AUTH_* */
#include "scout_law.h" /* generated: SCOUT_LAW_NAME */

/* SCOUT_CMD, SCOUT_CMD_RESULT, SCOUT_FLAGS: scout_contract.h (generated from the dialect). */

#define SEV_CRITICAL 2u /* MAV_SEVERITY_CRITICAL */
#define SEV_WARNING 4u  /* MAV_SEVERITY_WARNING */
#define SEV_INFO 6u     /* MAV_SEVERITY_INFO */
#define TELEM_RESERVE 48u /* transmit room kept free of telemetry for requests and acks */
#define REBOOT_DELAY_MS 50u /* lets the ACK leave before the watchdog reset */
#define REBOOT_WAIT_MS 1000u /* longest wait for EEPROM records to be written before it */
/* A signature check goes in steps of at most half a SHA-256 compression (measured on simavr:
   24k-28k cycles, 1.5-1.8 ms, a little more with the interrupts of a run; 4 steps per frame).
   A step starts only when the next control update is due SIG_STEP_SLACK_MS or more from now
   (now is the ms tick, up to 1 ms old), so it ends before that update is due; after
   SIG_WAIT_MAX_MS a step runs anyway: a control period under 4 ms leaves no room, and signed
   commands must not be locked out (the update it delays counts as an overrun). */
#define SIG_STEP_SLACK_MS 3
#define SIG_WAIT_MAX_MS 100u
/* Received bytes are taken (a bounded share per pass, one frame acted on: at most ~2 ms, e.g.
   a PARAM_SET) only when the next control update is due RX_SLACK_MS or more from now; the
   UART ring keeps them meanwhile (at 5 ms, 2 ms closed per period: 23 B at 115200 baud). */
#define RX_SLACK_MS 3

static struct {
    float pv[P_COUNT];      /* parameter values */
    control_cfg_t cfg;      /* derived from pv */
    control_state_t ctl;
    traj_t bank[2];         /* loaded trajectory and upload staging */
    upload_t up;
    stream_t st;            /* the loaded trajectory as a queue (STREAM_OPEN) */
    uint8_t active, loaded; /* bank of the loaded trajectory; whether one is */
    uint8_t state, reset_cause, param_status;
    uint8_t hold_by_link, warm, adc_stale, saving, sign_saving, reboot;
    uint8_t host_seen, up_sys, up_comp;
    uint8_t param_stream;   /* next parameter of a PARAM_REQUEST_LIST, P_COUNT = none */
    uint8_t cmd_cached, last_cmd, last_result;
    uint16_t last_nonce, overruns, link_losses, adc_count;
    uint16_t verify_since;  /* when the frame awaiting its signature check arrived (ms, low bits) */
    uint32_t last_host_hb, next_due, t0, hold_at, reboot_at;
    uint32_t update_ms, traj_ms, last_telem, next_hb;
    uint32_t cycles_last, cycles_max, updates;
} app;

/* STATUSTEXTs, in flash. */
static const char CORE_FLASH txt_link_lost[] = "Scout: host heartbeat lost, holding";
static const char CORE_FLASH txt_refused[] = "Scout: SETUP_SIGNING refused: not signed with key";
static const char CORE_FLASH txt_key_set[] = "Scout: signing key set";
static const char CORE_FLASH txt_signing_off[] = "Scout: signing off";

static uint8_t link_alive(uint32_t now)
{
    return app.host_seen && (uint32_t)(now - app.last_host_hb) <= (uint32_t)app.pv[P_HB_TIMEOUT_MS];
}

static uint8_t running(void)
{
    return app.state == SCOUT_STATE_RUNNING || app.state == SCOUT_STATE_DONE;
}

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

static uint8_t streaming(void)
{
    return app.loaded && (app.st.flags & STREAM_OPEN);
}

/* A stream cannot be run again (its queue is consumed): it ends with its run. */
static void stream_end(void)
{
    if (streaming())
        app.loaded = 0;
    app.st.flags = 0;
}

static void freeze_all(void)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        hal_servo_hold(c);
}

static void attach_measured(void)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        hal_servo_attach(c, control_measured_ticks(&app.ctl, &app.cfg, c));
}

static void detach_all(void)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        hal_servo_detach(c);
}

static uint16_t flags_now(uint32_t now)
{
    uint16_t f = 0;
    if (hal_servo_attached())
        f |= SCOUT_FLAG_ATTACHED;
    if (app.loaded)
        f |= SCOUT_FLAG_TRAJ_LOADED;
    if (upload_active(&app.up))
        f |= SCOUT_FLAG_UPLOAD_ACTIVE;
    if (!link_alive(now))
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
    if (streaming())
        f |= SCOUT_FLAG_STREAMING;
    if (streaming() && (app.st.flags & STREAM_DRY))
        f |= SCOUT_FLAG_STREAM_DRY;
    return f;
}

static void apply_params(void)
{
    control_configure(&app.cfg, app.pv);
    link_set_sysid((uint8_t)app.pv[P_SYSID]);
}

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
    apply_params();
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
        attach_measured();
        app.state = SCOUT_STATE_IDLE;
    } else {
        app.state = SCOUT_STATE_DETACHED;
    }
    app.next_due = now + 1u; /* a fresh tick: the update runs in the next loop pass */
}

/* ---- commands ---- */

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
        if (!link_alive(now))
            return SCOUT_CMD_ERR_LINK;
        if (!near_start(&app.bank[app.active]))
            return SCOUT_CMD_ERR_FAR;
        if (app.state == SCOUT_STATE_DETACHED)
            attach_measured();
        app.t0 = now;
        app.ctl.seg = 0;
        if (streaming())
            app.st.flags |= STREAM_STARTED;
        app.hold_by_link = 0;
        app.state = SCOUT_STATE_RUNNING;
        app.next_due = now + 1u; /* a fresh tick: the first update runs at once, never late */
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_STOP:
        if (app.state == SCOUT_STATE_BOOT)
            return SCOUT_CMD_ERR_STATE;
        if (running() || app.state == SCOUT_STATE_HOLD) {
            freeze_all();
            app.state = SCOUT_STATE_IDLE;
            if (app.st.flags & STREAM_STARTED)
                stream_end();
        }
        return SCOUT_CMD_ACCEPTED;
    case SCOUT_CMD_HOLD:
        if (app.state == SCOUT_STATE_BOOT)
            return SCOUT_CMD_ERR_STATE;
        if (running()) {
            freeze_all();
            app.hold_at = now;
            app.hold_by_link = 0;
            app.state = SCOUT_STATE_HOLD;
        } else if (app.state == SCOUT_STATE_DETACHED) {
            attach_measured();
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
        if (!link_alive(now))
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
            attach_measured();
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
        apply_params();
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

static void on_command(const link_event_t *ev, uint32_t now)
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

/* ---- trajectory upload ---- */

static void send_upload(const upload_out_t *out)
{
    uint8_t i;
    for (i = 0; i < out->n; i++) {
        const upload_msg_t *m = &out->m[i];
        if (m->kind == UP_SEND_REQUEST)
            link_send_traj_request(app.up_sys, app.up_comp, m->id, m->seq);
        else
            link_send_traj_ack(app.up_sys, app.up_comp, m->id, m->result, m->seq, m->joint, m->crc);
    }
}

static void on_count(const link_event_t *ev, uint32_t now)
{
    upload_out_t out;
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    upload_on_count(&app.up, &app.bank[app.active ^ 1u], ev->u.count.id, ev->u.count.count,
                    ev->u.count.ff_scale, app.state == SCOUT_STATE_RUNNING, now, &out);
    send_upload(&out);
}

static void on_item(const link_event_t *ev, uint32_t now)
{
    upload_out_t out;
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    if (upload_on_item(&app.up, &app.bank[app.active ^ 1u], &app.cfg.lim, ev->u.item.id,
                       ev->u.item.seq, &ev->u.item.wp, now, &out)) {
        app.active ^= 1u; /* the atomic replace: one index flip */
        app.loaded = 1;
        app.st.flags = 0;
        if (app.state == SCOUT_STATE_HOLD || app.state == SCOUT_STATE_DONE) {
            freeze_all(); /* the old run cannot continue on a new trajectory */
            app.state = SCOUT_STATE_IDLE;
        }
    }
    send_upload(&out);
}

/* ---- streaming ---- */

static void send_stream_ack(const stream_ack_t *a)
{
    link_send_stream_ack(app.up_sys, app.up_comp, app.bank[app.active].id, a->result, a->seq,
                         a->free, a->depth, a->underruns, a->joint);
}

static void on_stream_open(const link_event_t *ev)
{
    stream_ack_t a;
    uint8_t fresh = 0, r = SCOUT_STREAM_ERR_BUSY;
    uint8_t bank = streaming() ? app.active : (uint8_t)(app.active ^ 1u);
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    if (app.state != SCOUT_STATE_RUNNING && !upload_active(&app.up))
        r = stream_open(&app.st, &app.bank[bank], ev->u.count.id, ev->u.count.ff_scale, &fresh);
    if (fresh) { /* the loaded trajectory is replaced, as by an upload */
        app.active = bank;
        app.loaded = 1;
        app.ctl.seg = 0; /* the cursor of the run before would compact the new queue */
        if (app.state == SCOUT_STATE_HOLD || app.state == SCOUT_STATE_DONE) {
            freeze_all();
            app.state = SCOUT_STATE_IDLE;
        }
    }
    stream_report(&app.st, &app.bank[app.active], app.ctl.seg, &a);
    a.result = r;
    link_send_stream_ack(app.up_sys, app.up_comp, ev->u.count.id, a.result, a.seq, a.free,
                         a.depth, a.underruns, a.joint);
}

static void on_stream_item(const link_event_t *ev)
{
    stream_ack_t a;
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    stream_item(&app.st, &app.bank[app.active], &app.cfg.lim, &app.ctl.seg, ev->u.sitem.id,
                ev->u.sitem.seq, ev->u.sitem.t_ms, &ev->u.sitem.wp,
                ev->u.sitem.flags & SCOUT_STREAM_ITEM_LAST, &a);
    if (!streaming())
        a.result = SCOUT_STREAM_ERR_NO_STREAM;
    link_send_stream_ack(app.up_sys, app.up_comp, ev->u.sitem.id, a.result, a.seq, a.free,
                         a.depth, a.underruns, a.joint);
}

/* Consumed points leave the queue between updates (a shift of at most 1.3 kB, ~0.4 ms), and
   the host hears of the room they free, or of a dry spell, at once. */
static void stream_poll(uint32_t now)
{
    stream_ack_t a;
    if (!streaming() || !(app.st.flags & STREAM_STARTED) || (int32_t)(app.next_due - now) < RX_SLACK_MS)
        return;
    if (stream_compact(&app.st, &app.bank[app.active], &app.ctl.seg))
        app.st.flags |= STREAM_NOTIFY;
    if ((app.st.flags & STREAM_NOTIFY) && hal_uart_tx_space() >= LINK_STREAM_ACK_FRAME + TELEM_RESERVE) {
        app.st.flags &= (uint8_t)~STREAM_NOTIFY;
        stream_report(&app.st, &app.bank[app.active], app.ctl.seg, &a);
        send_stream_ack(&a);
    }
}

/* ---- parameters ---- */

static void send_param(uint8_t idx)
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
    send_param((uint8_t)idx); /* the value now in force: new, or unchanged when refused */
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
            send_param((uint8_t)idx); /* the value in force, unchanged: as for a refused set */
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
        on_command(ev, now);
        break;
    case EV_TRAJ_COUNT:
        on_count(ev, now);
        break;
    case EV_TRAJ_ITEM:
        on_item(ev, now);
        break;
    case EV_STREAM_OPEN:
        on_stream_open(ev);
        break;
    case EV_STREAM_ITEM:
        on_stream_item(ev);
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
static uint8_t verify_step(void)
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
    while (verify_step()) /* bytes pushed regardless: the held frame goes first, in order */
        ;
    r = link_rx_byte(c, dispatch);
    if (r == LINK_VERIFY)
        app.verify_since = (uint16_t)hal_millis(); /* checked by app_poll when there is room */
    return r != LINK_NONE;
}

/* ---- the control update ---- */

static void send_telemetry(void)
{
    link_telemetry_t t;
    uint8_t c;
    if (hal_uart_tx_space() < LINK_TELEMETRY_FRAME + TELEM_RESERVE) {
        link_stats.tx_dropped++;
        return;
    }
    t.time_boot_ms = app.update_ms;
    t.traj_time_ms = (running() || app.state == SCOUT_STATE_HOLD) ? app.traj_ms : 0;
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
    if (running()) {
        const traj_t *t = &app.bank[app.active];
        uint32_t rel;
        if (streaming())
            rel = stream_clock(&app.st, t, now, &app.t0, &app.traj_ms);
        else
            rel = app.traj_ms = now - app.t0;
        control_run(&app.ctl, &app.cfg, t, rel);
        attached = hal_servo_attached();
        for (c = 0; c < SCOUT_CH; c++)
            if (attached & (1u << c))
                hal_servo_command(c, app.ctl.target[c], app.ctl.speed[c]);
        if (app.state == SCOUT_STATE_RUNNING && rel >= traj_end_ms(t) &&
            (!streaming() || stream_done(&app.st, t, rel)))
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
        send_telemetry();
    }
}

/* ---- housekeeping ---- */

static void send_status(uint32_t now)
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
        verify_step();
        now = hal_millis(); /* a step takes ~2 ms: a heartbeat it took is newer than now was */
    }

    upload_poll(&app.up, now, &out);
    send_upload(&out);
    stream_poll(now);

    if (running() && !link_alive(now)) {
        freeze_all();
        app.hold_at = now;
        app.hold_by_link = 1;
        app.state = SCOUT_STATE_HOLD;
        app.link_losses++;
        link_send_text(SEV_CRITICAL, txt_link_lost);
        send_status(now);
    }

    if ((int32_t)(now - app.next_hb) >= 0) {
        app.next_hb += 1000u;
        if ((int32_t)(now - app.next_hb) >= 0)
            app.next_hb = now + 1000u;
        link_send_heartbeat(app.state, hal_servo_attached() != 0,
                            app.state == SCOUT_STATE_HOLD && app.hold_by_link);
        send_status(now);
        hal_led((uint8_t)(now / 1000u) & 1u);
    }

    for (n = 0; n < 4 && app.param_stream < P_COUNT &&
                hal_uart_tx_space() >= LINK_PARAM_VALUE_FRAME + TELEM_RESERVE;
         n++)
        send_param(app.param_stream++);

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
