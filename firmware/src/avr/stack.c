/* Stack painting at start-up and an incremental scan for the high-water mark (no heap in use). */
#include <avr/io.h>     /* RAMEND, RAMSTART */
#include "core/hal.h"   /* hal_stack_free, hal_ram_static */
#include "avr/periph.h" /* stack_scan_step */

#define PAINT 0xC5u
#define SCAN_SLICE 8u /* bytes per pass (once per ms): a full scan of ~4 KB every ~0.5 s */

extern uint8_t __heap_start; /* linker: end of .data + .bss + .noinit */

static uint8_t *scan_pos;
static uint16_t free_bytes;

/* Runs after the stack pointer is set (.init2) and before .data / .bss are initialised; nothing
   is on the stack yet, so everything from the end of static data to RAMEND is painted. */
void stack_paint(void) __attribute__((naked, used, section(".init3")));
void stack_paint(void)
{
    uint8_t *p = &__heap_start;
    while (p <= (uint8_t *)RAMEND)
        *p++ = PAINT;
}

void stack_scan_step(void)
{
    uint8_t n;
    if (!scan_pos) {
        scan_pos = &__heap_start;
        free_bytes = (uint16_t)((uint8_t *)RAMEND - &__heap_start);
    }
    for (n = 0; n < SCAN_SLICE; n++) {
        if (*scan_pos != PAINT || scan_pos >= (uint8_t *)RAMEND) {
            free_bytes = (uint16_t)(scan_pos - &__heap_start);
            scan_pos = &__heap_start; /* start the next pass */
            return;
        }
        scan_pos++;
    }
}

uint16_t hal_stack_free(void)
{
    return free_bytes;
}

uint16_t hal_ram_static(void)
{
    return (uint16_t)(&__heap_start - (uint8_t *)RAMSTART);
}
