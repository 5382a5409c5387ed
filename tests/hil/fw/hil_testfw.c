// hil_testfw: a small ATmega2560 firmware that exercises every path of scout-bridge (tests only).
// Pin map as the real firmware: servos on Timer4 OC4A/B/C (PH3/PH4/PH5 = D6/D7/D8) and Timer5
// OC5A/B/C (PL3/PL4/PL5 = D46/D45/D44), fast PWM mode 14, prescaler 8, ICR = 39999 (20 ms);
// pots ADC0..5; LED PB7 (D13); markers PA0 (whole update) and PA1 (inner computation).
// UART0 at 115200 baud echoes every byte except ESC (0x1B), which starts a command:
//   ESC 'A'                 -> 'A' + 6 x u16 ADC readings (little-endian)
//   ESC 'W' + 6 x u16 us    -> 'w'; new pulse widths, applied in the overflow interrupt
//   ESC 'M' + u16 n         -> 'm'; PA0 high, PA1 high for 4 n cycles (_delay_loop_2), both low
//   ESC 'S' + u8 on         -> 's'; sleep (idle) when there is nothing to do, or busy-poll
//   ESC 'D'                 -> 'd'; stop the servo pulses (outputs disconnected, pins low)
//   ESC 'R'                 -> watchdog reset after 15 ms
//   ESC 'H'                 -> halt: interrupts off, sleep (the core stops for good)
//   ESC 'E' + u16 addr + u8 -> 'e'; writes the byte to the EEPROM
//   ESC 'G' + u16 addr      -> 'G' + the EEPROM byte
//   ESC ESC                 -> ESC
// On boot it sends "BOOT" and the MCUSR value (reset cause), clears it and stops the watchdog.
#include <avr/io.h>          // registers
#include <avr/interrupt.h>   // ISR, sei, cli
#include <avr/sleep.h>       // sleep_enable, sleep_cpu
#include <avr/wdt.h>         // wdt_enable, wdt_disable
#include <avr/eeprom.h>      // eeprom_write_byte, eeprom_read_byte
#include <util/delay_basic.h>  // _delay_loop_2: 4 cycles per iteration

#define ESC 0x1B

static const uint16_t boot_us[6] = { 1000, 1200, 1400, 1600, 1800, 2000 };
static volatile uint16_t ocr_next[6];
static volatile uint8_t ocr_pending4, ocr_pending5;
static volatile uint8_t rx_buf[64];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t frames;
static uint8_t sleep_when_idle = 1;

static uint16_t us_to_ocr(uint16_t us) { return (uint16_t)(2 * us - 1); }  // high for OCR+1 ticks

ISR(TIMER4_OVF_vect)
{
	if (ocr_pending4) {
		OCR4A = ocr_next[0];
		OCR4B = ocr_next[1];
		OCR4C = ocr_next[2];
		ocr_pending4 = 0;
	}
	if (++frames >= 25) {        // 500 ms
		frames = 0;
		PINB = _BV(PB7);         // toggle the LED
	}
}

ISR(TIMER5_OVF_vect)
{
	if (ocr_pending5) {
		OCR5A = ocr_next[3];
		OCR5B = ocr_next[4];
		OCR5C = ocr_next[5];
		ocr_pending5 = 0;
	}
}

ISR(USART0_RX_vect)
{
	uint8_t b = UDR0;
	uint8_t next = (uint8_t)((rx_head + 1) & 63);
	if (next != rx_tail) {
		rx_buf[rx_head] = b;
		rx_head = next;
	}
}

static void tx(uint8_t b)
{
	while (!(UCSR0A & _BV(UDRE0)))
		;
	UDR0 = b;
}

static void tx_u16(uint16_t v)
{
	tx((uint8_t)v);
	tx((uint8_t)(v >> 8));
}

static uint8_t rx(void)
{
	for (;;) {
		cli();
		if (rx_head != rx_tail) {
			uint8_t b = rx_buf[rx_tail];
			rx_tail = (uint8_t)((rx_tail + 1) & 63);
			sei();
			return b;
		}
		if (sleep_when_idle) {
			sleep_enable();
			sei();               // the instruction after sei runs before any interrupt
			sleep_cpu();
			sleep_disable();
		} else {
			sei();
		}
	}
}

static uint16_t rx_u16(void)
{
	uint16_t lo = rx();
	return (uint16_t)(lo | ((uint16_t)rx() << 8));
}

static uint16_t adc_read(uint8_t ch)
{
	ADMUX = _BV(REFS0) | ch;     // AVcc reference
	ADCSRB = 0;                  // MUX5 = 0: ADC0..7
	ADCSRA = _BV(ADEN) | _BV(ADSC) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
	while (ADCSRA & _BV(ADSC))
		;
	uint16_t lo = ADCL;          // ADCL first, it latches ADCH
	return (uint16_t)(lo | ((uint16_t)ADCH << 8));
}

static void servos_start(void)
{
	DDRH |= _BV(PH3) | _BV(PH4) | _BV(PH5);
	DDRL |= _BV(PL3) | _BV(PL4) | _BV(PL5);
	ICR4 = 39999;
	ICR5 = 39999;
	OCR4A = us_to_ocr(boot_us[0]);
	OCR4B = us_to_ocr(boot_us[1]);
	OCR4C = us_to_ocr(boot_us[2]);
	OCR5A = us_to_ocr(boot_us[3]);
	OCR5B = us_to_ocr(boot_us[4]);
	OCR5C = us_to_ocr(boot_us[5]);
	// fast PWM, TOP = ICR (mode 14), clear on compare match, prescaler 8
	TCCR4A = _BV(COM4A1) | _BV(COM4B1) | _BV(COM4C1) | _BV(WGM41);
	TCCR5A = _BV(COM5A1) | _BV(COM5B1) | _BV(COM5C1) | _BV(WGM51);
	TIMSK4 = _BV(TOIE4);
	TIMSK5 = _BV(TOIE5);
	TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS41);
	TCCR5B = _BV(WGM53) | _BV(WGM52) | _BV(CS51);
}

static void servos_stop(void)
{
	TCCR4A = _BV(WGM41);
	TCCR5A = _BV(WGM51);
	PORTH &= (uint8_t)~(_BV(PH3) | _BV(PH4) | _BV(PH5));
	PORTL &= (uint8_t)~(_BV(PL3) | _BV(PL4) | _BV(PL5));
}

static void command(uint8_t c)
{
	switch (c) {
	case 'A':
		tx('A');
		for (uint8_t ch = 0; ch < 6; ch++)
			tx_u16(adc_read(ch));
		break;
	case 'W':
		for (uint8_t i = 0; i < 6; i++) {
			uint16_t ocr = us_to_ocr(rx_u16());
			cli();
			ocr_next[i] = ocr;
			sei();
		}
		cli();
		ocr_pending4 = ocr_pending5 = 1;
		sei();
		tx('w');
		break;
	case 'M': {
		uint16_t n = rx_u16();
		PORTA |= _BV(PA0);
		PORTA |= _BV(PA1);
		_delay_loop_2(n);
		PORTA &= (uint8_t)~_BV(PA1);
		PORTA &= (uint8_t)~_BV(PA0);
		tx('m');
		break;
	}
	case 'S':
		sleep_when_idle = rx() != 0;
		tx('s');
		break;
	case 'D':
		servos_stop();
		tx('d');
		break;
	case 'R':
		wdt_enable(WDTO_15MS);
		for (;;)
			;
	case 'H':
		cli();
		sleep_enable();
		sleep_cpu();
		break;
	case 'E': {
		uint16_t addr = rx_u16();
		uint8_t v = rx();
		eeprom_write_byte((uint8_t *)addr, v);
		tx('e');
		break;
	}
	case 'G': {
		uint16_t addr = rx_u16();
		tx('G');
		tx(eeprom_read_byte((const uint8_t *)addr));
		break;
	}
	case ESC:
		tx(ESC);
		break;
	default:
		break;
	}
}

int main(void)
{
	uint8_t cause = MCUSR;
	MCUSR = 0;
	wdt_disable();               // after a watchdog reset it runs at 16 ms until stopped
	DDRA |= _BV(PA0) | _BV(PA1);
	DDRB |= _BV(PB7);
	UBRR0 = 16;                  // 115200 baud with U2X at 16 MHz
	UCSR0A = _BV(U2X0);
	UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
	UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
	servos_start();
	set_sleep_mode(SLEEP_MODE_IDLE);
	sei();
	tx('B'); tx('O'); tx('O'); tx('T'); tx(cause);
	for (;;) {
		uint8_t b = rx();
		if (b == ESC)
			command(rx());
		else
			tx(b);
	}
}
