/* Servo pulse arithmetic: VarSpeedServo-style ramp and angle <-> pulse calibration (pure logic). */
#ifndef SCOUT_CORE_SERVO_H
#define SCOUT_CORE_SERVO_H

#include <stdint.h> /* fixed-width integers */

/* One servo's calibration, in 0.5 us ticks: angle ang_min at pmin, angle ang_max at pmax. */
typedef struct {
    uint16_t pmin, pmax;   /* pulse limits [ticks], pmin < pmax */
    float ang_min;         /* joint angle at pmin [rad] */
    float ticks_per_rad;   /* (pmax - pmin) / (ang_max - ang_min); negative for a reversed servo */
} servo_cal_t;

/* Calibration from microseconds and angles; 0 if inconsistent (pmin >= pmax, equal angles). */
uint8_t servo_cal_init(servo_cal_t *cal, uint16_t pmin_us, uint16_t pmax_us, float ang_min,
                       float ang_max);

/* One frame of VarSpeedServo semantics: move cur by speed ticks toward target, then snap to it;
   speed 0 jumps. Never overshoots, so a ramp always ends exactly on its target. */
uint16_t servo_ramp_step(uint16_t cur, uint16_t target, uint8_t speed);

/* Joint angle -> pulse, rounded to the nearest tick and clamped to [pmin, pmax]. */
uint16_t servo_angle_to_ticks(const servo_cal_t *cal, float angle);
/* Pulse -> joint angle (inverse of the above, without rounding). */
float servo_ticks_to_angle(const servo_cal_t *cal, uint16_t ticks);

#endif
