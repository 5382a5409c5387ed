/* EEPROM byte access for the parameter record; writes are started, never waited for. */
#include <avr/eeprom.h> /* eeprom_read_byte, eeprom_write_byte, eeprom_is_ready */
#include "core/hal.h"   /* hal_eeprom_* */

uint8_t hal_eeprom_read_byte(uint16_t addr)
{
    return eeprom_read_byte((const uint8_t *)addr);
}

uint8_t hal_eeprom_ready(void)
{
    return eeprom_is_ready() ? 1u : 0u;
}

void hal_eeprom_write_byte(uint16_t addr, uint8_t v)
{
    eeprom_write_byte((uint8_t *)addr, v); /* returns once the ~3.4 ms write has started */
}
