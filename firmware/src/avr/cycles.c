/* Timer1: free-running CPU cycle counter (clk / 1, 16-bit hardware + 16-bit overflow count). */
#include <avr/io.h>        /* TCCR1x, TCNT1, TIFR1 */
#include <avr/interrupt.h> /* ISR */
#include "core/hal.h"      /* hal_cycles */
#include "avr/periph.h"    /* cycles_init */

static volatile uint16_t overflows;

ISR(TIMER1_OVF_vect)
{
    overflows++;
}

void cycles_init(void)
{
    TCCR1A = 0;
    TCNT1 = 0;
    TIMSK1 = _BV(TOIE1);
    TCCR1B = _BV(CS10); /* normal mode, clk / 1 */
}

uint32_t hal_cycles(void)
{
    uint8_t sreg = SREG;
    uint16_t lo, hi;
    cli();
    lo = TCNT1;
    hi = overflows;
    if ((TIFR1 & _BV(TOV1)) && lo < 0x8000u)
        hi++; /* wrapped after cli, interrupt still pending */
    SREG = sreg;
    return ((uint32_t)hi << 16) | lo;
}
