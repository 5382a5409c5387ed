/* Joint state from the potentiometers: calibrated angle and filtered-difference velocity. */
#include "estimator.h" /* declarations */
#include "scout.h"     /* ADC_OVERSAMPLE, ADC_COUNTS_FULL_SCALE, ADC_VREF_V, Q_UNITS_PER_RAD */

#define ADC_SUM_MAX (1023L * ADC_OVERSAMPLE)
#define QD16_PER_UNIT_S (16.0f * QD_UNITS_PER_RAD_S / Q_UNITS_PER_RAD) /* 1e-4 rad/s -> qd16 */
#define QD16_DIFF_MAX 524287L /* |raw - qd16| clamp: keeps the Q12 product inside int32 */

uint8_t pot_cal_init(pot_cal_t *cal, float gain_v_per_rad, float offset_v)
{
    float v_per_count = ADC_VREF_V / (ADC_COUNTS_FULL_SCALE * (float)ADC_OVERSAMPLE);
    float k1 = v_per_count / gain_v_per_rad * Q_UNITS_PER_RAD; /* units per count */
    float k0 = -offset_v / gain_v_per_rad * Q_UNITS_PER_RAD;
    float a = k1 < 0.0f ? -k1 : k1, scaled;
    uint8_t s = 16;
    if (gain_v_per_rad < 0.01f && gain_v_per_rad > -0.01f)
        return 0;
    /* the largest shift that keeps sum * k1 inside int32 for every sum */
    while (s > 0 && a * (float)(1UL << s) * (float)ADC_SUM_MAX >= 2.0e9f)
        s--;
    scaled = k1 * (float)(1UL << s);
    cal->k1 = (int32_t)(scaled >= 0.0f ? scaled + 0.5f : scaled - 0.5f);
    cal->k0 = (int32_t)(k0 >= 0.0f ? k0 + 0.5f : k0 - 0.5f);
    cal->shift = s;
    return 1;
}

int16_t pot_units(const pot_cal_t *cal, uint16_t adc_sum)
{
    int32_t p = (int32_t)adc_sum * cal->k1, q;
    if (cal->shift)
        p = (p + (1L << (cal->shift - 1))) >> cal->shift;
    q = p + cal->k0;
    return (int16_t)(q > 32767 ? 32767 : q < -32767 ? -32767 : q);
}

float est_alpha(float dt_s, float tau_s)
{
    if (!(tau_s > 0.0f))
        return 1.0f;
    return dt_s / (tau_s + dt_s);
}

void est_config(est_cfg_t *cfg, uint16_t period_ms, float tau_s)
{
    float dt = (float)period_ms * 1e-3f;
    cfg->vk = (int16_t)(QD16_PER_UNIT_S / dt + 0.5f); /* <= 1600 for period_ms >= 1 */
    cfg->alpha = (uint16_t)(est_alpha(dt, tau_s) * 4096.0f + 0.5f);
}

void est_update(joint_est_t *e, int16_t q, const est_cfg_t *cfg)
{
    int32_t dq, d;
    if (!e->primed) {
        e->q = q;
        e->qd = 0;
        e->qd16 = 0;
        e->primed = 1;
        return;
    }
    dq = (int32_t)q - e->q;
    if (dq > 32767)
        dq = 32767;
    else if (dq < -32767)
        dq = -32767;
    d = (int32_t)(int16_t)dq * cfg->vk - e->qd16; /* raw difference quotient minus the state */
    if (d > QD16_DIFF_MAX)
        d = QD16_DIFF_MAX;
    else if (d < -QD16_DIFF_MAX)
        d = -QD16_DIFF_MAX;
    e->qd16 += (d * (int32_t)cfg->alpha + 2048) >> 12;
    d = (e->qd16 + 8) >> 4;
    e->qd = (int16_t)(d > 32767 ? 32767 : d < -32767 ? -32767 : d);
    e->q = q;
}

void est_reset(joint_est_t *e)
{
    e->q = 0;
    e->qd = 0;
    e->qd16 = 0;
    e->primed = 0;
}
