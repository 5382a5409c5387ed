// The plant link's framing (hil_sim/PROTOCOL.md "Framing"): u8 type, u8 reserved (0), u16
// payload length, payload; little-endian fields. Reads and writes bounded by --io-timeout-ms.
#ifndef SCOUT_BRIDGE_WIRE_H
#define SCOUT_BRIDGE_WIRE_H

#include <signal.h>          // sig_atomic_t
#include <stddef.h>          // size_t
#include <stdint.h>          // fixed-width fields
#include <time.h>            // clock_gettime

// in, out: the plant's pipe ends; timeout_ms: give up after this long without traffic;
// spin_us: poll this long before sleeping on the input (see wire.c); stop: set by a signal
void wire_setup(int in, int out, int timeout_ms, int spin_us, volatile sig_atomic_t *stop);
void wire_spin(int on);                       // spinning only when not paced to wall time
void wire_rest(void);                         // the next wait sleeps at once: the plant is busy
int wire_read(uint8_t *p, size_t n);          // exactly n bytes, or -1 (EOF, timeout, signal)
uint8_t *wire_out(void);                      // the outgoing payload (MAX_PAYLOAD bytes)
int wire_send(uint8_t type, size_t len);      // frame and write wire_out()[0..len)
void wire_error(const char *msg);             // ERROR to the plant and stderr

static inline size_t put_u8(uint8_t *p, uint8_t v) { p[0] = v; return 1; }
static inline size_t put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); return 2; }
static inline size_t put_u32(uint8_t *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i)); return 4; }
static inline size_t put_u64(uint8_t *p, uint64_t v) { for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i)); return 8; }
static inline uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline uint32_t get_u32(const uint8_t *p) { return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24); }

// wall clock (pacing, statistics): never part of the deterministic stream
static inline double now_s(void)
{
	struct timespec t;
	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

#endif
