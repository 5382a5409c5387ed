// One tick of the simulated MCU (hil_sim/PROTOCOL.md "TICK"): the inputs set, the core run to
// the tick's end on a nominal grid, the reply, the pacing to the wall clock. For TICK
// (bridge.c) and for the ticks of a RUN (plant_run.c).
#include <errno.h>           // EINTR
#include <time.h>            // clock_nanosleep
#include "bridge.h"          // B, st, profile, adc_irq, uart_*
#include "options.h"         // O: pace, run_cycle_limit
#include "resets.h"          // resets_after, resets_inject
#include "wire.h"            // put_*, now_s, wire_error
#include "sim_avr.h"         // avr_run, avr_cycle_timer_*

static avr_cycle_count_t tick_end_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
	(void)avr; (void)when; (void)param;
	return 0;
}

static int halted(int state)
{
	return state == cpu_Done || state == cpu_Crashed || state == cpu_Stopped || state == cpu_Limbo;
}

// Run until avr->cycle reaches target. A cycle timer at the target bounds each sleep, so a
// sleeping core wakes exactly there; a halted core just lets the time pass.
static void run_until(avr_cycle_count_t target)
{
	avr_t *avr = B.avr;
	if (avr->cycle >= target)
		return;
	avr_cycle_timer_register(avr, target - avr->cycle, tick_end_timer, NULL);
	while (avr->cycle < target) {
		if (avr->cycle < B.hold_until) {    // held in reset: time passes, nothing runs
			avr_cycle_count_t to = B.hold_until < target ? B.hold_until : target;
			st.held += to - avr->cycle;
			avr->cycle = to;
			continue;
		}
		if (halted(avr->state)) {
			st.halted += target - avr->cycle;
			avr->cycle = target;
			break;
		}
		if (profile && avr->state == cpu_Running) {
			uint32_t pc = avr->pc;
			avr_cycle_count_t c = avr->cycle;
			uint64_t slept = st.asleep;
			// one instruction and any interrupt entry after it; a SLEEP also sleeps in this
			// call (bridge_sleep counts that part, which is not awake time)
			avr_run(avr);
			if ((pc >> 1) <= avr->flashend >> 1) {
				profile[pc >> 1] += avr->cycle - c - (st.asleep - slept);
				profile_n[pc >> 1]++;
			}
		} else
			avr_run(avr);
		if (B.reset_seen) {
			resets_after(O.run_cycle_limit);     // the reset emptied the cycle-timer pool
			if (avr->cycle < target)
				avr_cycle_timer_register(avr, target - avr->cycle, tick_end_timer, NULL);
		}
	}
	avr_cycle_timer_cancel(avr, tick_end_timer, NULL);
}

// A TICK_REPLY's payload, as of now, into p (at most MAX_PAYLOAD bytes). With `take` it takes
// the marker edges since the last reply that took them and, in stream mode, the UART bytes the
// firmware sent; without, they wait for a later reply (a RUN's ticks before its last)
size_t tick_reply(uint8_t *p, int take)
{
	size_t n = 0;
	avr_t *avr = B.avr;
	uint32_t n_tx = 0, n_mark = take ? B.n_marker_ev : 0;
	if (B.uart_mode == UART_STREAM && take) {
		n_tx = uart_tx_waiting(&B);
		if (n_tx > TX_PER_REPLY_MAX)
			n_tx = TX_PER_REPLY_MAX;
	}
	n += put_u64(p + n, avr->cycle);
	n += put_u8(p + n, (uint8_t)avr->state);
	n += put_u8(p + n, (uint8_t)B.led_level);
	n += put_u8(p + n, (uint8_t)B.n_reset_ev);
	n += put_u8(p + n, B.tx_frame_ends != B.tx_frame_ends_tick);    // TICK_REPLY.frame_end
	n += put_u16(p + n, (uint16_t)n_mark);
	n += put_u16(p + n, (uint16_t)n_tx);
	n += put_u32(p + n, B.markers_lost + B.resets_lost);
	for (int i = 0; i < N_SERVO; i++) {
		servo_cap_t *s = &B.servo[i];
		uint8_t flags = 0;
		if (s->ever && avr->cycle - s->last_fall <= B.attach_window_cycles)
			flags |= SERVO_ATTACHED;
		if (s->level)
			flags |= SERVO_PIN_HIGH;
		if (s->last_truncated)
			flags |= SERVO_TRUNCATED;
		if (s->ever)
			flags |= SERVO_EVER;
		n += put_u64(p + n, s->last_rise);
		n += put_u32(p + n, s->last_width);
		n += put_u8(p + n, (uint8_t)(s->n_new > 255 ? 255 : s->n_new));
		n += put_u8(p + n, flags);
	}
	n += put_u32(p + n, B.tx_total);
	n += put_u32(p + n, B.rx_fed_total);
	n += put_u32(p + n, B.rx_dropped_total);
	n += put_u32(p + n, uart_rx_waiting(&B));
	n += put_u32(p + n, B.tx_dropped_total);
	for (uint32_t i = 0; i < B.n_reset_ev; i++) {
		n += put_u64(p + n, B.reset_ev[i].cycle);
		n += put_u8(p + n, B.reset_ev[i].kind);
		n += put_u8(p + n, B.reset_ev[i].mcusr);
	}
	for (uint32_t i = 0; i < n_mark; i++) {
		n += put_u64(p + n, B.marker_ev[i].cycle);
		n += put_u8(p + n, B.marker_ev[i].index);
		n += put_u8(p + n, B.marker_ev[i].level);
	}
	if (take)
		B.n_marker_ev = 0;
	uart_tx_take(&B, p + n, n_tx);
	n += n_tx;
	return n;
}

// --pace: hold each reply until wall time catches up with simulated time / pace. The clock
// starts at the first TICK; a lag beyond 0.2 s (a slow plant) is forgiven, not caught up in
// a burst.
static int pace_started = 0;           // PACE clears it: the clock restarts at the next TICK
static void pace_to_wall(void)
{
	static double t0;
	static avr_cycle_count_t c0;
	double now = now_s();
	if (!pace_started) {
		pace_started = 1;
		t0 = now;
		c0 = B.avr->cycle;
		return;
	}
	double sim = (double)(B.avr->cycle - c0) / (double)B.avr->frequency;
	double target = t0 + sim / O.pace;
	if (target < now - 0.2) {
		t0 += now - 0.2 - target;
		return;
	}
	if (target <= now)
		return;
	struct timespec ts;
	ts.tv_sec = (time_t)target;
	ts.tv_nsec = (long)((target - (double)ts.tv_sec) * 1e9);
	while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR && !stop_requested)
		;
}

void tick_pace_restart(void) { pace_started = 0; }

void tick_pace(void)
{
	if (O.pace > 0)
		pace_to_wall();
}

static avr_cycle_count_t nominal;      // where the ticks so far end (a reset does not move it)

void tick_clock_start(void) { nominal = B.avr->cycle; }

// One tick: the ADC at mv (mV), host bytes (stream mode), optionally a reset reset_at cycles
// in (NO_RESET: none; bits 24..31 the INJECT_* kind), `cycles` cycles run. Checked by callers.
void tick_run(const uint16_t *mv, const uint8_t *uart, size_t n_uart, uint32_t reset_at,
	      uint32_t cycles)
{
	double t0 = now_s();
	uint32_t reset_kind = reset_at >> 24;
	reset_at = reset_at == NO_RESET ? NO_RESET : reset_at & 0x00FFFFFFu;
	pins_tick_begin(&B);
	B.n_reset_ev = 0;
	B.tx_frame_ends_tick = B.tx_frame_ends;
	if (board_port_opened(&B) > 0)     // a client opened the pty: the DTR auto-reset, now
		resets_inject(O.run_cycle_limit, INJECT_PORT_OPEN);
	for (int i = 0; i < N_ADC; i++)
		avr_raise_irq(adc_irq[i], mv[i] > 5000 ? 5000 : mv[i]);
	if (B.uart_mode == UART_STREAM)
		uart_host_bytes(&B, uart, n_uart);
	else
		uart_pty_pull(&B);
	uart_feed(&B);
	avr_cycle_count_t start = nominal;
	nominal = start + cycles;
	if (reset_at != NO_RESET) {
		run_until(start + reset_at);
		resets_inject(O.run_cycle_limit, reset_kind);
		uart_feed(&B);
	}
	run_until(nominal);
	uart_feed(&B);
	if (B.uart_mode == UART_PTY)
		uart_pty_push(&B);
	st.ticks++;
	st.sim += now_s() - t0;
}

// A TICK's fields checked (the same rules bind a RUN's first tick): 0, or -1 with ERROR sent
int tick_check(uint32_t cycles, uint32_t reset_at, size_t n_uart)
{
	if (reset_at != NO_RESET && (reset_at >> 24) >= INJECT_KINDS) {
		wire_error("TICK reset kind (reset_at bits 24..31) must be 0..4");
		return -1;
	}
	if (cycles == 0 || cycles > MAX_TICK_CYCLES) {
		wire_error("TICK length must be 1..16000000 cycles");
		return -1;
	}
	if (reset_at != NO_RESET && (reset_at & 0x00FFFFFFu) >= cycles) {
		wire_error("TICK reset_at must be below the tick length (or 0xFFFFFFFF)");
		return -1;
	}
	if (n_uart && B.uart_mode != UART_STREAM) {
		wire_error("TICK carries UART bytes but the bridge runs with --uart pty");
		return -1;
	}
	return 0;
}

