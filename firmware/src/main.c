/* Scout firmware entry point: start the peripherals, then loop link -> control -> housekeeping. */
#include <avr/interrupt.h> /* sei, cli */
#include <avr/sleep.h>     /* idle sleep between interrupts */
#include "avr/periph.h"    /* *_init, uart_getc, watchdog_*, stack_scan_step, reset_cause */
#include "core/app.h"      /* app_* */

int main(void)
{
    gpio_init();
    servo_pwm_init(); /* all outputs disconnected: no pulse until the logic attaches one */
    systick_init();
    cycles_init();
    uart_init();
    adc_init();
    app_init(reset_cause());
    watchdog_start();
    sei();

    set_sleep_mode(SLEEP_MODE_IDLE);
    for (;;) {
        int16_t c;
        watchdog_kick();
        while (app_rx_ready() && (c = uart_getc()) >= 0)
            app_rx_byte((uint8_t)c);
        if (app_control_due())
            app_control_update();
        app_poll();
        if (app_control_due()) /* e.g. a signed START, checked and taken in app_poll */
            app_control_update();
        stack_scan_step();

        /* Sleep until the next interrupt (1 kHz tick at the latest) unless a byte is waiting;
           sei just before sleep_cpu cannot lose a wake-up (the next instruction runs first). */
        cli();
        if (!uart_rx_pending()) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
