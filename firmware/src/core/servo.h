/* Servo pulse arithmetic: VarSpeedServo-style ramp and angle <-> pulse calibration (pure logic). */
#ifndef SCOUT_CORE_SERVO_H
#define SCOUT_CORE_SERVO_H

#include <stdint.h> /* fixed-width integers */

/* One servo's calibration, in 0.5 us ticks and 1e-4 rad: angle amin at pmin, then
   ticks = pmin + d * k / 2^18 for the signed offset d = (angle - amin) * sign(k), clamped to
   [pmin, pmax] (reached at d = dmax). k < 0 for a reversed servo. */
typedef struct {
    uint16_t pmin, pmax; /* pulse limits [ticks], pmin < pmax */
    int32_t amin;        /* joint angle at pmin [1e-4 rad] */
    int32_t k;           /* ticks per 1e-4 rad, Q18, signed */
    uint16_t dmax;       /* |angle - amin| [1e-4 rad] at which pmax is reached (or beyond) */
} servo_cal_t;

/* Calibration from microseconds and angles [rad]; 0 if inconsistent (pmin >= pmax, equal
   angles, or a span below 1e-3 rad). */
uint8_t servo_cal_init(servo_cal_t *cal, uint16_t pmin_us, uint16_t pmax_us, float ang_min,
                       float ang_max);

/* One frame of VarSpeedServo semantics: move cur by speed ticks toward target, then snap to it;
   speed 0 jumps. Never overshoots, so a ramp always ends exactly on its target. */
uint16_t servo_ramp_step(uint16_t cur, uint16_t target, uint8_t speed);

/* Joint angle [1e-4 rad] -> pulse, rounded to the nearest tick and clamped to [pmin, pmax]. */
uint16_t servo_units_to_ticks(const servo_cal_t *cal, int16_t q);
/* The same from radians (rounded to 1e-4 rad first); NaN gives pmin. */
uint16_t servo_angle_to_ticks(const servo_cal_t *cal, float angle);
/* Pulse -> joint angle [rad] (inverse of the above, without rounding). */
float servo_ticks_to_angle(const servo_cal_t *cal, uint16_t ticks);

#endif
