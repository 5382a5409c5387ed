/* Trajectory validation, interpolation and servo hand-off. */
#include "traj.h"  /* declarations */
#include "crc16.h" /* crc16_byte */

/* SCOUT_TRAJ_RESULT values used here (the dialect's numbers, kept free of MAVLink headers). */
#define TR_TIME_ORDER 3u
#define TR_JOINT_LIMIT 4u
#define TR_FF_SCALE 5u

uint8_t traj_check_item(const waypoint_t *w, const waypoint_t *prev, float ff_scale,
                        const traj_limits_t *lim, uint8_t *joint)
{
    uint8_t c;
    *joint = 255;
    if (prev && w->t_ms <= prev->t_ms)
        return TR_TIME_ORDER;
    for (c = 0; c < SCOUT_CH; c++) {
        if (w->q[c] < lim->lo[c] || w->q[c] > lim->hi[c]) {
            *joint = c;
            return TR_JOINT_LIMIT;
        }
    }
    if (!(ff_scale > 0.0f)) {
        for (c = 0; c < SCOUT_CH; c++)
            if (w->ff[c] != 0)
                return TR_FF_SCALE;
    }
    return 0;
}

uint16_t traj_crc(const traj_t *t)
{
    uint16_t crc = 0xFFFFu, i;
    uint8_t c;
    for (i = 0; i < t->count; i++) {
        const waypoint_t *w = &t->wp[i];
        crc = crc16_byte(crc, (uint8_t)(w->t_ms & 0xFFu));
        crc = crc16_byte(crc, (uint8_t)(w->t_ms >> 8));
        for (c = 0; c < SCOUT_CH; c++) {
            uint16_t v = (uint16_t)w->q[c];
            crc = crc16_byte(crc, (uint8_t)(v & 0xFFu));
            crc = crc16_byte(crc, (uint8_t)(v >> 8));
        }
        for (c = 0; c < SCOUT_CH; c++)
            crc = crc16_byte(crc, (uint8_t)w->ff[c]);
    }
    return crc;
}

uint16_t traj_end_ms(const traj_t *t)
{
    return t->count ? t->wp[t->count - 1].t_ms : 0;
}

/* Hold waypoint w at rest. */
static void sample_at(const traj_t *t, const waypoint_t *w, traj_sample_t *out)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++) {
        out->q[c] = (float)w->q[c] * (1.0f / Q_UNITS_PER_RAD);
        out->qd[c] = 0.0f;
        out->ff[c] = (float)w->ff[c] * t->ff_scale;
    }
}

void traj_sample(const traj_t *t, uint32_t t_ms, uint8_t *seg, traj_sample_t *out)
{
    uint8_t k = *seg, c;
    const waypoint_t *a, *b;
    float inv_dt, s, vel;

    if (t->count == 0)
        return;
    if (t_ms < t->wp[0].t_ms) {
        *seg = 0;
        sample_at(t, &t->wp[0], out);
        return;
    }
    if (t_ms >= t->wp[t->count - 1].t_ms) {
        *seg = (uint8_t)(t->count - 1);
        sample_at(t, &t->wp[t->count - 1], out);
        return;
    }
    if (k >= t->count || t->wp[k].t_ms > t_ms)
        k = 0; /* time went back (or a new trajectory): search from the start */
    while (k + 1u < t->count && t->wp[k + 1].t_ms <= t_ms)
        k++;
    *seg = k;
    a = &t->wp[k];
    b = &t->wp[k + 1];
    inv_dt = 1.0f / (float)(b->t_ms - a->t_ms);
    s = (float)(t_ms - a->t_ms) * inv_dt;
    vel = inv_dt * (1000.0f / Q_UNITS_PER_RAD); /* counts per ms -> rad/s */
    for (c = 0; c < SCOUT_CH; c++) {
        float dq = (float)(b->q[c] - a->q[c]);
        out->q[c] = ((float)a->q[c] + s * dq) * (1.0f / Q_UNITS_PER_RAD);
        out->qd[c] = dq * vel;
        out->ff[c] = t->ff_scale > 0.0f
                         ? ((float)a->ff[c] + s * (float)(b->ff[c] - a->ff[c])) * t->ff_scale
                         : 0.0f;
    }
}

void traj_handoff(const traj_t *t, int32_t t_ms, uint8_t mode, float q[SCOUT_CH])
{
    uint8_t k = 0, c;
    const waypoint_t *w;

    if (t->count == 0)
        return;
    if (mode == HANDOFF_INTERP) {
        traj_sample_t s;
        uint8_t seg = 0;
        traj_sample(t, t_ms < 0 ? 0u : (uint32_t)t_ms, &seg, &s);
        for (c = 0; c < SCOUT_CH; c++)
            q[c] = s.q[c];
        return;
    }
    if (t_ms < (int32_t)t->wp[0].t_ms) {
        w = &t->wp[0];
    } else {
        while (k + 1u < t->count && (int32_t)t->wp[k + 1].t_ms <= t_ms)
            k++;
        if (mode == HANDOFF_NEXT && k + 1u < t->count)
            k++;
        w = &t->wp[k];
    }
    for (c = 0; c < SCOUT_CH; c++)
        q[c] = (float)w->q[c] * (1.0f / Q_UNITS_PER_RAD);
}
