/* Timer0: the 1 kHz millisecond clock that schedules the control loop and all timeouts. */
#include <avr/io.h>        /* TCCR0A, OCR0A, TIMSK0 */
#include <avr/interrupt.h> /* ISR */
#include <util/atomic.h>   /* ATOMIC_BLOCK */
#include "core/hal.h"      /* hal_millis */
#include "avr/periph.h"    /* systick_init */

static volatile uint32_t ms;
volatile uint8_t wake_events;

ISR(TIMER0_COMPA_vect)
{
    ms++;
    wake_events = 1;
}

void systick_init(void)
{
    TCCR0A = _BV(WGM01);             /* CTC, TOP = OCR0A */
    OCR0A = (uint8_t)(F_CPU / 64u / 1000u - 1u); /* 249: 16 MHz / 64 / 250 = 1 kHz */
    TIMSK0 = _BV(OCIE0A);
    TCCR0B = _BV(CS01) | _BV(CS00);  /* clk / 64 */
}

uint32_t hal_millis(void)
{
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        t = ms;
    }
    return t;
}
