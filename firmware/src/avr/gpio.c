/* Plain digital outputs: cycle marker pins and the status LED. */
#include <avr/io.h>     /* PORTx, DDRx */
#include "board.h"      /* BOARD_MARK_*, BOARD_LED_* */
#include "core/hal.h"   /* hal_marker_update, hal_marker_law, hal_led */
#include "avr/periph.h" /* gpio_init */

void gpio_init(void)
{
    BOARD_MARK_PORT &= (uint8_t)~(_BV(BOARD_MARK_UPDATE_BIT) | _BV(BOARD_MARK_LAW_BIT) |
                                  _BV(BOARD_MARK_SIG_BIT));
    BOARD_MARK_DDR |= _BV(BOARD_MARK_UPDATE_BIT) | _BV(BOARD_MARK_LAW_BIT) | _BV(BOARD_MARK_SIG_BIT);
    BOARD_LED_PORT &= (uint8_t)~_BV(BOARD_LED_BIT);
    BOARD_LED_DDR |= _BV(BOARD_LED_BIT);
}

void hal_marker_update(uint8_t on)
{
    if (on)
        BOARD_MARK_PORT |= _BV(BOARD_MARK_UPDATE_BIT);
    else
        BOARD_MARK_PORT &= (uint8_t)~_BV(BOARD_MARK_UPDATE_BIT);
}

void hal_marker_law(uint8_t on)
{
    if (on)
        BOARD_MARK_PORT |= _BV(BOARD_MARK_LAW_BIT);
    else
        BOARD_MARK_PORT &= (uint8_t)~_BV(BOARD_MARK_LAW_BIT);
}

void hal_marker_sig(uint8_t on)
{
    if (on)
        BOARD_MARK_PORT |= _BV(BOARD_MARK_SIG_BIT);
    else
        BOARD_MARK_PORT &= (uint8_t)~_BV(BOARD_MARK_SIG_BIT);
}

void hal_led(uint8_t on)
{
    if (on)
        BOARD_LED_PORT |= _BV(BOARD_LED_BIT);
    else
        BOARD_LED_PORT &= (uint8_t)~_BV(BOARD_LED_BIT);
}
