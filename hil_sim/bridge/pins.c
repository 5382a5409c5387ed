// Pin watching: servo pulse widths and marker edges from pin-change IRQs, stamped with avr->cycle.
#include <stdio.h>           // fprintf
#include "bridge.h"          // bridge_t, servo_cap_t
#include "sim_io.h"          // avr_io_getirq
#include "avr_ioport.h"      // AVR_IOCTL_IOPORT_GETIRQ

int pin_parse(const char *s, pin_t *out)
{
	if (!s || s[0] < 'A' || s[0] > 'L' || s[1] < '0' || s[1] > '7' || s[2] != 0)
		return -1;
	out->port = s[0];
	out->bit = (uint8_t)(s[1] - '0');
	return 0;
}

static avr_irq_t *pin_irq(avr_t *avr, pin_t p)
{
	return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p.port), p.bit);
}

// A servo output changed level. Hardware PWM edges arrive from the timer's cycle-timer
// callback, at most a few cycles after the compare match.
static void servo_edge(avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	servo_cap_t *s = param;
	int level = value != 0;
	if (level == s->level)
		return;
	s->level = level;
	avr_cycle_count_t now = B.avr->cycle;
	if (level) {
		s->rise = now;
		s->rise_valid = 1;
		return;
	}
	if (!s->rise_valid)
		return;
	s->rise_valid = 0;
	uint64_t w = now - s->rise;
	s->last_width = w > UINT32_MAX ? UINT32_MAX : (uint32_t)w;
	s->last_rise = s->rise;
	s->last_fall = now;
	s->n_new++;
	s->last_truncated = B.in_reset_fixup;
	s->ever = 1;
}

static void marker_edge(avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	int i = (int)(intptr_t)param;
	int level = value != 0;
	if (level == B.marker_level[i])
		return;
	B.marker_level[i] = level;
	if (B.n_marker_ev >= MARKER_EVENTS_MAX) {
		B.markers_lost++;
		return;
	}
	marker_event_t *e = &B.marker_ev[B.n_marker_ev++];
	e->cycle = B.avr->cycle;
	e->index = (uint8_t)i;
	e->level = (uint8_t)level;
}

static void led_edge(avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq;
	(void)param;
	B.led_level = value != 0;
}

int pins_attach(bridge_t *b)
{
	for (int i = 0; i < N_SERVO; i++) {
		avr_irq_t *irq = pin_irq(b->avr, b->servo_pin[i]);
		if (!irq) {
			fprintf(stderr, "scout-bridge: no pin P%c%d\n", b->servo_pin[i].port, b->servo_pin[i].bit);
			return -1;
		}
		b->servo[i].irq = irq;
		avr_irq_register_notify(irq, servo_edge, &b->servo[i]);
	}
	for (int i = 0; i < b->n_markers; i++) {
		avr_irq_t *irq = pin_irq(b->avr, b->marker_pin[i]);
		if (!irq) {
			fprintf(stderr, "scout-bridge: no pin P%c%d\n", b->marker_pin[i].port, b->marker_pin[i].bit);
			return -1;
		}
		b->marker_irq[i] = irq;
		avr_irq_register_notify(irq, marker_edge, (void *)(intptr_t)i);
	}
	b->led_irq = pin_irq(b->avr, b->led_pin);
	if (!b->led_irq) {
		fprintf(stderr, "scout-bridge: no pin P%c%d\n", b->led_pin.port, b->led_pin.bit);
		return -1;
	}
	avr_irq_register_notify(b->led_irq, led_edge, NULL);
	return 0;
}

// After a reset every pin is an input again: a line that was driven high falls now (a servo
// sees the pulse in progress cut short, a marker sees its edge). simavr 1.6 does not lower
// the pin IRQs itself, so the bridge does, and flags the servo pulses it truncates.
void pins_reset_fixup(bridge_t *b)
{
	for (int i = 0; i < N_SERVO; i++)
		if (b->servo[i].level)
			avr_raise_irq(b->servo[i].irq, 0);
	for (int i = 0; i < b->n_markers; i++)
		if (b->marker_level[i])
			avr_raise_irq(b->marker_irq[i], 0);
	if (b->led_level)
		avr_raise_irq(b->led_irq, 0);
	// a filtered IRQ already at 0 would not call back: settle the captured state directly
	for (int i = 0; i < N_SERVO; i++) {
		b->servo[i].level = 0;
		b->servo[i].rise_valid = 0;
	}
	for (int i = 0; i < b->n_markers; i++)
		b->marker_level[i] = 0;
	b->led_level = 0;
}

void pins_tick_begin(bridge_t *b)
{
	for (int i = 0; i < N_SERVO; i++)
		b->servo[i].n_new = 0;
}
