/* libFuzzer target: the firmware's link parser and message handlers on the host HAL of tests. */
/*
 * What runs: firmware/src/core (link.c, app.c, upload.c, params.c, sign.c, sha256.c, ... and the
 * generated law) on tests/firmware/host_hal.c, driven the way src/main.c drives it: every
 * simulated millisecond up to 12 bytes arrive from the wire into a 128-byte receive ring (as
 * at 115200 baud; a full ring drops bytes, as the UART interrupt does), the loop hands ring bytes
 * to app_rx_byte while app_rx_ready(), then control update when due, app_poll, control update
 * when due. Built with -fsanitize=fuzzer,address,undefined.
 *
 * Input: two configuration bytes, then records until the input ends.
 *   config byte 0, bits 0-1: reset cause (power-on, watchdog, reset pin, brown-out); 2: a signing
 *   key provisioned in EEPROM (FUZZ_KEY); 3: a valid parameter record in EEPROM; 4: only 64
 *   bytes of transmit room; 5: EEPROM busy for 2 polls after each write; 6: a warm-resume pulse
 *   record; 7: no potentiometer block at boot for the first 5 ms.
 *   config byte 1, bit 0: both key records damaged (signing fails closed); 1: a saved signing
 *   timestamp (FUZZ_T0 + 500); 2: the first 3 EEPROM writes are lost; 3: hal_cycles advances 5000
 *   per call (cycle counts, overrun flags); 4: a host that answers every SCOUT_TRAJ_REQUEST with
 *   its item (valid, signed when bit 2 of byte 0 is set; times 40 ms apart, the start pose plus
 *   seq * 2e-4 rad on L2), so that a COUNT record alone uploads up to the full 64 items.
 *   record 0x00..0x7F: the next (b + 1) bytes go on the wire as they are (raw frames, garbage).
 *   record 0x80..0x9F: ((b & 0x1F) + 1) * 10 ms pass with the loop running.
 *   record 0xA0..0xBF: the clock jumps (b & 0x1F) + 1 ms without the loop (a stall: late updates).
 *   record 0xC0..0xDF: a frame built here with a valid CRC: [selector][len][len payload bytes];
 *     b bit 0 signed with FUZZ_KEY and a fresh timestamp, bit 1 signed with a wrong key, bit 2
 *     reuse the last timestamp (a replay), bit 3 MAVLink 1 framing (ids < 256), bit 4 sent by
 *     system 1 (the firmware's own id) instead of 255. The selector picks a message id.
 *   record 0xE0..0xFF: the next 6 bytes set the potentiometers (ADC sum = byte * 16; at the
 *     start they read the study's start pose).
 *
 * With FUZZ_LINK_TRACE=FILE in the environment every byte the firmware sends is appended to FILE
 * (to see what a seed or a crashing input does: decode it with pymavlink).
 *
 * The checks beyond the sanitizers, and the signing oracle: fuzz_checks.c. The frames built
 * here: fuzz_frames.c; the EEPROM records: fuzz_eeprom.c.
 */
#include <stddef.h>         /* size_t */
#include <stdint.h>         /* fixed-width integers */
#include <stdlib.h>         /* getenv */
#include <stdio.h>          /* fopen, fflush: the trace */
#include <string.h>         /* memcpy */
#include "core/app.h"       /* app_*: the firmware logic under test */
#include "core/sign.h"      /* SIGN_KEY_ADDR0, record layout */
#include "fuzz_link.h"      /* stub_*, fuzz_*: the other units */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define WIRE_MAX 8192u
#define RING 128u
#define BYTES_PER_MS 12u
#define MAX_MS 30000u          /* simulated time per input at most */

/* Potentiometer sums at the study's start pose (tests/firmware/fwtest.py START_POSE, default
   calibration): runs can start (START checks the distance to waypoint 0). */
static const uint16_t START_SUMS[SCOUT_CH] = {1344, 1084, 2860, 2748, 1084, 2860};

static uint8_t wire[WIRE_MAX];
static uint32_t wire_head, wire_len;
static uint8_t ring[RING];
static uint32_t ring_head, ring_len;
static uint32_t ms_run;
static uint8_t started; /* the first input has come: the parameter record and trace are made */

/* One millisecond of src/main.c. */
static void run_ms(void)
{
    uint32_t n;
    stub_ms++;
    ms_run++;
    stub_adc_count = (uint16_t)(stub_adc_count + 10u);
    if (stub_ms == 5)
        stub_adc_full = 1;
    if (stub_ms % 20u == 0)
        stub_servo_frame();
    for (n = 0; n < BYTES_PER_MS && wire_head < wire_len; n++) { /* the UART interrupt */
        uint8_t b = wire[wire_head++];
        if (ring_len < RING - 1u) { /* ring of 128 holds 127, as the AVR's */
            ring[(ring_head + ring_len) % RING] = b;
            ring_len++;
        }
    }
    while (ring_len && app_rx_ready()) {
        uint8_t b = ring[ring_head];
        ring_head = (ring_head + 1u) % RING;
        ring_len--;
        fuzz_watch_delivered(b);
        app_rx_byte(b);
    }
    if (app_control_due())
        app_control_update();
    app_poll();
    if (app_control_due())
        app_control_update();
    fuzz_check_output();
    fuzz_check_state();
}

static void run_for(uint32_t ms)
{
    while (ms-- && ms_run < MAX_MS)
        run_ms();
}

static void drain_wire(void)
{
    while ((wire_head < wire_len || ring_len) && ms_run < MAX_MS)
        run_ms();
    wire_head = wire_len = 0;
}

void fuzz_put_wire(const uint8_t *p, uint32_t n)
{
    if (wire_head == wire_len)
        wire_head = wire_len = 0; /* all delivered: start over */
    if (wire_len + n > WIRE_MAX)
        n = WIRE_MAX - wire_len;
    memcpy(&wire[wire_len], p, n);
    wire_len += n;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const uint8_t causes[4] = {0x01, 0x08, 0x02, 0x04};
    size_t i = 2;
    uint8_t cfg, cfg2, c;

    if (size < 2)
        return 0;
    if (!started) {
        const char *t = getenv("FUZZ_LINK_TRACE");
        fuzz_make_param_record();
        started = 1;
        fuzz_trace = t ? fopen(t, "ab") : NULL;
    }
    cfg = data[0];
    cfg2 = data[1];
    stub_reset();
    memcpy(stub_adc_sum, START_SUMS, sizeof START_SUMS);
    if (cfg & 4u)
        fuzz_put_key_record();
    if (cfg & 8u)
        fuzz_put_param_record();
    if (cfg & 16u)
        stub_tx_space = 64;
    if (cfg & 32u)
        stub_eeprom_busy_polls = 2;
    if (cfg & 64u) {
        for (c = 0; c < SCOUT_CH; c++)
            stub_resume_ticks[c] = (uint16_t)(3000u + 7u * c);
        stub_resume_mask = 0x3F;
    }
    if (cfg & 128u)
        stub_adc_full = 0;
    if (cfg2 & 1u) { /* 'S' 'K' present, CRCs wrong */
        fuzz_put_key_record();
        memcpy(&stub_eeprom[SIGN_KEY_ADDR1], &stub_eeprom[SIGN_KEY_ADDR0], SIGN_KEY_RECORD_LEN);
        stub_eeprom[SIGN_KEY_ADDR0 + 9u] ^= 0x55u;
        stub_eeprom[SIGN_KEY_ADDR1 + 9u] ^= 0x55u;
    }
    if (cfg2 & 2u)
        fuzz_put_ts_record(FUZZ_T0 + 500u);
    if (cfg2 & 4u)
        stub_eeprom_fail_writes = 3;
    if (cfg2 & 8u)
        stub_cycles_per_call = 5000;
    fuzz_checks_reset((cfg & 4u) != 0, (cfg2 & 1u) != 0, (cfg2 & 16u) != 0);
    fuzz_frames_reset((cfg & 4u) != 0);
    wire_head = wire_len = ring_head = ring_len = 0;
    ms_run = 0;
    app_init(causes[cfg & 3u]);

    while (i < size && ms_run < MAX_MS) {
        uint8_t b = data[i++];
        if (b < 0x80u) {
            size_t n = (size_t)b + 1u;
            if (n > size - i)
                n = size - i;
            fuzz_put_wire(&data[i], (uint32_t)n);
            i += n;
            drain_wire();
        } else if (b < 0xA0u) {
            run_for(((uint32_t)(b & 0x1Fu) + 1u) * 10u);
        } else if (b < 0xC0u) {
            stub_ms += (uint32_t)(b & 0x1Fu) + 1u; /* the loop stalls; the watchdog would not */
        } else if (b < 0xE0u) {
            uint8_t sel, len;
            if (size - i < 2)
                break;
            sel = data[i++];
            len = data[i++];
            if (len > size - i)
                len = (uint8_t)(size - i);
            fuzz_build_frame(b, sel, &data[i], len);
            i += len;
            drain_wire();
        } else {
            for (c = 0; c < SCOUT_CH && i < size; c++)
                stub_adc_sum[c] = (uint16_t)(data[i++] * 16u);
        }
    }
    run_for(20); /* what the last bytes started */
    if (fuzz_trace)
        fflush(fuzz_trace);
    return 0;
}
