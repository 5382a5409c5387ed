/* One control update: measure -> interpolate -> law per arm + feed-forward -> servo commands. */
#include "control.h"   /* declarations */
#include "speed_map.h" /* torque_to_mnm, speed_from_torque */
#include "hal.h"       /* hal_marker_law */
#include "scout_law.h" /* generated: scout_law_control, scout_law_uadd, SCOUT_LAW_NX */

#if SCOUT_LAW_NJ != SCOUT_JOINTS || SCOUT_LAW_NX != 2 * SCOUT_JOINTS
#error "generated law does not match 3 joints per arm"
#endif

static int16_t to_units(float rad)
{
    float x = rad * Q_UNITS_PER_RAD;
    return (int16_t)(x >= 0.0f ? x + 0.5f : x - 0.5f);
}

uint8_t control_configure(control_cfg_t *cfg, const float v[P_COUNT])
{
    uint8_t c, ok = 1;
    float dt;
    for (c = 0; c < SCOUT_CH; c++) {
        const float *p = &v[P_CH(c, 0)];
        ok &= servo_cal_init(&cfg->servo[c], (uint16_t)p[PC_PULSE_MIN], (uint16_t)p[PC_PULSE_MAX],
                             p[PC_ANG_MIN], p[PC_ANG_MAX]);
        ok &= pot_cal_init(&cfg->pot[c], p[PC_POT_GAIN], p[PC_POT_OFFS]);
        cfg->lim.lo[c] = to_units(p[PC_Q_MIN]);
        cfg->lim.hi[c] = to_units(p[PC_Q_MAX]);
        cfg->qlo[c] = (float)cfg->lim.lo[c] * (1.0f / Q_UNITS_PER_RAD);
        cfg->qhi[c] = (float)cfg->lim.hi[c] * (1.0f / Q_UNITS_PER_RAD);
        cfg->inv_k[c] = 1.0f / p[PC_K_SERVO];
        cfg->ulim_mnm[c] = torque_to_mnm(p[PC_U_LIMIT]);
        if (cfg->ulim_mnm[c] < 1)
            cfg->ulim_mnm[c] = 1;
    }
    cfg->period_ms = (uint16_t)v[P_PERIOD_MS];
    dt = (float)cfg->period_ms * 1e-3f;
    cfg->inv_dt = 1.0f / dt;
    cfg->alpha = est_alpha(dt, v[P_VEL_TAU_MS] * 1e-3f);
    cfg->lead_ms = (int16_t)v[P_WP_LEAD_MS];
    cfg->act_mode = (uint8_t)v[P_ACT_MODE];
    cfg->handoff = (uint8_t)v[P_WP_HANDOFF];
    return ok;
}

void control_reset(control_state_t *s)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++) {
        est_reset(&s->est[c]);
        s->q_des[c] = 0.0f;
        s->u_mnm[c] = 0;
        s->target[c] = 0;
        s->speed[c] = 0;
    }
    s->seg = 0;
    s->flags = 0;
}

void control_measure(control_state_t *s, const control_cfg_t *cfg, const uint16_t sums[SCOUT_CH])
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++)
        est_update(&s->est[c], pot_angle(&cfg->pot[c], sums[c]), cfg->inv_dt, cfg->alpha);
}

void control_run(control_state_t *s, const control_cfg_t *cfg, const traj_t *t, uint32_t t_ms)
{
    traj_sample_t d;
    float qh[SCOUT_CH], u[SCOUT_CH], pre[SCOUT_CH];
    uint8_t a, j, c;

    traj_sample(t, t_ms, &s->seg, &d);
    traj_handoff(t, (int32_t)t_ms + cfg->lead_ms, cfg->handoff, qh);

    hal_marker_law(1);
    for (a = 0; a < SCOUT_ARMS; a++) {
        float x[SCOUT_LAW_NX], xd[SCOUT_LAW_NX], ua[SCOUT_LAW_NJ];
        for (j = 0; j < SCOUT_JOINTS; j++) {
            c = (uint8_t)(a * SCOUT_JOINTS + j);
            x[j] = s->est[c].q;
            x[SCOUT_JOINTS + j] = s->est[c].qd;
            xd[j] = d.q[c];
            xd[SCOUT_JOINTS + j] = d.qd[c];
        }
        scout_law_control(x, xd, ua);
        for (j = 0; j < SCOUT_JOINTS; j++)
            u[a * SCOUT_JOINTS + j] = ua[j];
        if (cfg->act_mode == ACT_STIFFNESS) {
            /* The servo closes its own position loop: pre-load it only with the torque the
             * desired motion needs at rest error (gravity, Coulomb, feed-forward), not with the
             * law's feedback, whose ~100 N m/rad is 7x the servo's stiffness and would make
             * the two nested position loops oscillate. */
            scout_law_uadd(xd, xd, ua);
            for (j = 0; j < SCOUT_JOINTS; j++)
                pre[a * SCOUT_JOINTS + j] = ua[j];
        }
    }
    hal_marker_law(0);

    s->flags = 0;
    for (c = 0; c < SCOUT_CH; c++) {
        float uc = u[c] + d.ff[c];
        float target = qh[c], lo, hi;
        s->q_des[c] = d.q[c];
        s->u_mnm[c] = torque_to_mnm(uc);
        s->speed[c] = speed_from_torque(s->u_mnm[c], cfg->ulim_mnm[c]);
        if (s->speed[c] == 255)
            s->flags |= CTL_SPEED_SAT;
        if (cfg->act_mode == ACT_STIFFNESS) {
            const float up = pre[c] + d.ff[c];
            if (up == up)
                target += up * cfg->inv_k[c]; /* pre-load the servo's finite stiffness */
        }
        lo = cfg->qlo[c];
        hi = cfg->qhi[c];
        if (!(target >= lo)) { /* also NaN */
            target = lo;
            s->flags |= CTL_CLAMPED;
        } else if (target > hi) {
            target = hi;
            s->flags |= CTL_CLAMPED;
        }
        s->target[c] = servo_angle_to_ticks(&cfg->servo[c], target);
    }
}

uint16_t control_measured_ticks(const control_state_t *s, const control_cfg_t *cfg, uint8_t c)
{
    return servo_angle_to_ticks(&cfg->servo[c], s->est[c].q);
}
