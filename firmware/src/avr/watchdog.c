/* Watchdog: reset-cause capture at start-up, the 500 ms loop watchdog, and deliberate reboots. */
#include <avr/io.h>        /* MCUSR */
#include <avr/wdt.h>       /* wdt_* */
#include <avr/interrupt.h> /* cli */
#include "core/hal.h"      /* hal_reboot */
#include "avr/periph.h"    /* reset_cause, watchdog_* */

static uint8_t mcusr_at_boot __attribute__((section(".noinit")));

/* Runs before .data / .bss initialisation: after a watchdog reset the watchdog stays on at its
   shortest period, so it must be stopped before anything slow happens. */
void early_reset_cause(void) __attribute__((naked, used, section(".init3")));
void early_reset_cause(void)
{
    mcusr_at_boot = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

uint8_t reset_cause(void)
{
    return mcusr_at_boot;
}

void watchdog_start(void)
{
    wdt_enable(WDTO_500MS);
}

void watchdog_kick(void)
{
    wdt_reset();
}

void hal_reboot(void)
{
    wdt_reset();
    servo_pwm_quiesce(); /* returns with interrupts off, no pulse in progress */
    wdt_enable(WDTO_15MS);
    wdt_reset(); /* restart the count with the short period (simavr applies it only then) */
    for (;;) {
    }
}
