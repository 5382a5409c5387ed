/* Trajectory upload, receiving side: count / request item / item / ack, mission-protocol style. */
#include "upload.h" /* declarations */
#include "traj.h"   /* traj_check_item, traj_crc */

static void put(upload_out_t *out, uint8_t kind, uint16_t id, uint16_t seq, uint8_t result,
                uint8_t joint, uint16_t crc)
{
    upload_msg_t *m;
    if (out->n >= 2)
        return;
    m = &out->m[out->n++];
    m->kind = kind;
    m->id = id;
    m->seq = seq;
    m->result = result;
    m->joint = joint;
    m->crc = crc;
}

static void request(upload_t *u, uint32_t now, upload_out_t *out)
{
    u->last_ms = now;
    put(out, UP_SEND_REQUEST, u->id, u->next, 0, 255, 0);
}

/* End the upload with an ACK and remember it for retried items. */
static void finish(upload_t *u, uint8_t result, uint16_t seq, uint8_t joint, uint16_t crc,
                   upload_out_t *out)
{
    u->active = 0;
    u->have_done = 1;
    u->done.kind = UP_SEND_ACK;
    u->done.id = u->id;
    u->done.seq = seq;
    u->done.result = result;
    u->done.joint = joint;
    u->done.crc = crc;
    put(out, UP_SEND_ACK, u->id, seq, result, joint, crc);
}

void upload_init(upload_t *u)
{
    u->active = 0;
    u->id = u->count = u->next = 0;
    u->retries = 0;
    u->last_ms = 0;
    u->ignored = 0;
    u->asked_again = 0;
    u->have_done = 0;
}

uint8_t upload_active(const upload_t *u)
{
    return u->active;
}

void upload_on_count(upload_t *u, traj_t *stage, uint16_t id, uint16_t count, float ff_scale,
                     uint8_t busy, uint32_t now, upload_out_t *out)
{
    out->n = 0;
    if (busy) {
        put(out, UP_SEND_ACK, id, 0, SCOUT_TRAJ_ERR_BUSY, 255, 0);
        return;
    }
    if (count == 0 || count > TRAJ_CAPACITY) {
        put(out, UP_SEND_ACK, id, count, SCOUT_TRAJ_ERR_COUNT, 255, 0);
        return;
    }
    if (!(ff_scale >= 0.0f && ff_scale <= 1.0f)) { /* also NaN */
        put(out, UP_SEND_ACK, id, 0, SCOUT_TRAJ_ERR_FF_SCALE, 255, 0);
        return;
    }
    if (u->active) {
        if (id == u->id && count == u->count && ff_scale == stage->ff_scale) {
            request(u, now, out); /* the host repeated COUNT: our request was lost */
            return;
        }
        put(out, UP_SEND_ACK, u->id, u->next, SCOUT_TRAJ_ERR_CANCELLED, 255, 0);
    }
    u->active = 1;
    u->id = id;
    u->count = count;
    u->next = 0;
    u->retries = 0;
    u->asked_again = 0;
    stage->id = id;
    stage->count = 0;
    stage->ff_scale = ff_scale;
    request(u, now, out);
}

uint8_t upload_on_item(upload_t *u, traj_t *stage, const traj_limits_t *lim, uint16_t id,
                       uint16_t seq, const waypoint_t *w, uint32_t now, upload_out_t *out)
{
    uint8_t err, joint;
    out->n = 0;
    if (!u->active || id != u->id) {
        if (u->have_done && id == u->done.id)
            put(out, UP_SEND_ACK, id, u->done.seq, u->done.result, u->done.joint, u->done.crc);
        else
            put(out, UP_SEND_ACK, id, seq, SCOUT_TRAJ_ERR_NO_UPLOAD, 255, 0);
        return 0;
    }
    if (seq != u->next) {
        u->ignored++;
        /* The host repeats the item just stored when our request for the next one was lost:
           ask again at once rather than at the timeout (MAVLink's mission protocol does the
           same), but once per stored item: on a link that duplicates frames every copy would
           else bring one more request, each answered with an item that may be duplicated in
           turn, and the requests multiply from item to item. Other seqs (reordered, stale),
           and repeats after that one: the timeout re-requests what is missing. */
        if ((uint16_t)(seq + 1u) == u->next && !u->asked_again) {
            u->asked_again = 1;
            request(u, now, out);
        }
        return 0;
    }
    err = traj_check_item(w, seq ? &stage->wp[seq - 1] : 0, stage->ff_scale, lim, &joint);
    if (err) {
        finish(u, err, seq, joint, 0, out);
        return 0;
    }
    stage->wp[seq] = *w;
    u->next++;
    u->retries = 0;
    u->asked_again = 0;
    if (u->next < u->count) {
        request(u, now, out);
        return 0;
    }
    stage->count = u->count;
    finish(u, SCOUT_TRAJ_ACCEPTED, u->count, 255, traj_crc(stage), out);
    return 1;
}

void upload_poll(upload_t *u, uint32_t now, upload_out_t *out)
{
    out->n = 0;
    if (!u->active || (uint32_t)(now - u->last_ms) < UPLOAD_RETRY_MS)
        return;
    if (u->retries >= UPLOAD_MAX_RETRIES) {
        finish(u, SCOUT_TRAJ_ERR_TIMEOUT, u->next, 255, 0, out);
        return;
    }
    u->retries++;
    request(u, now, out);
}
