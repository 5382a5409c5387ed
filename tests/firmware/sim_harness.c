/* Test-only simavr runner: runs the firmware ELF on an ATmega2560 for a fixed simulated time,
 * feeds scheduled bytes into UART0, injects potentiometer voltages, and reports UART0 output,
 * servo pulse widths and marker-pin spans as text. (The closed-loop bridge is hil_sim/bridge.)
 *
 * usage: sim_harness FIRMWARE.elf SIM_MS MV0 MV1 MV2 MV3 MV4 MV5 < schedule
 * schedule lines: "<t_ms> <hex bytes>"  bytes to send at simulated time t_ms (ascending)
 * output lines:   "U <t_ms> <hex>"       bytes the firmware sent during that millisecond
 *                 "P <ch> <rise_cycle> <width_cycles>"  servo channel 0..5 (L1..R3) pulse
 *                 "M <pin> <rise_cycle> <width_cycles>" marker PA0 (0) / PA1 (1) / PA2 (2) high span
 *                 "E <cycle> <cpu_state>"               end of the run
 */
#include <stdio.h>   /* printf, fgets */
#include <stdlib.h>  /* strtoul, malloc */
#include <string.h>  /* strlen */
#include <simavr/sim_avr.h>    /* avr_t, avr_run */
#include <simavr/sim_elf.h>    /* elf_read_firmware */
#include <simavr/sim_io.h>     /* avr_io_getirq, avr_ioctl */
#include <simavr/sim_irq.h>    /* avr_irq_register_notify, avr_raise_irq */
#include <simavr/avr_ioport.h> /* AVR_IOCTL_IOPORT_GETIRQ */
#include <simavr/avr_uart.h>   /* UART IRQs and flags */
#include <simavr/avr_adc.h>    /* ADC IRQs */
#include <simavr/avr_extint.h> /* avr_extint_set_strict_lvl_trig */

#define F_CPU 16000000u
#define MAX_SCHED 200000u

static avr_t *avr;
static int xon = 1;
static unsigned char out_buf[4096];
static unsigned out_len;
static unsigned long long rise[9];

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (out_len < sizeof out_buf)
        out_buf[out_len++] = (unsigned char)value;
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    xon = 1;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)value; (void)param;
    xon = 0;
}

/* param: 0..5 servo channel, 6..8 marker pins */
static void on_pin(struct avr_irq_t *irq, uint32_t value, void *param)
{
    long id = (long)param;
    (void)irq;
    if (value) {
        rise[id] = avr->cycle;
    } else if (rise[id]) {
        if (id < 6)
            printf("P %ld %llu %llu\n", id, rise[id], (unsigned long long)avr->cycle - rise[id]);
        else
            printf("M %ld %llu %llu\n", id - 6, rise[id], (unsigned long long)avr->cycle - rise[id]);
        rise[id] = 0;
    }
}

static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long; /* run as fast as possible: simulated time only */
}

static void watch(char port, int bit, long id)
{
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), on_pin,
                            (void *)id);
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    static unsigned sched_ms[MAX_SCHED];
    static unsigned char sched_byte[MAX_SCHED];
    unsigned n_sched = 0, next = 0, i;
    unsigned long sim_ms;
    unsigned long long end, ms_cycles = F_CPU / 1000u, next_ms;
    char line[8192];
    uint32_t flags = 0;
    avr_irq_t *uart_in;
    int state = cpu_Running;

    if (argc != 9) {
        fprintf(stderr, "usage: %s FIRMWARE.elf SIM_MS MV0..MV5 < schedule\n", argv[0]);
        return 2;
    }
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    strcpy(fw.mmcu, "atmega2560"); /* a bare ELF carries no .mmcu section */
    fw.frequency = F_CPU;
    avr = avr_make_mcu_by_name(fw.mmcu);
    if (!avr) {
        fprintf(stderr, "no atmega2560 core\n");
        return 2;
    }
    avr_init(avr);
    for (i = 0; i < 8; i++)
        avr_extint_set_strict_lvl_trig(avr, (uint8_t)i, 0);
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr->sleep = no_sleep;

    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_xoff, NULL);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);

    watch('H', 3, 0); watch('H', 4, 1); watch('H', 5, 2);
    watch('L', 3, 3); watch('L', 4, 4); watch('L', 5, 5);
    watch('A', 0, 6); watch('A', 1, 7); watch('A', 2, 8);
    for (i = 0; i < 6; i++)
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + i),
                      (uint32_t)strtoul(argv[3 + i], NULL, 10));

    while (fgets(line, sizeof line, stdin)) {
        char *p = line, *end_p;
        unsigned t = (unsigned)strtoul(p, &end_p, 10);
        if (end_p == p)
            continue;
        p = end_p;
        while (*p == ' ')
            p++;
        while (p[0] && p[1] && p[0] != '\n' && n_sched < MAX_SCHED) {
            char hex[3] = {p[0], p[1], 0};
            sched_ms[n_sched] = t;
            sched_byte[n_sched++] = (unsigned char)strtoul(hex, NULL, 16);
            p += 2;
        }
    }

    sim_ms = strtoul(argv[2], NULL, 10);
    end = (unsigned long long)sim_ms * ms_cycles;
    next_ms = ms_cycles;
    while (avr->cycle < end) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
        if (avr->cycle >= next_ms) {
            unsigned now_ms = (unsigned)(avr->cycle / ms_cycles);
            if (out_len) {
                printf("U %u ", now_ms);
                for (i = 0; i < out_len; i++)
                    printf("%02x", out_buf[i]);
                printf("\n");
                out_len = 0;
            }
            /* feed bytes that are due, only while the UART FIFO accepts them */
            while (next < n_sched && sched_ms[next] <= now_ms && xon) {
                avr_raise_irq(uart_in, sched_byte[next++]);
            }
            next_ms += ms_cycles;
        }
    }
    printf("E %llu %d\n", (unsigned long long)avr->cycle, state);
    return 0;
}
