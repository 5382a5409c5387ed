// Shared state of scout-bridge: the simulated MCU, its watched pins, UART link and counters.
#ifndef SCOUT_BRIDGE_H
#define SCOUT_BRIDGE_H

#include <signal.h>          // sig_atomic_t
#include <stdint.h>          // fixed-width protocol fields
#include <stddef.h>          // size_t
#include "sim_avr.h"         // avr_t, avr_cycle_count_t
#include "sim_irq.h"         // avr_irq_t
#include "protocol.h"        // the lockstep codes: N_SERVO, N_ADC, MSG_*, RESET_*, INJECT_*

#define MAX_MARKERS 8        // marker pins whose edges are stamped
#define MARKER_EVENTS_MAX 1024  // per tick; further edges are counted as lost
#define RESET_EVENTS_MAX 16     // per tick; further resets are counted as lost
#define RING_SIZE 65536u        // UART staging buffers (power of two)
#define TX_PER_REPLY_MAX 16384u // stream mode: UART bytes returned per reply at most

// A byte ring of fixed size; head and tail run freely, masked on access.
typedef struct {
	uint8_t buf[RING_SIZE];
	uint32_t head, tail;     // head: next write, tail: next read
} ring_t;

static inline uint32_t ring_used(const ring_t *r) { return r->head - r->tail; }
static inline uint32_t ring_free(const ring_t *r) { return RING_SIZE - ring_used(r); }
static inline void ring_put(ring_t *r, uint8_t b) { r->buf[r->head++ & (RING_SIZE - 1)] = b; }
static inline uint8_t ring_get(ring_t *r) { return r->buf[r->tail++ & (RING_SIZE - 1)]; }

// A pin given on the command line as PORT letter + bit, e.g. "H3".
typedef struct {
	char port;
	uint8_t bit;
} pin_t;

// Pulse capture of one servo output.
typedef struct {
	avr_irq_t *irq;
	int level;                   // last level seen
	int rise_valid;              // a rising edge opened the current pulse
	avr_cycle_count_t rise;      // cycle of that rising edge
	avr_cycle_count_t last_rise; // rising edge of the last complete pulse
	avr_cycle_count_t last_fall; // falling edge of the last complete pulse
	uint32_t last_width;         // cycles high of the last complete pulse
	uint32_t n_new;              // pulses completed during the current tick
	int last_truncated;          // the last pulse was cut short by a reset
	int ever;                    // at least one complete pulse since start
} servo_cap_t;

typedef struct {
	avr_cycle_count_t cycle;
	uint8_t index, level;
} marker_event_t;

typedef struct {
	avr_cycle_count_t cycle;
	uint8_t kind;                // RESET_* (protocol.h)
	uint8_t mcusr;               // MCUSR right after the reset
} reset_event_t;

enum { UART_PTY = 0, UART_STREAM = 1 };

typedef struct {
	avr_t *avr;
	// configuration
	int uart_mode;
	int hold_rx_while_disabled;  // keep host bytes while RXEN=0 instead of dropping them
	uint32_t attach_window_cycles;
	pin_t servo_pin[N_SERVO];
	pin_t marker_pin[MAX_MARKERS];
	int n_markers;
	pin_t led_pin;
	// pins
	servo_cap_t servo[N_SERVO];
	avr_irq_t *marker_irq[MAX_MARKERS];
	int marker_level[MAX_MARKERS];
	avr_irq_t *led_irq;
	int led_level;
	marker_event_t marker_ev[MARKER_EVENTS_MAX];
	uint32_t n_marker_ev;
	uint32_t markers_lost;       // total edges not reported (per-tick buffer full)
	// resets
	int reset_seen;              // set by the core reset hook, handled after avr_run()
	int in_reset_fixup;          // pin edges forced low now are reset truncations
	int external_reset;          // the reset in progress was commanded: 1 + INJECT_* (0: none)
	// the board (board.c): --board stock is a Mega 2560 as shipped, the bootloader first
	int board_stock;
	uint8_t fuses[3];            // low, high, extended
	avr_cycle_count_t hold_until; // the core is held in reset (start-up time-out) until then
	int port_watch;              // inotify fd on the pty slave (--auto-reset), -1 without
	reset_event_t reset_ev[RESET_EVENTS_MAX];
	uint32_t n_reset_ev;
	uint32_t resets_lost;
	// UART0
	avr_irq_t *uart_in_irq;
	void *uart;                  // avr_uart_t of UART0
	ring_t rx;                   // host -> firmware, waiting for room in the UART FIFO
	ring_t tx;                   // firmware -> host, not yet delivered
	int feeding;                 // re-entrancy guard of uart_feed()
	uint32_t tx_total, rx_fed_total, rx_dropped_total, tx_dropped_total;
	// the firmware's bytes cut into MAVLink frames by their length fields (uart_link.c): a RUN
	// stops after a tick that ended a frame or sent a byte outside one, when the host acts
	struct { uint32_t pos, len; uint8_t stx; } tx_frame;
	uint32_t tx_frame_ends;      // frames ended, and bytes outside a frame, so far
	uint32_t tx_frame_ends_tick; // its value when the current tick began
	int pty_master, pty_slave;
	char pty_name[128];
} bridge_t;

extern bridge_t B;

// pins.c
int pin_parse(const char *s, pin_t *out);
int pins_attach(bridge_t *b);
void pins_reset_fixup(bridge_t *b);
void pins_tick_begin(bridge_t *b);

// board.c
extern const uint8_t BOARD_SHIPPED_FUSES[3];
uint32_t board_boot_start(uint8_t hfuse);
uint32_t board_reset_vector(uint8_t hfuse);
int64_t board_startup_cycles(uint8_t lfuse, uint32_t f_cpu, int power_on);
int board_load_flash(bridge_t *b, const char *file, const char *bootloader_hex);
int board_save_flash(bridge_t *b, const char *file);
int board_load_eeprom(avr_t *avr, const char *path);
int board_save_eeprom(avr_t *avr, const char *path);
int board_watch_port(bridge_t *b);
int board_port_opened(bridge_t *b);

// uart_link.c
int uart_attach(bridge_t *b);
void uart_clear_flags(bridge_t *b);
int uart_open_pty(bridge_t *b);
void uart_feed(bridge_t *b);
void uart_pty_pull(bridge_t *b);
void uart_pty_push(bridge_t *b);
void uart_host_bytes(bridge_t *b, const uint8_t *p, size_t n);
uint32_t uart_tx_waiting(const bridge_t *b);   // firmware bytes not yet in a reply (stream mode)
void uart_tx_take(bridge_t *b, uint8_t *out, uint32_t n);
uint32_t uart_rx_waiting(const bridge_t *b);   // host bytes waiting for room in the UART FIFO

// --stats counters (stderr only: wall time must never reach the deterministic protocol stream)
typedef struct { uint64_t ticks, cycles, asleep, halted, held; double wall, sim, wait; } bridge_stats_t;
extern bridge_stats_t st;
extern uint64_t *profile, *profile_n;    // --profile: per flash word, awake cycles and executions
extern avr_irq_t *adc_irq[N_ADC];
extern volatile sig_atomic_t stop_requested;   // SIGINT / SIGTERM seen

// One tick and its reply (tick.c), for the TICK message and for RUN's ticks (plant_run.c)
void tick_clock_start(void);            // the tick grid starts at the current cycle
int tick_check(uint32_t cycles, uint32_t reset_at, size_t n_uart);
void tick_run(const uint16_t *mv, const uint8_t *uart, size_t n_uart, uint32_t reset_at,
	      uint32_t cycles);
size_t tick_reply(uint8_t *p, int take_tx);   // at most MAX_PAYLOAD bytes
void tick_pace(void);                   // after a tick's reply: wait for the wall clock (--pace)
void tick_pace_restart(void);           // PACE: the pacing clock restarts at the next tick

#endif
