// scout-bridge: an ATmega2560 ELF on libsimavr, advanced in simulated time in lockstep with a plant.
// Protocol on stdin/stdout: hil_sim/PROTOCOL.md. Diagnostics go to stderr only.
#include <errno.h>           // errno, EINTR
#include <signal.h>          // sigaction
#include <stdarg.h>          // va_list (simavr's logger)
#include <stdio.h>           // fprintf
#include <stdlib.h>          // calloc
#include <string.h>          // memcpy, strcmp
#include <sys/stat.h>        // lstat, S_ISLNK
#include <time.h>            // clock_gettime, clock_nanosleep
#include <unistd.h>          // read, write, dup, dup2, symlink
#include "bridge.h"          // bridge_t, pins_*, uart_*
#include "options.h"         // bridge_opts_t, options_parse
#include "wire.h"            // wire_*, put_* / get_*, now_s
#include "resets.h"          // resets_install, resets_after, resets_inject
#include "plant_run.h"       // plant_load, plant_run: the plant stepped here
#include "sim_avr.h"         // avr_make_mcu_by_name, avr_init, avr_run, avr_reset
#include "sim_elf.h"         // elf_read_firmware, avr_load_firmware
#include "sim_io.h"          // avr_io_getirq
#include "avr_adc.h"         // AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0

#define MAX_PEEK 8704u              // all of the ATmega2560's data space

bridge_t B;

static int proto_out = -1;
static bridge_opts_t O;
static uint64_t *profile, *profile_n;     // --profile: cycles, executions
static volatile sig_atomic_t stop_requested = 0;
static avr_irq_t *adc_irq[N_ADC];
static uint8_t payload[MAX_PAYLOAD];
static uint32_t log_count = 0;

// statistics (stderr only: wall time must never reach the deterministic protocol stream)
static struct { uint64_t ticks, cycles, asleep, halted, held; double wall, sim, wait; } st;

static void on_signal(int sig) { (void)sig; stop_requested = 1; }

// simavr's log, bounded: a firmware that floods it must not flood the plant's stderr.
static void bridge_logger(avr_t *avr, const int level, const char *fmt, va_list ap)
{
	(void)avr;
	if (level > (O.verbose ? LOG_TRACE : LOG_ERROR))
		return;
	if (++log_count == 200)
		fprintf(stderr, "scout-bridge: further simavr messages suppressed\n");
	if (log_count >= 200)
		return;
	fprintf(stderr, "simavr: ");
	vfprintf(stderr, fmt, ap);
}

// The firmware put the core to sleep: let simulated time jump instead of waiting in wall time.
// simavr then advances the clock by 1 + how_long cycles: counted for --stats (the firmware's
// awake share bounds the speed: simavr spends its time on the awake cycles)
static void bridge_sleep(avr_t *avr, avr_cycle_count_t how_long) { (void)avr; st.asleep += 1 + how_long; }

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

static int send_hello(void)
{
	uint8_t *p = wire_out();
	size_t n = 0;
	n += put_u32(p + n, PROTO_VERSION);
	n += put_u32(p + n, B.avr->frequency);
	n += put_u8(p + n, N_SERVO);
	n += put_u8(p + n, N_ADC);
	n += put_u8(p + n, (uint8_t)B.n_markers);
	n += put_u8(p + n, (uint8_t)B.uart_mode);
	n += put_u32(p + n, B.attach_window_cycles);
	size_t l = strlen(B.pty_name);
	memcpy(p + n, B.pty_name, l);
	n += l;
	return wire_send(MSG_HELLO, n);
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
		n_tx = ring_used(&B.tx);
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
	n += put_u32(p + n, ring_used(&B.rx));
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
	for (uint32_t i = 0; i < n_tx; i++)
		p[n++] = ring_get(&B.tx);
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

void tick_pace(void)
{
	if (O.pace > 0)
		pace_to_wall();
}

// One tick: the ADC at mv (mV), host bytes (stream mode), optionally a reset reset_at cycles
// in (NO_RESET: none; bits 24..31 the INJECT_* kind), `cycles` cycles run. Checked by callers.
static avr_cycle_count_t nominal;      // where the ticks so far end (a reset does not move it)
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

static int do_tick(size_t len)
{
	if (len < TICK_HEAD_BYTES) {
		wire_error("TICK payload shorter than 22 bytes");
		return -1;
	}
	uint32_t cycles = get_u32(payload), reset_at = get_u32(payload + 4);
	uint16_t n_uart = get_u16(payload + 20);
	if ((size_t)TICK_HEAD_BYTES + n_uart != len) {
		wire_error("TICK payload length does not match its UART byte count");
		return -1;
	}
	if (tick_check(cycles, reset_at, n_uart) < 0)
		return -1;
	uint16_t mv[N_ADC];
	for (int i = 0; i < N_ADC; i++)
		mv[i] = get_u16(payload + 8 + 2 * i);
	tick_run(mv, payload + TICK_HEAD_BYTES, n_uart, reset_at, cycles);
	return wire_send(MSG_TICK_REPLY, tick_reply(wire_out(), 1));
}

static int do_peek(size_t len)
{
	if (len != 4) {
		wire_error("PEEK payload must be 4 bytes");
		return -1;
	}
	uint16_t addr = get_u16(payload), n = get_u16(payload + 2);
	if (n > MAX_PEEK || (uint32_t)addr + n > (uint32_t)B.avr->ramend + 1) {
		wire_error("PEEK outside the data space");
		return -1;
	}
	put_u16(wire_out(), addr);
	memcpy(wire_out() + 2, B.avr->data + addr, n);
	return wire_send(MSG_PEEK_REPLY, (size_t)n + 2);
}

// "byte_address cycles executions" per line for every address that ran, written whole or not at all
static int profile_write(avr_t *avr)
{
	char tmp[4096];
	snprintf(tmp, sizeof tmp, "%s.tmp", O.profile_file);
	FILE *f = fopen(tmp, "w");
	if (!f)
		return -1;
	fprintf(f, "# scout-bridge --profile: byte address, simulated cycles while awake, executions\n");
	for (uint32_t w = 0; w <= avr->flashend / 2; w++)
		if (profile_n[w])
			fprintf(f, "%06x %llu %llu\n", (unsigned)(2 * w), (unsigned long long)profile[w],
				(unsigned long long)profile_n[w]);
	if (fclose(f) != 0 || rename(tmp, O.profile_file) != 0) {
		unlink(tmp);
		return -1;
	}
	return 0;
}

int main(int argc, char **argv)
{
	// the protocol owns the original stdout; anything simavr prints lands on stderr
	proto_out = dup(1);
	dup2(2, 1);
	int opt = options_parse(argc, argv, &O, &B);
	if (opt != 0)
		return opt > 0 ? 0 : 2;
	wire_setup(0, proto_out, O.io_timeout_ms, O.spin_us, &stop_requested);
	wire_spin(O.pace == 0.0);

	struct sigaction sa = { 0 };
	sa.sa_handler = on_signal;
	sigaction(SIGINT, &sa, NULL);
	sigaction(SIGTERM, &sa, NULL);
	signal(SIGPIPE, SIG_IGN);
	avr_global_logger_set(bridge_logger);

	elf_firmware_t fw;
	memset(&fw, 0, sizeof fw);
	if (O.elf && (elf_read_firmware(O.elf, &fw) != 0 || fw.flashsize == 0)) {
		fprintf(stderr, "scout-bridge: cannot read firmware %s\n", O.elf);
		return 1;
	}
	if (fw.mmcu[0] && strcmp(fw.mmcu, O.mmcu)) {
		fprintf(stderr, "scout-bridge: the ELF is built for %s, not %s\n", fw.mmcu, O.mmcu);
		return 1;
	}
	snprintf(fw.mmcu, sizeof fw.mmcu, "%s", O.mmcu);
	if (!fw.frequency)
		fw.frequency = O.freq;        // a bare ELF carries no clock (gotcha 3)
	avr_t *avr = avr_make_mcu_by_name(fw.mmcu);
	if (!avr) {
		fprintf(stderr, "scout-bridge: simavr has no core %s\n", fw.mmcu);
		return 1;
	}
	B.avr = avr;
	B.port_watch = -1;
	avr_init(avr);
	if (O.elf)
		avr_load_firmware(avr, &fw);
	else {
		avr->frequency = fw.frequency;
		memcpy(avr->fuse, B.fuses, sizeof B.fuses);
		avr->lockbits = 0x0F;      // as Arduino burns it: SPM may not write the boot section
		if (board_load_flash(&B, O.flash_file, O.bootloader) < 0)
			return 1;
		avr->reset_pc = board_reset_vector(B.fuses[1]);
		avr->pc = avr->reset_pc;
		// switched on: the power-on start-up time of the fuses before the first instruction
		B.hold_until = avr->cycle + (avr_cycle_count_t)board_startup_cycles(B.fuses[0],
			avr->frequency, 1);
	}
	if (!fw.vcc) avr->vcc = 5000;
	if (!fw.avcc) avr->avcc = 5000;   // AVcc reference: mV * 1023 / 5000 reads back exactly
	if (!fw.aref) avr->aref = 5000;
	if (O.eeprom_file && board_load_eeprom(avr, O.eeprom_file) < 0) {
		fprintf(stderr, "scout-bridge: cannot load EEPROM from %s\n", O.eeprom_file);
		return 1;
	}
	avr->sleep = bridge_sleep;
	if (O.profile_file && (!(profile = calloc(avr->flashend / 2 + 1, sizeof *profile)) ||
			!(profile_n = calloc(avr->flashend / 2 + 1, sizeof *profile_n)))) {
		fprintf(stderr, "scout-bridge: no memory for --profile\n");
		return 1;
	}
	resets_install(avr);
	avr->run_cycle_limit = O.run_cycle_limit;
	B.attach_window_cycles = (uint32_t)((uint64_t)O.attach_us * avr->frequency / 1000000u);
	for (int i = 0; i < N_ADC; i++)
		adc_irq[i] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + i);
	if (pins_attach(&B) < 0 || uart_attach(&B) < 0)
		return 1;
	B.pty_master = B.pty_slave = -1;
	if (B.uart_mode == UART_PTY) {
		if (uart_open_pty(&B) < 0)
			return 1;
		fprintf(stderr, "scout-bridge: UART0 on %s\n", B.pty_name);
		if (O.auto_reset && board_watch_port(&B) < 0)
			return 1;
		if (O.pty_link) {
			struct stat sb;
			if (lstat(O.pty_link, &sb) == 0 && S_ISLNK(sb.st_mode))
				unlink(O.pty_link);     // a stale link of an earlier run; never a real file
			if (symlink(B.pty_name, O.pty_link) < 0)
				fprintf(stderr, "scout-bridge: cannot link %s: %s\n", O.pty_link, strerror(errno));
			else
				fprintf(stderr, "scout-bridge: %s -> %s\n", O.pty_link, B.pty_name);
		}
	}
	if (send_hello() < 0)
		return 1;

	int rc = 0;
	avr_cycle_count_t c0 = avr->cycle;
	nominal = avr->cycle;
	double t0 = now_s();
	uint8_t hdr[4];
	while (!stop_requested) {
		double tw = now_s();
		if (wire_read(hdr, 4) < 0)
			break;
		size_t len = get_u16(hdr + 2);
		if (wire_read(payload, len) < 0)
			break;
		st.wait += now_s() - tw;
		if (hdr[0] == MSG_TICK) {
			if (do_tick(len) < 0) { rc = 1; break; }
			tick_pace();
		} else if (hdr[0] == MSG_RUN) {
			if (plant_run(payload, len) < 0) { rc = 1; break; }
		} else if (hdr[0] == MSG_PLANT) {
			if (plant_load(payload, len) < 0) { rc = 1; break; }
		} else if (hdr[0] == MSG_PEEK) {
			if (do_peek(len) < 0) { rc = 1; break; }
		} else if (hdr[0] == MSG_PACE) {
			double x;
			if (len != 8 || (memcpy(&x, payload, 8), !(x >= 0.0 && x <= 1e6))) {
				wire_error("PACE payload must be one f64 in 0..1e6");
				rc = 1;
				break;
			}
			O.pace = x;
			pace_started = 0;
			wire_spin(O.pace == 0.0);
		} else if (hdr[0] == MSG_QUIT) {
			put_u64(wire_out(), avr->cycle);
			wire_send(MSG_BYE, 8);
			break;
		} else {
			wire_error("unknown message type");
			rc = 1;
			break;
		}
	}
	if (O.flash_file && board_save_flash(&B, O.flash_file) < 0) {
		fprintf(stderr, "scout-bridge: cannot save the flash to %s: %s\n", O.flash_file, strerror(errno));
		rc = 1;
	}
	if (O.eeprom_file && board_save_eeprom(avr, O.eeprom_file) < 0) {
		fprintf(stderr, "scout-bridge: cannot save EEPROM to %s\n", O.eeprom_file);
		rc = 1;
	}
	if (profile && profile_write(avr) < 0) {
		fprintf(stderr, "scout-bridge: cannot write profile %s: %s\n", O.profile_file, strerror(errno));
		rc = 1;
	}
	st.wall = now_s() - t0;
	st.cycles = avr->cycle - c0;
	if (O.want_stats) {
		double simsec = (double)st.cycles / avr->frequency;
		fprintf(stderr,
			"scout-bridge: %llu ticks, %.3f s simulated in %.3f s wall: %.1fx real time\n"
			"scout-bridge: simulating %.3f s (effective %.1f MHz), waiting for the plant %.3f s\n"
			"scout-bridge: per tick: %.1f us simulating, %.1f us waiting\n",
			(unsigned long long)st.ticks, simsec, st.wall, st.wall > 0 ? simsec / st.wall : 0.0,
			st.sim, st.sim > 0 ? st.cycles / st.sim / 1e6 : 0.0, st.wait,
			st.ticks ? 1e6 * st.sim / st.ticks : 0.0, st.ticks ? 1e6 * st.wait / st.ticks : 0.0);
		uint64_t awake = st.cycles - st.asleep - st.halted - st.held;
		fprintf(stderr, "scout-bridge: firmware awake %.2f %% of the simulated cycles (%llu of %llu), "
			"simulated at %.1f MHz\n", st.cycles ? 100.0 * awake / st.cycles : 0.0,
			(unsigned long long)awake, (unsigned long long)st.cycles,
			st.sim > 0 ? awake / st.sim / 1e6 : 0.0);
	}
	if (O.pty_link && B.uart_mode == UART_PTY) {
		char target[sizeof B.pty_name];
		ssize_t n = readlink(O.pty_link, target, sizeof target - 1);
		if (n > 0 && (target[n] = 0, !strcmp(target, B.pty_name)))
			unlink(O.pty_link);
	}
	return rc;
}
