/* One control update: measure -> interpolate -> law per arm + feed-forward -> servo commands. */
#include "control.h"   /* declarations */
#include "speed_map.h" /* speed_from_torque */
#include "hal.h"       /* hal_marker_law */
#include "scout_law.h" /* generated: scout_law_control_q, scout_law_uadd, SCOUT_LAW_NX */

#if SCOUT_LAW_NJ != SCOUT_JOINTS || SCOUT_LAW_NX != 2 * SCOUT_JOINTS
#error "generated law does not match 3 joints per arm"
#endif

static int16_t to_units(float rad)
{
    return (int16_t)scout_round(rad * Q_UNITS_PER_RAD);
}

uint8_t control_configure_channel(control_cfg_t *cfg, const float v[P_COUNT], uint8_t c)
{
    const float *p = &v[P_CH(c, 0)];
    uint8_t ok = servo_cal_init(&cfg->servo[c], (uint16_t)p[PC_PULSE_MIN],
                                (uint16_t)p[PC_PULSE_MAX], p[PC_ANG_MIN], p[PC_ANG_MAX]);
    ok &= pot_cal_init(&cfg->pot[c], p[PC_POT_GAIN], p[PC_POT_OFFS]);
    cfg->lim.lo[c] = to_units(p[PC_Q_MIN]);
    cfg->lim.hi[c] = to_units(p[PC_Q_MAX]);
    cfg->inv_k[c] = 1.0f / p[PC_K_SERVO];
    cfg->ulim_mnm[c] = torque_to_mnm(p[PC_U_LIMIT]);
    if (cfg->ulim_mnm[c] < 1)
        cfg->ulim_mnm[c] = 1;
    return ok;
}

void control_configure_general(control_cfg_t *cfg, const float v[P_COUNT])
{
    cfg->period_ms = (uint16_t)v[P_PERIOD_MS];
    est_config(&cfg->est, cfg->period_ms, v[P_VEL_TAU_MS] * 1e-3f);
    cfg->lead_ms = (int16_t)v[P_WP_LEAD_MS];
    cfg->act_mode = (uint8_t)v[P_ACT_MODE];
    cfg->handoff = (uint8_t)v[P_WP_HANDOFF];
}

uint8_t control_configure(control_cfg_t *cfg, const float v[P_COUNT])
{
    uint8_t c, ok = 1;
    for (c = 0; c < SCOUT_CH; c++)
        ok &= control_configure_channel(cfg, v, c);
    control_configure_general(cfg, v);
    return ok;
}

void control_reset(control_state_t *s)
{
    uint8_t c;
    for (c = 0; c < SCOUT_CH; c++) {
        est_reset(&s->est[c]);
        s->q_des[c] = 0;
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
        est_update(&s->est[c], pot_units(&cfg->pot[c], sums[c]), &cfg->est);
}

void control_run(control_state_t *s, const control_cfg_t *cfg, const traj_t *t, uint32_t t_ms)
{
    traj_sample_t d;
    int16_t qh[SCOUT_CH], u[SCOUT_CH];
    float pre[SCOUT_CH];
    uint8_t a, j, c;

    traj_sample(t, t_ms, &s->seg, &d);
    traj_handoff(t, (int32_t)t_ms + cfg->lead_ms, cfg->handoff, qh);

    hal_marker_law(1);
    for (a = 0; a < SCOUT_ARMS; a++) {
        int16_t x[SCOUT_LAW_NX], xd[SCOUT_LAW_NX];
        for (j = 0; j < SCOUT_JOINTS; j++) {
            c = (uint8_t)(a * SCOUT_JOINTS + j);
            x[j] = s->est[c].q;
            x[SCOUT_JOINTS + j] = s->est[c].qd;
            xd[j] = d.q[c];
            xd[SCOUT_JOINTS + j] = d.qd[c];
        }
        scout_law_control_q(x, xd, &u[a * SCOUT_JOINTS]);
        if (cfg->act_mode == ACT_STIFFNESS) {
            /* The servo closes its own position loop: pre-load it only with the torque the
             * desired motion needs at rest error (gravity, Coulomb, feed-forward), not with the
             * law's feedback, whose ~100 N m/rad is 7x the servo's stiffness and would make
             * the two nested position loops oscillate. (Float: this mode is not the fast path.) */
            float xf[SCOUT_LAW_NX], ua[SCOUT_LAW_NJ];
            for (j = 0; j < SCOUT_JOINTS; j++) {
                xf[j] = (float)xd[j] * (1.0f / Q_UNITS_PER_RAD);
                xf[SCOUT_JOINTS + j] = (float)xd[SCOUT_JOINTS + j] * (1.0f / QD_UNITS_PER_RAD_S);
            }
            scout_law_uadd(xf, xf, ua);
            for (j = 0; j < SCOUT_JOINTS; j++)
                pre[a * SCOUT_JOINTS + j] = ua[j];
        }
    }
    hal_marker_law(0);

    s->flags = 0;
    for (c = 0; c < SCOUT_CH; c++) {
        int32_t uc = (int32_t)u[c] + d.ff[c], target = qh[c];
        s->q_des[c] = d.q[c];
        s->u_mnm[c] = (int16_t)(uc > 32767 ? 32767 : uc < -32767 ? -32767 : uc);
        s->speed[c] = speed_from_torque(s->u_mnm[c], cfg->ulim_mnm[c]);
        if (s->speed[c] == 255)
            s->flags |= CTL_SPEED_SAT;
        if (cfg->act_mode == ACT_STIFFNESS) {
            /* pre-load the servo's finite stiffness */
            const float off = (pre[c] + (float)d.ff[c] * (1.0f / U_UNITS_PER_NM)) * cfg->inv_k[c] *
                              Q_UNITS_PER_RAD;
            if (off == off)
                target += off > 65534.0f ? 65534 : off < -65534.0f ? -65534 : scout_round(off);
        }
        if (target < cfg->lim.lo[c]) {
            target = cfg->lim.lo[c];
            s->flags |= CTL_CLAMPED;
        } else if (target > cfg->lim.hi[c]) {
            target = cfg->lim.hi[c];
            s->flags |= CTL_CLAMPED;
        }
        s->target[c] = servo_units_to_ticks(&cfg->servo[c], (int16_t)target);
    }
}

uint16_t control_measured_ticks(const control_state_t *s, const control_cfg_t *cfg, uint8_t c)
{
    return servo_units_to_ticks(&cfg->servo[c], s->est[c].q);
}
