/* The trajectory's dialogues with the host: the upload and the stream, with their answers. */
/* An upload fills the staging bank, flipped in whole when complete; a stream fills the
   loaded one while it runs. */
#include "app_internal.h" /* app, app_streaming, app_freeze_all, RX_SLACK_MS, TELEM_RESERVE */
#include "hal.h"       /* hal_uart_tx_space */
#include "link.h"      /* link_send_traj_*, link_send_stream_ack, LINK_*_FRAME */
#include "upload.h"    /* upload_* */
#include "stream.h"    /* stream_*, STREAM_* */

/* ---- trajectory upload ---- */

void app_send_upload(const upload_out_t *out)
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

void app_on_count(const link_event_t *ev, uint32_t now)
{
    upload_out_t out;
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    upload_on_count(&app.up, &app.bank[app.active ^ 1u], ev->u.count.id, ev->u.count.count,
                    ev->u.count.ff_scale, app.state == SCOUT_STATE_RUNNING, now, &out);
    app_send_upload(&out);
}

void app_on_item(const link_event_t *ev, uint32_t now)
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
            app_freeze_all(); /* the old run cannot continue on a new trajectory */
            app.state = SCOUT_STATE_IDLE;
        }
    }
    app_send_upload(&out);
}

/* ---- streaming ---- */

static void send_stream_ack(const stream_ack_t *a)
{
    link_send_stream_ack(app.up_sys, app.up_comp, app.bank[app.active].id, a->result, a->seq,
                         a->free, a->depth, a->underruns, a->joint);
}

void app_on_stream_open(const link_event_t *ev)
{
    stream_ack_t a;
    uint8_t fresh = 0, r = SCOUT_STREAM_ERR_BUSY;
    uint8_t bank = app_streaming() ? app.active : (uint8_t)(app.active ^ 1u);
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    if (app.state != SCOUT_STATE_RUNNING && !upload_active(&app.up))
        r = stream_open(&app.st, &app.bank[bank], ev->u.count.id, ev->u.count.ff_scale, &fresh);
    if (fresh) { /* the loaded trajectory is replaced, as by an upload */
        app.active = bank;
        app.loaded = 1;
        app.ctl.seg = 0; /* the cursor of the run before would compact the new queue */
        if (app.state == SCOUT_STATE_HOLD || app.state == SCOUT_STATE_DONE) {
            app_freeze_all();
            app.state = SCOUT_STATE_IDLE;
        }
    }
    stream_report(&app.st, &app.bank[app.active], app.ctl.seg, &a);
    a.result = r;
    link_send_stream_ack(app.up_sys, app.up_comp, ev->u.count.id, a.result, a.seq, a.free,
                         a.depth, a.underruns, a.joint);
}

void app_on_stream_item(const link_event_t *ev)
{
    stream_ack_t a;
    app.up_sys = ev->sysid;
    app.up_comp = ev->compid;
    stream_item(&app.st, &app.bank[app.active], &app.cfg.lim, &app.ctl.seg, ev->u.sitem.id,
                ev->u.sitem.seq, ev->u.sitem.t_ms, &ev->u.sitem.wp,
                ev->u.sitem.flags & SCOUT_STREAM_ITEM_LAST, &a);
    if (!app_streaming())
        a.result = SCOUT_STREAM_ERR_NO_STREAM;
    link_send_stream_ack(app.up_sys, app.up_comp, ev->u.sitem.id, a.result, a.seq, a.free,
                         a.depth, a.underruns, a.joint);
}

/* Consumed points leave the queue between updates (a shift of at most 1.3 kB, ~0.4 ms), and
   the host hears of the room they free, or of a dry spell, at once. */
void app_stream_poll(uint32_t now)
{
    stream_ack_t a;
    if (!app_streaming() || !(app.st.flags & STREAM_STARTED) || (int32_t)(app.next_due - now) < RX_SLACK_MS)
        return;
    if (stream_compact(&app.st, &app.bank[app.active], &app.ctl.seg))
        app.st.flags |= STREAM_NOTIFY;
    if ((app.st.flags & STREAM_NOTIFY) && hal_uart_tx_space() >= LINK_STREAM_ACK_FRAME + TELEM_RESERVE) {
        app.st.flags &= (uint8_t)~STREAM_NOTIFY;
        stream_report(&app.st, &app.bank[app.active], app.ctl.seg, &a);
        send_stream_ack(&a);
    }
}
