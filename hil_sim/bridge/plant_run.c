// PLANT and RUN (hil_sim/PROTOCOL.md): the plant library loaded, then runs of ticks with the
// plant stepped between them, in the order scout_hil.sim.HilSim.step keeps (pipelined):
//   the plant integrates tick k on the pulses of tick k-1, the pots give tick k+1's ADC, the
//   pulses of tick k go to the servos, tick k+1 runs.
// A run stops early, one tick after a tick whose reply the Python side must see: a reset, a
// halted core, the end of a firmware MAVLink frame (stream mode: the host may answer it). The
// reply of the last tick run stays "in flight" as after a TICK: it follows the RUN_REPLY as a
// TICK_REPLY; the RUN_REPLY holds the one before, the reply the Python side hands over.
#include <dlfcn.h>           // dlopen, dlsym
#include <math.h>            // isnan
#include <stdio.h>           // snprintf
#include <string.h>          // memcpy
#include "bridge.h"          // B, tick_run, tick_reply, tick_check, tick_pace
#include "plant_run.h"
#include "wire.h"            // wire_*, put_* / get_*
#include "../scout_hil/plant.h"   // plant_t: the one declaration of the plant's state

static plant_t P;
static int loaded;
static int (*step_fn)(plant_t *, double, int);
static void (*command_fn)(plant_t *, const double *, const double *);
static void (*pots_fn)(plant_t *, const double *, double *);
static uint8_t reply_prev[MAX_PAYLOAD], reply_cur[MAX_PAYLOAD];   // the last two ticks' replies

static int fail(const char *what, const char *detail)
{
	char msg[512];
	snprintf(msg, sizeof msg, "%s%s%s", what, detail ? ": " : "", detail ? detail : "");
	wire_error(msg);
	return -1;
}

// a u16-length-prefixed path at p[*off]; "" for length 0
static int get_path(const uint8_t *p, size_t len, size_t *off, char *out)
{
	if (*off + 2 > len)
		return -1;
	size_t n = get_u16(p + *off);
	*off += 2;
	if (n >= PLANT_PATH_MAX || *off + n > len)
		return -1;
	memcpy(out, p + *off, n);
	out[n] = 0;
	*off += n;
	return 0;
}

static void *open_sym(const char *path, const char *name)
{
	void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
	return h ? dlsym(h, name) : NULL;
}

int plant_load(const uint8_t *p, size_t len)
{
	static char lib[PLANT_PATH_MAX], dyn[PLANT_PATH_MAX], kin[PLANT_PATH_MAX];
	size_t off = 0;
	if (get_path(p, len, &off, lib) || get_path(p, len, &off, dyn) ||
	    get_path(p, len, &off, kin) || off + 4 > len)
		return fail("PLANT payload malformed", NULL);
	uint32_t size = get_u32(p + off);
	off += 4;
	if (size != sizeof(plant_t) || off + size != len)
		return fail("PLANT: plant_t size differs from this bridge's plant.h", NULL);
	size_t (*size_fn)(void) = (size_t (*)(void))open_sym(lib, "plant_size");
	step_fn = (int (*)(plant_t *, double, int))open_sym(lib, "plant_step");
	command_fn = (void (*)(plant_t *, const double *, const double *))open_sym(lib, "plant_command");
	pots_fn = (void (*)(plant_t *, const double *, double *))open_sym(lib, "plant_pots");
	if (!size_fn || !step_fn || !command_fn || !pots_fn)
		return fail("PLANT: cannot load the plant library", dlerror());
	if (size_fn() != sizeof(plant_t))
		return fail("PLANT: the plant library's plant_t differs from this bridge's plant.h", lib);
	memcpy(&P, p + off, size);
	P.accel = (accel_fn)open_sym(dyn, "scout_accel_many");
	P.kin = kin[0] ? (kin_fn)open_sym(kin, "scout_kin_many") : NULL;
	if (!P.accel || (kin[0] && !P.kin))
		return fail("PLANT: cannot load the model's library", dlerror());
	if (P.grasp && !P.kin)
		return fail("PLANT: a grasp needs the kinematics library", NULL);
	if (P.N < 1 || P.N > MAX_CH || P.n_adc != N_ADC || P.nx < 2 * P.N || P.nx > 4 * MAX_CH + 6)
		return fail("PLANT: channel counts out of range", NULL);
	for (int i = 0; i < P.N; i++)
		if (P.ch[i] < 0 || P.ch[i] >= N_SERVO)
			return fail("PLANT: a servo channel outside 0..5", NULL);
	loaded = 1;
	return wire_send(MSG_PLANT_REPLY, 0);
}

static size_t get_f64s(const uint8_t *p, double *v, int n)
{
	memcpy(v, p, sizeof(double) * (size_t)n);     // the plant's own byte order: same machine
	return sizeof(double) * (size_t)n;
}

static size_t put_f64s(uint8_t *p, const double *v, int n)
{
	memcpy(p, v, sizeof(double) * (size_t)n);
	return sizeof(double) * (size_t)n;
}

static int state_len(void) { return P.nx + 1 + 4 * P.N; }

// The state a RUN carries and its RUN_REPLY returns, in their order (PROTOCOL.md): x, t, then
// per servo its target, driving, last pulse, ever driven; copied to or from the wire
static size_t state_copy(uint8_t *wire, int to_wire)
{
	struct { double *v; int n; } f[] = { { P.x, P.nx }, { &P.t, 1 }, { P.target, P.N },
		{ P.driving, P.N }, { P.pulse_us, P.N }, { P.ever, P.N } };
	size_t n = 0;
	for (size_t i = 0; i < sizeof f / sizeof f[0]; i++)
		n += to_wire ? put_f64s(wire + n, f[i].v, f[i].n) : get_f64s(wire + n, f[i].v, f[i].n);
	return n;
}

// the servos' latest complete pulse (us) and attached flag, as the reply of the tick just run
// reports them (bridge.c tick_reply)
static void readings(double *pulse_us, double *attached, double us)
{
	for (int i = 0; i < P.N; i++) {
		const servo_cap_t *s = &B.servo[P.ch[i]];
		pulse_us[i] = (double)s->last_width * us;
		attached[i] = s->ever && B.avr->cycle - s->last_fall <= B.attach_window_cycles;
	}
}

// the tick just run must be seen by the Python side before the next one: it reset the MCU,
// halted the core, or (stream mode, RUN_UNTIL_FRAME) the firmware ended a MAVLink frame or
// sent a byte outside one, which the host may answer. (Marker edges do not stop a RUN: they
// come together with its last reply.)
static int must_stop(uint32_t frame_ends, int until_frame)
{
	return B.n_reset_ev || B.avr->state == cpu_Done ||
		B.avr->state == cpu_Crashed ||
		(until_frame && B.uart_mode == UART_STREAM && B.tx_frame_ends != frame_ends);
}

int plant_run(const uint8_t *p, size_t len)
{
	if (!loaded)
		return fail("RUN before PLANT", NULL);
	if (len < RUN_HEAD_BYTES)
		return fail("RUN payload shorter than its head", NULL);
	uint32_t n = get_u32(p), cycles = get_u32(p + 4), reset_at = get_u32(p + 8);
	uint16_t n_uart = get_u16(p + 12);
	int record = p[14] & RUN_RECORD, until_frame = p[14] & RUN_UNTIL_FRAME;
	double dt;
	memcpy(&dt, p + 16, 8);
	uint32_t substeps = get_u32(p + 24);
	const int N = P.N, nx = P.nx, npos = P.flexible ? 2 * N : N, nxo = nx - 2 * npos;
	const int row = 4 * N + N_ADC + nxo;
	size_t want = RUN_HEAD_BYTES + 8 * ((size_t)state_len() + N_ADC + (size_t)n * N_ADC) + n_uart;
	size_t out_max = 8 + 8 * ((size_t)state_len() + 3 * P.A + N_ADC) +
		(record ? 8 * (size_t)row * n : 0) + TICK_REPLY_FIXED;
	if (n == 0 || len != want)
		return fail("RUN payload length does not match its tick and UART byte counts", NULL);
	if (out_max > MAX_PAYLOAD)
		return fail("RUN asks for more ticks than one RUN_REPLY holds", NULL);
	if (!(dt > 0.0) || substeps == 0)
		return fail("RUN needs dt > 0 and substeps >= 1", NULL);
	if (tick_check(cycles, reset_at, n_uart) < 0)
		return -1;
	size_t off = RUN_HEAD_BYTES + state_copy((uint8_t *)p + RUN_HEAD_BYTES, 0);
	double adc[N_ADC], adc_next[N_ADC], pulse[MAX_CH], att[MAX_CH];
	off += get_f64s(p + off, adc, N_ADC);
	const uint8_t *noise = p + off, *uart = noise + 8 * (size_t)n * N_ADC;
	const double us = 1e6 / (double)B.avr->frequency;
	uint8_t *out = wire_out();
	size_t rows_at = 8 + 8 * ((size_t)state_len() + 3 * P.A + N_ADC), w = rows_at;
	size_t n_prev = 0, n_cur = 0;
	uint32_t done = 0;
	int stopping = 0;
	// A tick the Python side must see ends the RUN one tick later: step() hands a tick's reply
	// over with the next tick already running, so that one runs here too and stays in flight,
	// and the RUN_REPLY carries the reply to hand over (one exchange per firmware frame)
	while (done < n) {
		double nz[N_ADC], r[4 * MAX_CH + N_ADC + 6];
		readings(pulse, att, us);                    // tick k+done's pulses
		if (done > 0) {                              // its reply, kept for RUN_REPLY
			memcpy(reply_prev, reply_cur, n_cur);
			n_prev = n_cur;
		}
		if (step_fn(&P, dt, (int)substeps) < 0) {
			char at[64];
			snprintf(at, sizeof at, "at t = %.6f s", P.t);
			return fail("RUN: the plant's mass matrix is not positive definite", at);
		}
		memcpy(nz, noise + 8 * (size_t)done * N_ADC, sizeof nz);
		pots_fn(&P, nz, adc_next);
		command_fn(&P, pulse, att);
		if (record) {                                // HilSim.Record's row of this tick
			memcpy(r, P.x, 8 * (size_t)N);
			memcpy(r + N, P.x + npos, 8 * (size_t)N);
			memcpy(r + 2 * N, pulse, 8 * (size_t)N);
			memcpy(r + 3 * N, att, 8 * (size_t)N);
			memcpy(r + 4 * N, adc, sizeof adc);
			memcpy(r + 4 * N + N_ADC, P.x + 2 * npos, 8 * (size_t)nxo);
			w += put_f64s(out + w, r, row);
		}
		memcpy(adc, adc_next, sizeof adc);
		uint16_t mv[N_ADC];
		for (int i = 0; i < N_ADC; i++)
			mv[i] = (uint16_t)adc[i];                // 0..5000: the pots clip at AVcc
		uint32_t ends = B.tx_frame_ends;
		tick_run(mv, uart, done ? 0 : n_uart, done ? NO_RESET : reset_at, cycles);
		tick_pace();
		done++;
		if (stopping) {                  // the tick after the one the host must see: in flight
			n_cur = tick_reply(reply_cur, 1);
			break;
		}
		stopping = must_stop(ends, until_frame);
		// the firmware's bytes go with the reply of the tick that ends their frame: the host
		// reads them then, as it would have acted on them then
		n_cur = tick_reply(reply_cur, stopping || done == n);
	}
	size_t h = 0;
	h += put_u32(out + h, done);
	h += put_u32(out + h, (uint32_t)(done > 1 ? n_prev : 0));
	h += state_copy(out + h, 1);
	h += put_f64s(out + h, P.F, 3 * P.A);                 // the grasp force
	h += put_f64s(out + h, adc, N_ADC);              // the ADC of the tick in flight
	memcpy(out + w, reply_prev, done > 1 ? n_prev : 0);
	w += done > 1 ? n_prev : 0;
	if (wire_send(MSG_RUN_REPLY, w) < 0)
		return -1;
	memcpy(wire_out(), reply_cur, n_cur);
	// the host now acts on a frame (hundreds of microseconds): sleep, leave it the CPU
	wire_rest();
	return wire_send(MSG_TICK_REPLY, n_cur);
}
