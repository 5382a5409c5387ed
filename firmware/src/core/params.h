/* Tunable parameters: the table (names, ranges, defaults), checks, and the EEPROM record. */
#ifndef SCOUT_CORE_PARAMS_H
#define SCOUT_CORE_PARAMS_H

#include <stdint.h> /* fixed-width integers */
#include "scout.h"  /* SCOUT_CH */

/* General parameters, then PARAM_CH_FIELDS per channel (L1 L2 L3 R1 R2 R3). */
enum {
    P_SYSID = 0,      /* SYSID_THISMAV: MAVLink system id */
    P_PERIOD_MS,      /* CTRL_PERIOD_MS: control period */
    P_TELEM_HZ,       /* TELEM_RATE_HZ: telemetry rate, 0 = off */
    P_HB_TIMEOUT_MS,  /* HB_TIMEOUT_MS: host heartbeat timeout during a run */
    P_ACT_MODE,       /* ACT_MODE: 0 speed, 1 stiffness */
    P_WP_HANDOFF,     /* WP_HANDOFF: 0 next, 1 at time, 2 interpolated */
    P_WP_LEAD_MS,     /* WP_LEAD_MS: hand-off evaluated at t + lead */
    P_VEL_TAU_MS,     /* VEL_TAU_MS: velocity filter time constant */
    P_BOOT_HOLD,      /* BOOT_HOLD: 1 attach holding at boot, 0 stay detached */
    P_START_TOL,      /* START_TOL_RAD: START refused if a joint is further from waypoint 0 */
    P_GENERAL_COUNT
};
enum {
    PC_PULSE_MIN = 0, PC_PULSE_MAX, PC_ANG_MIN, PC_ANG_MAX, PC_POT_GAIN, PC_POT_OFFS,
    PC_Q_MIN, PC_Q_MAX, PC_U_LIMIT, PC_K_SERVO, PARAM_CH_FIELDS
};
#define P_CH(c, f) (P_GENERAL_COUNT + (c) * PARAM_CH_FIELDS + (f))
#define P_COUNT (P_GENERAL_COUNT + SCOUT_CH * PARAM_CH_FIELDS)

#define PARAM_NAME_LEN 16        /* MAVLink param_id, not necessarily NUL-terminated */
#define PARAM_LAYOUT_VERSION 1u  /* bump when the table changes: old records are then rejected */
#define PARAM_EEPROM_BASE 0x10u  /* record address (address 0 is avoided: brown-out folklore) */
#define PARAM_RECORD_LEN (4u + 4u * P_COUNT + 2u)

/* SCOUT_PARAM_STATUS values. */
enum { PS_LOADED = 0, PS_BLANK = 1, PS_BAD_VERSION = 2, PS_BAD_CRC = 3, PS_BAD_VALUE = 4 };

void params_defaults(float v[P_COUNT]);
/* Index of a param_id (16 chars, NUL-padded or not), or -1. */
int16_t params_find(const char *id);
/* Name of parameter idx, NUL-padded to 16 bytes (out has 17 bytes). */
void params_name(uint8_t idx, char out[PARAM_NAME_LEN + 1]);
/* Check one value (range, integer-valued where required) against the rest of v; on success
   store it and return 1, else leave v unchanged and return 0. */
uint8_t params_set(float v[P_COUNT], uint8_t idx, float value);
/* Every value in range and every channel consistent. */
uint8_t params_valid(const float v[P_COUNT]);

/* EEPROM record: 'S' 'C' version count, count float32 LE, CRC-16/MCRF4XX LE of all before. */
uint8_t params_load(float v[P_COUNT]); /* reads the record through the HAL; PS_* result */
/* Non-blocking save, bounded work per call: begin() (re)starts it; poll() sums the CRC, writes
   at most one changed byte per call (EEPROM writes take ~3.4 ms each), then reads the record
   back and rewrites what did not stick (at most 3 passes), each phase PARAM_BYTES_PER_POLL bytes
   per call at most. v must be the same array throughout (a change calls begin() again).
   Returns 1 while a save is in progress. */
void params_save_begin(const float v[P_COUNT]);
uint8_t params_save_poll(const float v[P_COUNT]);

#endif
