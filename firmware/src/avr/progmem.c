/* Reads of read-only tables placed in flash (CORE_FLASH = PROGMEM on the AVR). */
#include <avr/pgmspace.h> /* memcpy_P */
#include "core/hal.h"     /* hal_flash_read */

void hal_flash_read(void *dst, const void *src, uint16_t n)
{
    memcpy_P(dst, src, n);
}
