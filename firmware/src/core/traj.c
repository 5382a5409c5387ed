/* Trajectory validation, interpolation and servo hand-off. */
#include "traj.h"  /* declarations */
#include "crc16.h" /* crc16_byte */
#include "speed_map.h" /* torque_to_mnm: feed-forward counts -> 1e-3 N m */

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
        out->q[c] = w->q[c];
        out->qd[c] = 0;
        out->ff[c] = w->ff[c] && t->ff_scale > 0.0f ? torque_to_mnm((float)w->ff[c] * t->ff_scale) : 0;
    }
}

/* n / d for n < 2^16 * d (a 16-bit quotient): 16 shift-subtract steps, a third of the 32-bit
   libgcc division on the AVR. */
static uint16_t udiv_q16(uint32_t n, uint16_t d)
{
    uint32_t r = n >> 16; /* < d */
    uint16_t lo = (uint16_t)n, q = 0;
    uint8_t i;
    for (i = 0; i < 16; i++) {
        r = (r << 1) | (lo >> 15);
        lo = (uint16_t)(lo << 1);
        q = (uint16_t)(q << 1);
        if (r >= d) {
            r -= d;
            q |= 1u;
        }
    }
    return q;
}

static int16_t clamp16(int32_t v)
{
    return (int16_t)(v > 32767 ? 32767 : v < -32767 ? -32767 : v);
}

void traj_sample(const traj_t *t, uint32_t t_ms, uint8_t *seg, traj_sample_t *out)
{
    uint8_t k = *seg, c, vsh;
    const waypoint_t *a, *b;
    uint16_t dt, s16, vk;
    int32_t half;
    uint32_t n;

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
    dt = (uint16_t)(b->t_ms - a->t_ms); /* > 0: times increase (traj_check_item) */
    /* s = (t - t_a) / dt in Q16; velocity factor 100 / dt (1e-4 rad per ms -> 1e-3 rad/s) in
       Q(vsh), vsh as large as keeps it below 2^16 (so |dq| * vk stays inside int32) */
    s16 = udiv_q16((uint32_t)(t_ms - a->t_ms) << 16, dt);
    vsh = 25;
    n = 100UL << 25;
    while (vsh > 0 && n >= ((uint32_t)dt << 16)) {
        n >>= 1;
        vsh--;
    }
    vk = udiv_q16(n, dt);
    half = vsh ? 1L << (vsh - 1) : 0;
    for (c = 0; c < SCOUT_CH; c++) {
        int32_t dq = (int32_t)b->q[c] - a->q[c];
        if (dq == (int16_t)dq) /* always within the joint limits: a 16 x 16 product, >> 16 */
            out->q[c] = clamp16(a->q[c] + (((int32_t)(int16_t)dq * (int32_t)s16 + 0x8000L) >> 16));
        else /* a step beyond 3.3 rad: Q15, so that the product stays inside int32 */
            out->q[c] = clamp16(a->q[c] + ((dq * (int32_t)(s16 >> 1) + 0x4000L) >> 15));
        int32_t p = (int32_t)clamp16(dq) * (int32_t)vk + half;
        out->qd[c] = clamp16(vsh >= 16 ? (p >> 16) >> (vsh - 16) : p >> vsh); /* >> 16: byte moves */
        out->ff[c] = (a->ff[c] || b->ff[c]) && t->ff_scale > 0.0f
                         ? torque_to_mnm(((float)a->ff[c] + (float)s16 * (1.0f / 65536.0f) *
                                                                (float)(b->ff[c] - a->ff[c])) *
                                         t->ff_scale)
                         : 0;
    }
}

void traj_handoff(const traj_t *t, int32_t t_ms, uint8_t mode, int16_t q[SCOUT_CH])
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
        q[c] = w->q[c];
}
