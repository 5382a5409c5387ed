/* Joint state from the potentiometers: calibrated angle and filtered-difference velocity. */
#include "estimator.h" /* declarations */
#include "scout.h"     /* ADC_OVERSAMPLE, ADC_COUNTS_FULL_SCALE, ADC_VREF_V */

uint8_t pot_cal_init(pot_cal_t *cal, float gain_v_per_rad, float offset_v)
{
    float v_per_count = ADC_VREF_V / (ADC_COUNTS_FULL_SCALE * (float)ADC_OVERSAMPLE);
    if (gain_v_per_rad < 0.01f && gain_v_per_rad > -0.01f)
        return 0;
    cal->k1 = v_per_count / gain_v_per_rad;
    cal->k0 = -offset_v / gain_v_per_rad;
    return 1;
}

float pot_angle(const pot_cal_t *cal, uint16_t adc_sum)
{
    return (float)adc_sum * cal->k1 + cal->k0;
}

float est_alpha(float dt_s, float tau_s)
{
    if (!(tau_s > 0.0f))
        return 1.0f;
    return dt_s / (tau_s + dt_s);
}

void est_update(joint_est_t *e, float q, float inv_dt, float alpha)
{
    if (!e->primed) {
        e->q = q;
        e->qd = 0.0f;
        e->primed = 1;
        return;
    }
    e->qd += alpha * ((q - e->q) * inv_dt - e->qd);
    e->q = q;
}

void est_reset(joint_est_t *e)
{
    e->q = 0.0f;
    e->qd = 0.0f;
    e->primed = 0;
}
