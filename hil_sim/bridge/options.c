// scout-bridge's command line (usage below): parsed and checked as a whole before the simulated
// board is made, so a mistake costs nothing and names the option.
#include <getopt.h>          // getopt_long
#include <stdio.h>           // fprintf, sscanf
#include <stdlib.h>          // strtod, strtoul, strtol, strtoull
#include <string.h>          // strcmp, strlen, strtok, memcpy
#include "options.h"

static void usage(FILE *f)
{
	fprintf(f,
		"usage: scout-bridge [options] FIRMWARE.elf\n"
		"       scout-bridge --board stock --flash FILE [options]\n"
		"Runs the ELF on a simulated ATmega2560 in lockstep with a plant on stdin/stdout\n"
		"(binary protocol: hil_sim/PROTOCOL.md). UART0 is a pseudo-terminal unless --uart stream.\n"
		"  --board direct|stock   direct (default): the ELF is the flash, reset starts it;\n"
		"                         stock: a Mega 2560 as shipped: fuses FF/D8/FD, the stk500v2\n"
		"                         bootloader runs at every reset, the flash is FILE\n"
		"  --flash FILE           stock: the flash, loaded when FILE exists (else erased below the\n"
		"                         bootloader), written back at exit\n"
		"  --bootloader HEX       stock: the bootloader of an erased flash (default Debian's\n"
		"                         " STOCK_BOOTLOADER ")\n"
		"  --fuses LO,HI,EXT      stock: fuse bytes in hex (default FF,D8,FD)\n"
		"  --auto-reset on|off    reset when a client opens the pty, as the Mega's DTR circuit does\n"
		"                         (default: on with --board stock, off otherwise)\n"
		"  --uart pty|stream      UART0 on a pty (default) or carried in the TICK messages\n"
		"  --pace X               run at X times real time (1 = real time); default 0 = flat out\n"
		"  --servo-pins LIST      6 pins, default H3,H4,H5,L3,L4,L5 (left j1..3, right j1..3)\n"
		"  --marker-pins LIST     up to 8 pins whose edges are stamped, default A0,A1\n"
		"  --led-pin PIN          default B7 (Mega D13)\n"
		"  --attach-window-us N   a servo is attached while its last pulse ended < N us ago (30000)\n"
		"  --hold-rx              keep host bytes while the receiver is off (default: drop them)\n"
		"  --pty-link PATH        also make PATH a symlink to the pty slave\n"
		"  --eeprom FILE          load the EEPROM from FILE (if it exists), save it there at exit\n"
		"  --io-timeout-ms N      give up after N ms without plant traffic (60000)\n"
		"  --mmcu NAME --freq HZ  core and clock when the ELF has no .mmcu section\n"
		"  --stats                print speed figures to stderr at exit\n"
		"  --profile FILE         write simulated cycles per instruction address (awake) to FILE\n"
		"  --run-cycle-limit N    cycles simavr may run per call (default 1000000; 1 = one\n"
		"                         instruction per call, simavr's own default; same timing)\n"
		"  --spin-us N            poll this long for the plant's next message before sleeping\n"
		"                         (default 200; 0: sleep at once; wall time only)\n"
		"  -v                     simavr trace messages to stderr\n"
		"example: scout-bridge --uart stream --stats build/firmware/scout.elf\n");
}

static int parse_pin_list(const char *s, pin_t *out, int max, int *count)
{
	char buf[128];
	if (strlen(s) >= sizeof buf)
		return -1;
	strcpy(buf, s);
	int n = 0;
	for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
		if (n >= max || pin_parse(tok, &out[n]) < 0)
			return -1;
		n++;
	}
	*count = n;
	return 0;
}

int options_parse(int argc, char **argv, bridge_opts_t *o, bridge_t *b)
{
	*o = (bridge_opts_t){ .mmcu = "atmega2560", .freq = 16000000, .attach_us = 30000,
		.io_timeout_ms = 60000, .spin_us = 200, .bootloader = STOCK_BOOTLOADER,
		.run_cycle_limit = 1000000 };
	const char *servo_pins = "H3,H4,H5,L3,L4,L5", *marker_pins = "A0,A1", *led_pin = "B7";
	const char *uart = "pty";
	const char *board = "direct", *fuses = NULL, *auto_reset = NULL;
	enum { O_BOARD = 200, O_FLASH, O_BOOTLOADER, O_FUSES, O_AUTO_RESET, O_UART = 256, O_PACE, O_SERVO, O_MARKER, O_LED, O_ATTACH, O_HOLD, O_LINK, O_TIMEOUT,
		O_MMCU, O_FREQ, O_STATS, O_EEPROM, O_PROFILE, O_RUN_LIMIT, O_SPIN };
	static const struct option opts[] = {
		{ "uart", 1, 0, O_UART }, { "pace", 1, 0, O_PACE }, { "servo-pins", 1, 0, O_SERVO },
		{ "marker-pins", 1, 0, O_MARKER }, { "led-pin", 1, 0, O_LED },
		{ "attach-window-us", 1, 0, O_ATTACH }, { "hold-rx", 0, 0, O_HOLD },
		{ "pty-link", 1, 0, O_LINK }, { "io-timeout-ms", 1, 0, O_TIMEOUT },
		{ "mmcu", 1, 0, O_MMCU }, { "freq", 1, 0, O_FREQ }, { "stats", 0, 0, O_STATS },
		{ "eeprom", 1, 0, O_EEPROM }, { "profile", 1, 0, O_PROFILE },
		{ "run-cycle-limit", 1, 0, O_RUN_LIMIT }, { "spin-us", 1, 0, O_SPIN },
		{ "board", 1, 0, O_BOARD }, { "flash", 1, 0, O_FLASH }, { "bootloader", 1, 0, O_BOOTLOADER },
		{ "fuses", 1, 0, O_FUSES }, { "auto-reset", 1, 0, O_AUTO_RESET },
		{ "help", 0, 0, 'h' }, { 0, 0, 0, 0 } };
	int c;
	while ((c = getopt_long(argc, argv, "hv", opts, NULL)) != -1) {
		switch (c) {
		case O_BOARD: board = optarg; break;
		case O_FLASH: o->flash_file = optarg; break;
		case O_BOOTLOADER: o->bootloader = optarg; break;
		case O_FUSES: fuses = optarg; break;
		case O_AUTO_RESET: auto_reset = optarg; break;
		case O_UART: uart = optarg; break;
		case O_PACE: o->pace = strtod(optarg, NULL); break;
		case O_SERVO: servo_pins = optarg; break;
		case O_MARKER: marker_pins = optarg; break;
		case O_LED: led_pin = optarg; break;
		case O_ATTACH: o->attach_us = (uint32_t)strtoul(optarg, NULL, 10); break;
		case O_HOLD: b->hold_rx_while_disabled = 1; break;
		case O_LINK: o->pty_link = optarg; break;
		case O_TIMEOUT: o->io_timeout_ms = (int)strtol(optarg, NULL, 10); break;
		case O_MMCU: o->mmcu = optarg; break;
		case O_FREQ: o->freq = (uint32_t)strtoul(optarg, NULL, 10); break;
		case O_STATS: o->want_stats = 1; break;
		case O_EEPROM: o->eeprom_file = optarg; break;
		case O_PROFILE: o->profile_file = optarg; break;
		case O_RUN_LIMIT: o->run_cycle_limit = strtoull(optarg, NULL, 10); break;
		case O_SPIN: o->spin_us = (int)strtol(optarg, NULL, 10); break;
		case 'v': o->verbose = 1; break;
		case 'h': usage(stdout); return 1;
		default: usage(stderr); return -1;
		}
	}
	if (strcmp(board, "direct") && strcmp(board, "stock")) {
		fprintf(stderr, "scout-bridge: --board must be direct or stock\n");
		return -1;
	}
	b->board_stock = !strcmp(board, "stock");
	if (b->board_stock ? optind != argc : optind != argc - 1) {
		if (b->board_stock)
			fprintf(stderr, "scout-bridge: --board stock runs what its flash holds: no ELF "
				"(program it through the o->bootloader: make flash PORT=...)\n");
		usage(stderr);
		return -1;
	}
	if (b->board_stock && !o->flash_file) {
		fprintf(stderr, "scout-bridge: --board stock needs --flash FILE (the board's flash)\n");
		return -1;
	}
	if (!b->board_stock && (o->flash_file || fuses)) {
		fprintf(stderr, "scout-bridge: --flash and --fuses need --board stock\n");
		return -1;
	}
	memcpy(b->fuses, BOARD_SHIPPED_FUSES, sizeof b->fuses);
	if (fuses) {
		unsigned lo, hi, ext;
		char end;
		if (sscanf(fuses, "%x,%x,%x%c", &lo, &hi, &ext, &end) != 3 || lo > 255 || hi > 255 || ext > 255) {
			fprintf(stderr, "scout-bridge: --fuses wants three hex bytes, e.g. FF,D8,FD\n");
			return -1;
		}
		b->fuses[0] = (uint8_t)lo;
		b->fuses[1] = (uint8_t)hi;
		b->fuses[2] = (uint8_t)ext;
		if (board_startup_cycles(b->fuses[0], 16000000, 1) < 0) {
			fprintf(stderr, "scout-bridge: low fuse %02X: only the crystal oscillator clock "
				"sources (CKSEL 1000..1111) are modelled\n", lo);
			return -1;
		}
	}
	if (auto_reset && strcmp(auto_reset, "on") && strcmp(auto_reset, "off")) {
		fprintf(stderr, "scout-bridge: --auto-reset must be on or off\n");
		return -1;
	}
	o->auto_reset = auto_reset ? !strcmp(auto_reset, "on") : b->board_stock;
	o->elf = b->board_stock ? NULL : argv[optind];
	int n_servo = 0;
	if (strcmp(uart, "pty") && strcmp(uart, "stream")) {
		fprintf(stderr, "scout-bridge: --uart must be pty or stream\n");
		return -1;
	}
	b->uart_mode = strcmp(uart, "stream") ? UART_PTY : UART_STREAM;
	if (auto_reset && o->auto_reset && b->uart_mode != UART_PTY) {
		fprintf(stderr, "scout-bridge: --auto-reset on needs --uart pty (in stream mode a TICK "
			"injects the port-open reset)\n");
		return -1;
	}
	if (parse_pin_list(servo_pins, b->servo_pin, N_SERVO, &n_servo) < 0 || n_servo != N_SERVO ||
			parse_pin_list(marker_pins, b->marker_pin, MAX_MARKERS, &b->n_markers) < 0 ||
			pin_parse(led_pin, &b->led_pin) < 0) {
		fprintf(stderr, "scout-bridge: bad pin list (want e.g. --servo-pins H3,H4,H5,L3,L4,L5)\n");
		return -1;
	}
	if (o->profile_file)
		o->run_cycle_limit = 1;
	if (o->pace < 0 || o->io_timeout_ms <= 0 || o->attach_us == 0 || o->attach_us > 10000000 ||
			o->run_cycle_limit == 0 || o->spin_us < 0 || o->spin_us > 1000000) {
		fprintf(stderr, "scout-bridge: bad --pace, --io-timeout-ms, --attach-window-us, "
			"--run-cycle-limit or --spin-us\n");
		return -1;
	}
	return 0;
}
