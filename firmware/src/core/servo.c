/* Servo pulse arithmetic: VarSpeedServo-style ramp and angle <-> pulse calibration. */
#include "servo.h" /* servo_cal_t */
#include "scout.h" /* SERVO_TICKS_PER_US */

uint8_t servo_cal_init(servo_cal_t *cal, uint16_t pmin_us, uint16_t pmax_us, float ang_min,
                       float ang_max)
{
    float span = ang_max - ang_min;
    if (pmin_us >= pmax_us || !(span > 1e-3f || span < -1e-3f))
        return 0;
    cal->pmin = (uint16_t)(pmin_us * SERVO_TICKS_PER_US);
    cal->pmax = (uint16_t)(pmax_us * SERVO_TICKS_PER_US);
    cal->ang_min = ang_min;
    cal->ticks_per_rad = (float)(cal->pmax - cal->pmin) / span;
    return 1;
}

uint16_t servo_ramp_step(uint16_t cur, uint16_t target, uint8_t speed)
{
    if (speed == 0 || cur == target)
        return target;
    if (cur < target)
        return (uint16_t)(target - cur <= speed ? target : cur + speed);
    return (uint16_t)(cur - target <= speed ? target : cur - speed);
}

uint16_t servo_angle_to_ticks(const servo_cal_t *cal, float angle)
{
    float t = (float)cal->pmin + (angle - cal->ang_min) * cal->ticks_per_rad;
    if (!(t > (float)cal->pmin)) /* also catches NaN */
        return cal->pmin;
    if (t >= (float)cal->pmax)
        return cal->pmax;
    return (uint16_t)(t + 0.5f);
}

float servo_ticks_to_angle(const servo_cal_t *cal, uint16_t ticks)
{
    return cal->ang_min + (float)((int32_t)ticks - (int32_t)cal->pmin) / cal->ticks_per_rad;
}
