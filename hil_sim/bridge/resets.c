// What a reset of the simulated MCU does, and what the bridge puts back after simavr's own reset:
// the reset flags of the kind commanded, RAM noise after a power-on, the fuses' start-up hold,
// pin edges cut at the reset, the UART flags, and the reset event the plant is told of.
#include "bridge.h"          // B, board_startup_cycles, pins_reset_fixup, uart_clear_flags
#include "resets.h"          // declarations
#include "avr_extint.h"      // avr_extint_set_strict_lvl_trig

static void (*core_reset)(avr_t *avr);

void resets_strict_level_trigger_off(avr_t *avr)
{
	// INT4/INT5 share pins with OC3B/OC3C; the level-trigger emulation would poll every
	// cycle while such a pin is low (gotcha 1 of hil.md)
	for (int i = 0; i < 8; i++)
		avr_extint_set_strict_lvl_trig(avr, (uint8_t)i, 0);
}

// MCUSR: the register holding the reset flags (data address 0x54 on the ATmega2560)
static uint8_t mcusr(avr_t *avr) { return avr->data[avr->reset_flags.porf.reg]; }

// A power-on leaves SRAM and the register file random (simavr's reset keeps them): a firmware
// that tells a warm reset by what survived in RAM must see a cold one here. Seeded by the cycle
// count, so that a run stays a function of its inputs.
static void scramble_ram(avr_t *avr)
{
	uint64_t x = avr->cycle * 0x9E3779B97F4A7C15ull + 1;
	for (uint32_t a = 0; a <= avr->ramend; a++) {
		if (a == 0x20)
			a = avr->ioend + 1;       // I/O registers: avr_reset gave them their reset values
		x ^= x << 13;
		x ^= x >> 7;
		x ^= x << 17;
		avr->data[a] = (uint8_t)(x >> 24);
	}
}

// Reported kind of the reset just done: what was injected, else what simavr's own reset left.
static uint8_t reset_kind(avr_t *avr, int injected)
{
	static const uint8_t of_injected[INJECT_KINDS] = { RESET_EXTERNAL, RESET_WATCHDOG,
		RESET_BROWN_OUT, RESET_POWER_ON, RESET_PORT_OPEN };
	if (injected >= 0)
		return of_injected[injected];
	return avr_regbit_get(avr, avr->reset_flags.wdrf) ? RESET_WATCHDOG : RESET_OTHER;
}

// Called after every avr_run() that went through avr_reset(): put back what a reset undoes.
void resets_after(avr_cycle_count_t run_cycle_limit)
{
	avr_t *avr = B.avr;
	int injected = B.external_reset - 1;
	B.reset_seen = 0;
	switch (injected) {
	case INJECT_PIN:
	case INJECT_PORT_OPEN:                 // DTR pulls RESET low through the board's capacitor
		avr_regbit_set(avr, avr->reset_flags.extrf);
		break;
	case INJECT_WATCHDOG:
		avr_regbit_set(avr, avr->reset_flags.wdrf);   // as the watchdog's own reset leaves it
		break;
	case INJECT_BROWN_OUT:
		avr_regbit_set(avr, avr->reset_flags.borf);
		break;
	case INJECT_POWER_ON:
		avr_regbit_set(avr, avr->reset_flags.porf);
		scramble_ram(avr);
		break;
	default:
		break;
	}
	if (B.board_stock)   // the start-up time-out of the fuses: the core waits, pins are inputs
		B.hold_until = avr->cycle + (avr_cycle_count_t)board_startup_cycles(B.fuses[0],
			avr->frequency, injected == INJECT_POWER_ON);
	uint8_t m = mcusr(avr);
	B.in_reset_fixup = 1;
	pins_reset_fixup(&B);
	B.in_reset_fixup = 0;
	resets_strict_level_trigger_off(avr);
	avr->run_cycle_limit = run_cycle_limit;   // avr_cycle_timer_reset put back 1
	uart_clear_flags(&B);
	B.tx_frame.pos = 0;          // a frame cut by the reset: the next byte starts afresh
	if (B.n_reset_ev >= RESET_EVENTS_MAX) {
		B.resets_lost++;
		return;
	}
	reset_event_t *e = &B.reset_ev[B.n_reset_ev++];
	e->cycle = avr->cycle;
	e->mcusr = m;
	e->kind = reset_kind(avr, injected);
}

static void reset_hook(avr_t *avr)
{
	B.reset_seen = 1;
	if (core_reset)
		core_reset(avr);
}

// A commanded reset, kind INJECT_*: the RESET pin (MCUSR.EXTRF), a watchdog time-out (WDRF),
// a brown-out (BORF), a power cycle (PORF, RAM lost) or the port's DTR (EXTRF).
void resets_inject(avr_cycle_count_t run_cycle_limit, uint32_t kind)
{
	B.external_reset = (int)kind + 1;
	avr_reset(B.avr);
	if (B.reset_seen)
		resets_after(run_cycle_limit);
	B.external_reset = 0;
}

void resets_install(avr_t *avr)
{
	core_reset = avr->reset;
	avr->reset = reset_hook;
	resets_strict_level_trigger_off(avr);
}
