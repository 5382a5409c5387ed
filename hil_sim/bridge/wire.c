// The plant link's framing and its bounded reads and writes (wire.h).
#include <errno.h>           // errno, EINTR
#include <poll.h>            // poll
#include <stdio.h>           // fprintf
#include <string.h>          // memcpy, strlen
#include <unistd.h>          // read, write
#include "protocol.h"        // MAX_PAYLOAD, MSG_ERROR
#include "wire.h"            // declarations

static int proto_in = 0, proto_out = -1, io_timeout_ms = 60000, spin_us = 200, spin = 1;
static volatile sig_atomic_t never;
static volatile sig_atomic_t *stop = &never;
static uint8_t reply[MAX_PAYLOAD + 4];

void wire_setup(int in, int out, int timeout_ms, int spin_for_us, volatile sig_atomic_t *stop_flag)
{
	proto_in = in;
	proto_out = out;
	io_timeout_ms = timeout_ms;
	spin_us = spin_for_us;
	stop = stop_flag;
}

void wire_spin(int on) { spin = on; }

static int skip_spin;                        // the next wait sleeps at once (wire_rest)
void wire_rest(void) { skip_spin = 1; }

static int io_wait(int fd, short ev)
{
	struct pollfd p = { .fd = fd, .events = ev };
	for (;;) {
		int r = poll(&p, 1, io_timeout_ms);
		if (r > 0)
			return 0;
		if (r == 0) {
			fprintf(stderr, "scout-bridge: no plant traffic for %d ms, giving up\n", io_timeout_ms);
			return -1;
		}
		if (errno != EINTR || (*stop))
			return -1;
	}
}

// Wait for plant traffic: first --spin-us of polling without sleeping, then a blocking poll.
// In lockstep the next TICK comes some 50 us after our reply; a process that slept on it is
// woken only after tens of microseconds more (scheduler and cross-core wake-up), paid on every
// tick. Wall time only: what is read, and when in simulated time, stays the same. Paced runs
// wait for the wall clock anyway and do not spin (the host beside them needs the CPU).
static int wait_input(void)
{
	int may_spin = !skip_spin;
	skip_spin = 0;
	if (spin_us > 0 && spin && may_spin) {
		struct pollfd p = { .fd = proto_in, .events = POLLIN };
		double end = now_s() + spin_us * 1e-6;
		do {
			int r = poll(&p, 1, 0);
			if (r > 0)
				return 0;
			if (r < 0 && errno != EINTR)
				return -1;
		} while (!(*stop) && now_s() < end);
	}
	return io_wait(proto_in, POLLIN);
}

// Messages are read out of one buffer: a TICK usually arrives whole, in one read().
static uint8_t inbuf[1u << 17];
static size_t in_pos, in_len;

int wire_read(uint8_t *p, size_t n)
{
	while (n) {
		if (in_pos == in_len) {
			if (wait_input() < 0)
				return -1;
			ssize_t r = read(proto_in, inbuf, sizeof inbuf);
			if (r == 0)
				return -1;            // the plant closed its end: a normal way to stop
			if (r < 0) {
				if (errno == EINTR && !(*stop))
					continue;
				return -1;
			}
			in_pos = 0;
			in_len = (size_t)r;
		}
		size_t k = in_len - in_pos < n ? in_len - in_pos : n;
		memcpy(p, inbuf + in_pos, k);
		in_pos += k;
		p += k;
		n -= k;
	}
	return 0;
}

static int write_all(const uint8_t *p, size_t n)
{
	while (n) {
		if (io_wait(proto_out, POLLOUT) < 0)
			return -1;
		ssize_t w = write(proto_out, p, n);
		if (w < 0) {
			if (errno == EINTR && !(*stop))
				continue;
			return -1;
		}
		p += w;
		n -= (size_t)w;
	}
	return 0;
}


uint8_t *wire_out(void) { return reply + 4; }

int wire_send(uint8_t type, size_t len)
{
	reply[0] = type;
	reply[1] = 0;
	put_u16(reply + 2, (uint16_t)len);
	return write_all(reply, len + 4);
}

void wire_error(const char *msg)
{
	size_t n = strlen(msg);
	if (n > 512)
		n = 512;
	memcpy(reply + 4, msg, n);
	wire_send(MSG_ERROR, n);
	fprintf(stderr, "scout-bridge: %s\n", msg);
}
