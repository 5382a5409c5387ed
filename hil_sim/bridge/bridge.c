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

bridge_opts_t O;
bridge_stats_t st;
uint64_t *profile, *profile_n;            // --profile: cycles, executions per flash word
avr_irq_t *adc_irq[N_ADC];

static int proto_out = -1;
volatile sig_atomic_t stop_requested = 0;
static uint8_t payload[MAX_PAYLOAD];
static uint32_t log_count = 0;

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
	tick_clock_start();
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
			tick_pace_restart();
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
