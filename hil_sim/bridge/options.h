// scout-bridge's command line: what the user asked for, checked before anything starts.
#ifndef SCOUT_BRIDGE_OPTIONS_H
#define SCOUT_BRIDGE_OPTIONS_H

#include "bridge.h"          // bridge_t: the board, UART mode and pins are set on it directly
#include "sim_avr.h"         // avr_cycle_count_t

#define STOCK_BOOTLOADER "/usr/share/arduino/hardware/arduino/avr/bootloaders/stk500v2/" \
	"stk500boot_v2_mega2560.hex"     // Debian's arduino-core-avr

typedef struct {
	const char *elf;             // NULL with --board stock (it runs its flash)
	const char *mmcu;
	uint32_t freq;
	uint32_t attach_us;
	double pace;                 // 0: as fast as possible; 1: real time; 2: twice real time
	int io_timeout_ms, spin_us;  // --spin-us: see wire.c
	int verbose, want_stats, auto_reset;
	const char *pty_link, *eeprom_file;
	const char *flash_file;      // --flash: the stock board's flash, kept across runs
	const char *bootloader;
	// --profile FILE: simulated cycles per flash word address while awake (where the
	// firmware's awake time goes, which is what bounds the simulator's speed); written at exit
	const char *profile_file;
	// simavr's run_cycle_limit: how many cycles avr_run_one may execute in one call (it stops
	// earlier at the next cycle timer, a pending interrupt or a change of core state, so a
	// larger limit changes no timing, only how often the per-call overhead is paid). simavr
	// sets it to 1 at every reset; --profile needs 1 (one instruction per call, attributed to
	// its address).
	avr_cycle_count_t run_cycle_limit;
} bridge_opts_t;

extern bridge_opts_t O;         // as parsed (bridge.c)

// 0: run; 1: --help was printed (exit 0); -1: bad usage, said on stderr (exit 2).
int options_parse(int argc, char **argv, bridge_opts_t *o, bridge_t *b);

#endif
