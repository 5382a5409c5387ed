/* Arduino Mega 2560 pin map: the one place that says which pin does what (README table). */
#ifndef SCOUT_BOARD_H
#define SCOUT_BOARD_H

#include <avr/io.h> /* register and bit names */

/* Servos: hardware PWM, fast PWM mode 14 (TOP = ICRn), prescaler 8 (0.5 us tick), ICRn = 39999
   (20 ms frame), non-inverting outputs. OCR values change only at frame boundaries (overflow
   interrupt); attach / detach happen right after a compare match, when the pin is low.
     L1: OC4A = PH3 = Mega D6    L2: OC4B = PH4 = Mega D7    L3: OC4C = PH5 = Mega D8
     R1: OC5A = PL3 = Mega D46   R2: OC5B = PL4 = Mega D45   R3: OC5C = PL5 = Mega D44
   X(channel, OCR, TCCRnA, COM bit, TIMSKn, OCIE bit, TIFRn, OCF bit, DDR, pin bit) */
#define BOARD_SERVOS(X)                                                  \
    X(0, OCR4A, TCCR4A, COM4A1, TIMSK4, OCIE4A, TIFR4, OCF4A, DDRH, PH3) \
    X(1, OCR4B, TCCR4A, COM4B1, TIMSK4, OCIE4B, TIFR4, OCF4B, DDRH, PH4) \
    X(2, OCR4C, TCCR4A, COM4C1, TIMSK4, OCIE4C, TIFR4, OCF4C, DDRH, PH5) \
    X(3, OCR5A, TCCR5A, COM5A1, TIMSK5, OCIE5A, TIFR5, OCF5A, DDRL, PL3) \
    X(4, OCR5B, TCCR5A, COM5B1, TIMSK5, OCIE5B, TIFR5, OCF5B, DDRL, PL4) \
    X(5, OCR5C, TCCR5A, COM5C1, TIMSK5, OCIE5C, TIFR5, OCF5C, DDRL, PL5)
#define BOARD_SERVO_ICR 39999u

/* Potentiometers: ADC channel of each joint, AVcc (5 V) reference, 10-bit.
   L1 A0, L2 A1, L3 A2, R1 A3, R2 A4, R3 A5. */
#define BOARD_POT_ADC_CHANNELS {0, 1, 2, 3, 4, 5}
#define BOARD_ADC_REF _BV(REFS0) /* AVcc with capacitor at AREF */

/* Host link: UART0 = Mega D0 (RX) / D1 (TX), the USB serial chip; 115200 8N1, U2X. */
#define BOARD_UART_BAUD 115200UL

/* Status LED: PB7 = Mega D13 (on the board). */
#define BOARD_LED_DDR DDRB
#define BOARD_LED_PORT PORTB
#define BOARD_LED_BIT PB7

/* Cycle markers for measurement: PA0 = Mega D22 high for a whole control update (potentiometers
   .. servo commands); PA1 = Mega D23 high while the control law runs (both arms); PA2 = Mega D24
   high while the signature of a received frame is checked. */
#define BOARD_MARK_DDR DDRA
#define BOARD_MARK_PORT PORTA
#define BOARD_MARK_UPDATE_BIT PA0
#define BOARD_MARK_LAW_BIT PA1
#define BOARD_MARK_SIG_BIT PA2

#endif
