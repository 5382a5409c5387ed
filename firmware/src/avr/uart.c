/* UART0 at 115200 8N1 with interrupt-driven ring buffers (receive 128 B, transmit 256 B). */
#include <avr/io.h>        /* UCSR0x, UBRR0, UDR0 */
#include <avr/interrupt.h> /* ISR, cli */
#include "board.h"         /* BOARD_UART_BAUD */
#include "core/hal.h"      /* hal_uart_* */
#include "avr/periph.h"    /* uart_init, uart_getc */

#define RX_SIZE 128u /* power of two */
#define TX_SIZE 256u /* indices wrap as uint8_t */

static volatile uint8_t rx_buf[RX_SIZE], tx_buf[TX_SIZE];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;
static volatile uint16_t rx_lost;

ISR(USART0_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1u) & (RX_SIZE - 1u));
    if (next == rx_tail) {
        rx_lost++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
    wake_events = 1;
}

ISR(USART0_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail++;
}

void uart_init(void)
{
    /* U2X: UBRR = 16 gives 117647 baud (+2.1 %), as the Arduino core does at 16 MHz. */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)((F_CPU / 8u + BOARD_UART_BAUD / 2u) / BOARD_UART_BAUD - 1u);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

int16_t uart_getc(void)
{
    uint8_t b;
    if (rx_tail == rx_head)
        return -1;
    b = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1u) & (RX_SIZE - 1u));
    return b;
}

uint8_t uart_rx_pending(void)
{
    return rx_tail != rx_head;
}

uint16_t hal_uart_tx_space(void)
{
    return (uint16_t)(TX_SIZE - 1u - (uint8_t)(tx_head - tx_tail));
}

void hal_uart_write(const uint8_t *buf, uint16_t n)
{
    while (n--) {
        if ((uint8_t)(tx_head + 1u) == tx_tail)
            break; /* full: the caller checked the space, so this does not happen */
        tx_buf[tx_head] = *buf++;
        tx_head++;
    }
    UCSR0B |= _BV(UDRIE0);
}

uint16_t hal_uart_rx_overflow(void)
{
    uint16_t v;
    uint8_t sreg = SREG;
    cli();
    v = rx_lost;
    SREG = sreg;
    return v;
}
