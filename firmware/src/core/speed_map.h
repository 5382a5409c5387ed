/* Torque -> servo command: the study's integer speed map and the stiffness target offset. */
#ifndef SCOUT_CORE_SPEED_MAP_H
#define SCOUT_CORE_SPEED_MAP_H

#include <stdint.h> /* fixed-width integers */

/* Arduino's map(): (x - in_min) * (out_max - out_min) / (in_max - in_min) + out_min in 32-bit
   integers, the division truncating toward zero; no clamping. in_max != in_min. */
int32_t scout_map(int32_t x, int32_t in_min, int32_t in_max, int32_t out_min, int32_t out_max);

/* Torque [N m] -> integer milli-N m, rounded half away from zero, saturated to +-32767;
   NaN gives 0. */
int16_t torque_to_mnm(float u);

/* The study's rule with integer scaling: speed = constrain(map(|u|, 0, u_limit, 1, 255), 1, 255),
   u and u_limit in milli-N m (u_limit > 0). Low end 1, never 0 (0 means "jump"). */
uint8_t speed_from_torque(int16_t u_mnm, int16_t u_limit_mnm);

#endif
