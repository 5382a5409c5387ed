// The plant stepped inside scout-bridge (hil_sim/PROTOCOL.md "PLANT" and "RUN"): the Python
// plant's own compiled library (hil_sim/scout_hil/plant_rhs.c, plant_tick.c) loaded here, so
// that runs of ticks need no exchange with the Python process in between.
#ifndef SCOUT_BRIDGE_PLANT_RUN_H
#define SCOUT_BRIDGE_PLANT_RUN_H

#include <stddef.h>
#include <stdint.h>

int plant_load(const uint8_t *p, size_t len);   // PLANT: 0 (PLANT_REPLY sent) or -1 (ERROR)
int plant_run(const uint8_t *p, size_t len);    // RUN: 0 (RUN_REPLY, TICK_REPLY sent) or -1

#endif
