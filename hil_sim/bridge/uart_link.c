// UART0 link: host bytes buffered and fed while the UART FIFO has room; firmware bytes to a pty or the plant.
#include <errno.h>           // EAGAIN, EINTR
#include <fcntl.h>           // fcntl, O_NONBLOCK
#include <pty.h>             // openpty
#include <stdio.h>           // fprintf, snprintf
#include <string.h>          // strerror
#include <termios.h>         // cfmakeraw, tcsetattr
#include <unistd.h>          // read, write
#include "bridge.h"          // bridge_t, ring_t
#include "sim_io.h"          // avr_io_getirq, avr_ioctl
#include "avr_uart.h"        // avr_uart_t, UART IRQs and flags, uart_fifo_t

DEFINE_FIFO(uint16_t, uart_fifo);  // the accessors of simavr's UART receive FIFO (uart_fifo_isfull)

static avr_uart_t *uart0(bridge_t *b) { return (avr_uart_t *)b->uart; }

// Where the firmware's byte stream is in its MAVLink framing: v1 (0xFE) frames are 8 + LEN
// bytes, v2 (0xFD) 12 + LEN, 13 more when INCOMPAT_FLAGS says signed. Only the frame lengths
// are read (no CRC): it decides when a RUN hands the bytes over, never what they are.
static void tx_frame_scan(bridge_t *b, uint8_t c)
{
	typeof(b->tx_frame) *f = &b->tx_frame;
	if (f->pos == 0) {
		if (c == 0xFD || c == 0xFE) {
			f->stx = c;
			f->pos = 1;
			f->len = 0;
		} else
			b->tx_frame_ends++;
		return;
	}
	f->pos++;
	if (f->pos == 2)
		f->len = (f->stx == 0xFE ? 8u : 12u) + c;
	else if (f->pos == 3 && f->stx == 0xFD && (c & 1))
		f->len += 13;
	if (f->len && f->pos >= f->len) {
		f->pos = 0;
		b->tx_frame_ends++;
	}
}

// The firmware wrote UDR0 with the transmitter on.
static void uart_out(avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	bridge_t *b = param;
	b->tx_total++;
	tx_frame_scan(b, (uint8_t)value);
	if (ring_free(&b->tx) == 0) {
		b->tx_dropped_total++;
		return;
	}
	ring_put(&b->tx, (uint8_t)value);
}

// simavr raises XON when the firmware drains the receive FIFO.
static void uart_xon(avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	if (value)
		uart_feed(param);
}

// Hand buffered host bytes to the UART while its receiver is on and its 64-byte FIFO has
// room (that is, while XON): a byte raised into a full FIFO would be lost as an overrun.
void uart_feed(bridge_t *b)
{
	avr_uart_t *u = uart0(b);
	if (b->feeding)
		return;
	b->feeding = 1;
	while (ring_used(&b->rx)) {
		if (!avr_regbit_get(b->avr, u->rxen)) {
			if (!b->hold_rx_while_disabled) {
				// nobody listens on the wire: the bytes are lost, as on the hardware
				b->rx_dropped_total += ring_used(&b->rx);
				b->rx.tail = b->rx.head;
			}
			break;
		}
		if (uart_fifo_isfull(&u->input))
			break;
		avr_raise_irq(b->uart_in_irq, ring_get(&b->rx));
		b->rx_fed_total++;
	}
	b->feeding = 0;
}

// Bytes from the plant (stream mode): queued for the UART, or counted as dropped when full.
void uart_host_bytes(bridge_t *b, const uint8_t *p, size_t n)
{
	for (size_t i = 0; i < n; i++) {
		if (ring_free(&b->rx) == 0) {
			b->rx_dropped_total += (uint32_t)(n - i);
			break;
		}
		ring_put(&b->rx, p[i]);
	}
}

// simavr's UART by default usleep()s when the firmware polls and prints lines to the
// console; both are wrong for a faster-than-real-time, binary link.
void uart_clear_flags(bridge_t *b)
{
	uint32_t flags = 0;
	avr_ioctl(b->avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
	flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
	avr_ioctl(b->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
}

int uart_attach(bridge_t *b)
{
	for (avr_io_t *port = b->avr->io_port; port; port = port->next)
		if (port->irq_ioctl_get == AVR_IOCTL_UART_GETIRQ('0'))
			b->uart = port;    // avr_uart_t begins with its avr_io_t
	if (!b->uart) {
		fprintf(stderr, "scout-bridge: this core has no UART0\n");
		return -1;
	}
	b->uart_in_irq = avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
	avr_irq_register_notify(avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
			uart_out, b);
	avr_irq_register_notify(avr_io_getirq(b->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
			uart_xon, b);
	uart_clear_flags(b);
	return 0;
}

int uart_open_pty(bridge_t *b)
{
	struct termios t;
	if (openpty(&b->pty_master, &b->pty_slave, b->pty_name, NULL, NULL) < 0) {
		fprintf(stderr, "scout-bridge: openpty: %s\n", strerror(errno));
		return -1;
	}
	// raw, or the line discipline echoes and translates; the slave stays open here so the
	// master never reads EIO while no client is connected
	if (tcgetattr(b->pty_slave, &t) == 0) {
		cfmakeraw(&t);
		tcsetattr(b->pty_slave, TCSANOW, &t);
	}
	int fl = fcntl(b->pty_master, F_GETFL);
	fcntl(b->pty_master, F_SETFL, fl | O_NONBLOCK);
	return 0;
}

// Take what the pty client wrote, as far as the buffer has room (the rest waits in the kernel).
void uart_pty_pull(bridge_t *b)
{
	uint8_t tmp[4096];
	while (ring_free(&b->rx) > 0) {
		size_t want = ring_free(&b->rx) < sizeof tmp ? ring_free(&b->rx) : sizeof tmp;
		ssize_t n = read(b->pty_master, tmp, want);
		if (n <= 0) {
			if (n < 0 && errno == EINTR)
				continue;
			break;
		}
		uart_host_bytes(b, tmp, (size_t)n);
	}
}

// Deliver firmware bytes to the pty client; when the client does not read and the kernel
// buffer is full the bytes are dropped and counted, as a USB-serial bridge would.
void uart_pty_push(bridge_t *b)
{
	while (ring_used(&b->tx)) {
		uint32_t t = b->tx.tail & (RING_SIZE - 1);
		uint32_t n = ring_used(&b->tx);
		if (n > RING_SIZE - t)
			n = RING_SIZE - t;
		ssize_t w = write(b->pty_master, b->tx.buf + t, n);
		if (w > 0) {
			b->tx.tail += (uint32_t)w;
			continue;
		}
		if (w < 0 && errno == EINTR)
			continue;
		b->tx_dropped_total += ring_used(&b->tx);
		b->tx.tail = b->tx.head;
		break;
	}
}

// What the stream-mode replies take from the firmware's bytes (tick.c): how many wait, the
// oldest n of them; and how many host bytes wait for room in the UART's FIFO.
uint32_t uart_tx_waiting(const bridge_t *b) { return ring_used(&b->tx); }

void uart_tx_take(bridge_t *b, uint8_t *out, uint32_t n)
{
	for (uint32_t i = 0; i < n; i++)
		out[i] = ring_get(&b->tx);
}

uint32_t uart_rx_waiting(const bridge_t *b) { return ring_used(&b->rx); }
