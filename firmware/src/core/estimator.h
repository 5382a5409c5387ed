/* Joint state from the potentiometers: calibrated angle and filtered-difference velocity. */
#ifndef SCOUT_CORE_ESTIMATOR_H
#define SCOUT_CORE_ESTIMATOR_H

#include <stdint.h> /* fixed-width integers */

/* angle = sum * k1 + k0 for an ADC sum of ADC_OVERSAMPLE samples, from the calibration
   volts = offset + gain * angle (gain != 0). */
typedef struct {
    float k1, k0;
} pot_cal_t;

typedef struct {
    float q;      /* angle [rad] */
    float qd;     /* velocity [rad/s] */
    uint8_t primed; /* 0 until the first sample */
} joint_est_t;

/* Returns 0 if |gain| < 0.01 V/rad. */
uint8_t pot_cal_init(pot_cal_t *cal, float gain_v_per_rad, float offset_v);
float pot_angle(const pot_cal_t *cal, uint16_t adc_sum);

/* alpha = dt / (tau + dt) of the first-order low-pass on the difference quotient. */
float est_alpha(float dt_s, float tau_s);
/* New angle sample q after dt (inv_dt = 1/dt): qd += alpha * ((q - q_prev) * inv_dt - qd).
   The first sample sets q and qd = 0. */
void est_update(joint_est_t *e, float q, float inv_dt, float alpha);
void est_reset(joint_est_t *e);

#endif
