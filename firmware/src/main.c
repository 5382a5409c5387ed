/* Scout firmware entry point: start the peripherals, then loop link -> control -> housekeeping. */
#include <avr/interrupt.h> /* sei, cli */
#include <avr/sleep.h>     /* idle sleep between interrupts */
#include "avr/periph.h"    /* *_init, uart_getc, watchdog_*, stack_scan_step, reset_cause */
#include "core/app.h"      /* app_* */
#include "core/hal.h"      /* hal_millis */

/* Received bytes parsed per main-loop pass at most. The loop comes round again at once while
   bytes wait and app_rx_ready allows (3 ms before each update closed), so the link is drained
   faster than 115200 baud fills the 128-byte ring (11.5 B/ms). While a signed frame is held for
   its check (~15 ms at 200 Hz) the ring holds what follows it, ~11 ms at line rate: hosts send
   one signed frame and wait for its answer (firmware/README.md, PROTOCOL.md section 9). */
#define RX_BYTES_PER_PASS 32u

int main(void)
{
    uint32_t polled = 0;
    uint8_t first = 1;

    gpio_init();
    servo_pwm_init(); /* all outputs disconnected, timers stopped */
    systick_init();
    cycles_init();
    app_init_early(reset_cause()); /* after a warm reset: re-attaches the pulses of before it */
    servo_pwm_start();             /* so that they continue in the very first frame */
    uart_init();
    adc_init();
    app_init_late();
    watchdog_start();
    sei();

    set_sleep_mode(SLEEP_MODE_IDLE);
    for (;;) {
        int16_t c;
        uint8_t got = 0, n;
        uint32_t now;
        watchdog_kick();
        if (app_control_due()) /* first: the previous pass may have ended at its due time */
            app_control_update();
        /* A bounded share of the received bytes per pass (the UART ring keeps the rest), and
           the pass ends at a byte that completed a frame, so that a burst cannot delay a
           control update. (After a damaged frame, the frames found in the bytes it took, at
           most 53, are all acted on at that byte: a few at most.) */
        for (n = 0; n < RX_BYTES_PER_PASS && app_rx_ready() && (c = uart_getc()) >= 0; n++) {
            got = 1;
            if (app_rx_byte((uint8_t)c))
                break;
        }
        if (app_control_due())
            app_control_update();
        /* Housekeeping once per millisecond, or at once after received bytes: the other
           wake-ups (ADC, servo timers) need no pass, and skipping it keeps the CPU asleep. */
        now = hal_millis();
        if (got || first || now != polled) {
            polled = now;
            first = 0;
            app_poll();
            if (app_control_due()) /* e.g. a signed START, checked and taken in app_poll */
                app_control_update();
            stack_scan_step();
        }

        /* Sleep until the next tick or received byte unless a byte can be taken (one waiting
           behind a frame held for its signature check cannot: app_poll checks the frame at the
           next tick); sei just before sleep_cpu cannot lose a wake-up. The due update and the
           millisecond are checked again with interrupts off: a tick that came after the checks
           above has already woken us, and sleeping on it would start the update one tick late
           (an overrun, ~1 in 6000 updates at 200 Hz before this check). Wake-ups by the other
           interrupts (ADC, servo timers, transmitter: ~7000/s at 200 Hz) change none of these
           conditions, so they go back to sleep in a few cycles instead of a pass (~440). */
        cli();
        for (;;) {
            wake_events = 0;
            if ((uart_rx_pending() && app_rx_ready()) || app_control_due() ||
                hal_millis() != polled)
                break;
            do {
                sleep_enable();
                sei();
                sleep_cpu();
                sleep_disable();
                cli();
            } while (!wake_events);
        }
        sei();
    }
}
