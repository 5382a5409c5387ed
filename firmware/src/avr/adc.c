/* Potentiometer sampling: continuous ADC conversions, summed per channel in blocks of 4. */
#include <avr/io.h>        /* ADMUX, ADCSRA, ADCSRB, ADC */
#include <avr/interrupt.h> /* ISR, cli */
#include "board.h"         /* BOARD_POT_ADC_CHANNELS, BOARD_ADC_REF */
#include "core/hal.h"      /* hal_adc_read */
#include "avr/periph.h"    /* adc_init */

static const uint8_t mux[SCOUT_CH] = BOARD_POT_ADC_CHANNELS;
static uint16_t acc[SCOUT_CH];           /* block being summed */
static volatile uint16_t sums[SCOUT_CH]; /* last complete block: ADC_OVERSAMPLE samples each */
static volatile uint16_t conversions;
static volatile uint8_t ready;
static uint8_t cur, rounds;

static void start(uint8_t c)
{
    ADMUX = (uint8_t)(BOARD_ADC_REF | (mux[c] & 0x07u));
    ADCSRA |= _BV(ADSC);
}

/* 13 ADC clocks at 125 kHz = 104 us per conversion: a round of six channels every 624 us, a
   complete block (4 rounds) every 2.5 ms. */
ISR(ADC_vect)
{
    uint8_t c;
    acc[cur] = (uint16_t)(acc[cur] + ADC);
    conversions++;
    if (++cur == SCOUT_CH) {
        cur = 0;
        if (++rounds == ADC_OVERSAMPLE) {
            rounds = 0;
            for (c = 0; c < SCOUT_CH; c++) {
                sums[c] = acc[c];
                acc[c] = 0;
            }
            ready = 1;
        }
    }
    start(cur);
}

void adc_init(void)
{
    DIDR0 = 0x3Fu;                 /* digital input buffers off on A0..A5 */
    ADCSRB = 0;                    /* MUX5 = 0: channels 0..7 */
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0); /* clk / 128 */
    cur = 0;
    rounds = 0;
    start(0);
}

uint8_t hal_adc_read(uint16_t out[SCOUT_CH], uint16_t *count)
{
    uint8_t c, sreg = SREG, full;
    cli();
    for (c = 0; c < SCOUT_CH; c++)
        out[c] = sums[c];
    *count = conversions;
    full = ready;
    SREG = sreg;
    return full;
}
