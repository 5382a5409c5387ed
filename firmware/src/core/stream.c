/* Streaming: the trajectory store as a bounded queue that the host keeps filled while it runs. */
#include <string.h> /* memmove */
#include "stream.h" /* declarations */

uint8_t stream_open(stream_t *s, traj_t *t, uint16_t id, float ff_scale, uint8_t *fresh)
{
    *fresh = 0;
    if (!(ff_scale >= 0.0f && ff_scale <= 1.0f)) /* also NaN */
        return SCOUT_STREAM_ERR_FF_SCALE;
    /* the host repeats OPEN when our ACK was lost: keep what is queued */
    if ((s->flags & (STREAM_OPEN | STREAM_STARTED)) == STREAM_OPEN && t->id == id &&
        t->ff_scale == ff_scale)
        return SCOUT_STREAM_ACCEPTED;
    t->id = id;
    t->count = 0;
    t->ff_scale = ff_scale;
    s->base = 0;
    s->next = 0;
    s->underruns = 0;
    s->flags = STREAM_OPEN;
    *fresh = 1;
    return SCOUT_STREAM_ACCEPTED;
}

void stream_report(const stream_t *s, const traj_t *t, uint8_t seg, stream_ack_t *ack)
{
    uint8_t depth = (uint8_t)(t->count > seg ? t->count - seg : 0);
    ack->result = SCOUT_STREAM_ACCEPTED;
    ack->joint = 255;
    ack->seq = s->next;
    ack->depth = depth;
    ack->free = (uint8_t)(TRAJ_CAPACITY - depth);
    ack->underruns = s->underruns;
}

uint8_t stream_compact(stream_t *s, traj_t *t, uint8_t *seg)
{
    uint8_t k = *seg, i;
    uint16_t t_new0;
    if (k == 0 || k >= t->count)
        return 0;
    t_new0 = t->wp[k].t_ms;
    memmove(&t->wp[0], &t->wp[k], (size_t)(t->count - k) * sizeof t->wp[0]);
    t->count = (uint16_t)(t->count - k);
    for (i = 0; i < t->count; i++)
        t->wp[i].t_ms = (uint16_t)(t->wp[i].t_ms - t_new0);
    s->base += t_new0;
    *seg = 0;
    return k;
}

void stream_item(stream_t *s, traj_t *t, const traj_limits_t *lim, uint8_t *seg, uint16_t id,
                 uint16_t seq, uint32_t t_abs, const waypoint_t *w, uint8_t last, stream_ack_t *ack)
{
    uint16_t ahead = (uint16_t)(seq - s->next);
    waypoint_t p;
    uint8_t err, joint;

    if (!(s->flags & STREAM_OPEN) || t->id != id) {
        stream_report(s, t, *seg, ack);
        ack->result = SCOUT_STREAM_ERR_NO_STREAM;
        ack->seq = seq;
        return;
    }
    stream_report(s, t, *seg, ack);
    if (ahead >= 0x8000u) /* behind: a duplicate of an item taken (its ACK was lost) */
        return;
    if (ahead) {
        ack->result = SCOUT_STREAM_ERR_SEQ;
        return;
    }
    if (s->flags & STREAM_END) {
        ack->result = SCOUT_STREAM_ERR_ENDED;
        return;
    }
    if (t->count && t_abs <= s->base + t->wp[t->count - 1].t_ms) {
        ack->result = SCOUT_STREAM_ERR_TIME_ORDER;
        ack->seq = seq;
        return;
    }
    if (t->count >= TRAJ_CAPACITY || t_abs - s->base > 0xFFFFu)
        stream_compact(s, t, seg);
    if (t->count >= TRAJ_CAPACITY || t_abs - s->base > 0xFFFFu) {
        stream_report(s, t, *seg, ack);
        ack->result = SCOUT_STREAM_ERR_FULL;
        return;
    }
    p = *w;
    p.t_ms = (uint16_t)(t_abs - s->base);
    err = traj_check_item(&p, t->count ? &t->wp[t->count - 1] : 0, t->ff_scale, lim, &joint);
    if (err) { /* not queued: the stream runs dry before it and holds the last good point */
        ack->result = err == SCOUT_TRAJ_ERR_JOINT_LIMIT ? SCOUT_STREAM_ERR_JOINT_LIMIT
                                                         : SCOUT_STREAM_ERR_FF_SCALE;
        ack->joint = joint;
        ack->seq = seq;
        return;
    }
    t->wp[t->count++] = p;
    s->next++;
    if (last)
        s->flags |= STREAM_END;
    stream_report(s, t, *seg, ack);
}

uint32_t stream_clock(stream_t *s, const traj_t *t, uint32_t now, uint32_t *t0, uint32_t *abs)
{
    uint32_t a = now - *t0, end;
    if (!t->count) {
        *abs = a;
        return 0;
    }
    end = s->base + t->wp[t->count - 1].t_ms;
    if (a > end && !(s->flags & STREAM_END)) {
        *t0 = now - end; /* the clock stops at the last point: no time is skipped at resumption */
        a = end;
        if (!(s->flags & STREAM_DRY)) {
            s->underruns++;
            s->flags |= STREAM_DRY | STREAM_NOTIFY;
        }
    } else if (a < end) {
        s->flags &= (uint8_t)~STREAM_DRY;
    }
    *abs = a;
    return a - s->base;
}

uint8_t stream_done(const stream_t *s, const traj_t *t, uint32_t rel_ms)
{
    return (s->flags & STREAM_END) && t->count && rel_ms >= t->wp[t->count - 1].t_ms;
}
