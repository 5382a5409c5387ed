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
 * Checks beyond the sanitizers (a failure aborts: a crash for the fuzzer): every byte the
 * firmware sends belongs to a well-formed MAVLink 2 frame with a correct CRC; what those frames
 * say stays within the protocol (requested and accepted items within the 64-item capacity,
 * states, results and parameter indices in range); every attached servo's pulse and target stay
 * within 400..2600 us. (ASan does not see an overflow inside one object, e.g. past a trajectory
 * buffer into the next field of the same struct: these checks are what catch its effects.)
 * Signing: with a key provisioned and no frame in the input carrying a valid signature with it
 * (checked here, frame by frame), or with the key records damaged, no command, upload or key
 * change may be taken: any COMMAND_ACK but ERR_AUTH, any TRAJ_REQUEST, any TRAJ_ACK but ERR_AUTH,
 * any "signing key set / off" fails the input.
 */
#include <stddef.h>         /* size_t */
#include <stdint.h>         /* fixed-width integers */
#include <stdlib.h>         /* abort, getenv */
#include <stdio.h>          /* fprintf: what a failed check saw */
#include <string.h>         /* memcpy, memset */
#include "core/app.h"       /* app_*: the firmware logic under test */
#include "core/params.h"    /* params_defaults, params_save_*: a valid EEPROM record */
#include "core/sign.h"      /* SIGN_KEY_ADDR0, record layout */
#include "core/sha256.h"    /* sha256_*: signing the frames built here */
#include "core/crc16.h"     /* crc16_*: CRCs of frames and records */
#include "scout/mavlink.h"  /* generated dialect: CRC extras, and a parser for the output */

/* host_hal.c (tests/firmware): the stub hardware */
extern uint32_t stub_ms;
extern uint8_t stub_tx[];
extern uint32_t stub_tx_len;
extern uint16_t stub_tx_space;
extern uint16_t stub_adc_sum[SCOUT_CH];
extern uint16_t stub_adc_count;
extern uint8_t stub_adc_full;
extern uint16_t stub_servo_cur[SCOUT_CH], stub_servo_target[SCOUT_CH];
extern uint8_t stub_servo_want;
extern uint16_t stub_resume_ticks[SCOUT_CH];
extern uint8_t stub_resume_mask;
extern uint8_t stub_eeprom[4096];
extern uint8_t stub_eeprom_busy_polls;
extern uint8_t stub_eeprom_fail_writes;
extern uint32_t stub_cycles_per_call;
void stub_reset(void);
void stub_servo_frame(void);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FUZZ_T0 400000000000ull /* first signing timestamp (as the seeds use) */
#define WIRE_MAX 8192u
#define RING 128u
#define BYTES_PER_MS 12u
#define MAX_MS 30000u          /* simulated time per input at most */
static const uint8_t FUZZ_KEY[32] = {1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11,
                                     12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22,
                                     23, 24, 25, 26, 27, 28, 29, 30, 31, 32};

/* Potentiometer sums at the study's start pose (tests/firmware/fwtest.py START_POSE, default
   calibration): runs can start (START checks the distance to waypoint 0). */
static const uint16_t START_SUMS[SCOUT_CH] = {1344, 1084, 2860, 2748, 1084, 2860};

static const uint32_t SELECT[] = {
    MAVLINK_MSG_ID_HEARTBEAT,          MAVLINK_MSG_ID_SCOUT_COMMAND,
    MAVLINK_MSG_ID_SCOUT_TRAJ_COUNT,   MAVLINK_MSG_ID_SCOUT_TRAJ_ITEM,
    MAVLINK_MSG_ID_PARAM_SET,          MAVLINK_MSG_ID_PARAM_REQUEST_READ,
    MAVLINK_MSG_ID_PARAM_REQUEST_LIST, MAVLINK_MSG_ID_SETUP_SIGNING,
    MAVLINK_MSG_ID_PARAM_VALUE,        MAVLINK_MSG_ID_SCOUT_TRAJ_ACK,
    MAVLINK_MSG_ID_COMMAND_LONG,       MAVLINK_MSG_ID_STATUSTEXT,
};

static uint8_t wire[WIRE_MAX];
static uint32_t wire_head, wire_len;
static uint8_t ring[RING];
static uint32_t ring_head, ring_len;
static uint32_t ms_run;
static uint64_t sign_ts;
static uint8_t seq;
static mavlink_message_t out_msg; /* parser of what the firmware sends */
static mavlink_status_t out_status;
static FILE *trace;
static uint8_t auto_items, auto_signed;
static uint8_t keyed, broken, valid_sig_seen; /* the signing oracle */

static void build_frame(uint8_t flags, uint8_t sel, const uint8_t *payload, uint8_t len);

/* Start pose in wire units (1e-4 rad), for the items the automatic host sends. */
static const int16_t START_Q[SCOUT_CH] = {-6747, -24951, 23529, 6747, -24951, 23529};

/* The automatic host: the item the firmware asks for. */
static void answer_request(const mavlink_message_t *m)
{
    mavlink_scout_traj_request_t rq;
    mavlink_scout_traj_item_t it;
    uint8_t c;
    mavlink_msg_scout_traj_request_decode(m, &rq);
    memset(&it, 0, sizeof it);
    it.traj_id = rq.traj_id;
    it.seq = rq.seq;
    it.t_ms = (uint16_t)(40u * rq.seq);
    for (c = 0; c < SCOUT_CH; c++)
        it.q[c] = START_Q[c];
    it.q[1] = (int16_t)(it.q[1] + 2 * (rq.seq & 0xFF));
    it.target_system = 1;
    it.target_component = 1;
    build_frame(auto_signed ? 1u : 0u, 3 /* SCOUT_TRAJ_ITEM */, (const uint8_t *)&it,
                MAVLINK_MSG_ID_SCOUT_TRAJ_ITEM_LEN);
}

static void fail(const char *what)
{
    fprintf(stderr, "fuzz_link: check failed: %s (t = %u ms)\n", what, (unsigned)stub_ms);
    if (trace) {
        fwrite(stub_tx, 1, stub_tx_len, trace); /* the frames of this millisecond too */
        fclose(trace);
    }
    abort();
}

static void sign48(const uint8_t *key, const uint8_t *frame, uint16_t n, const uint8_t *link_ts,
                   uint8_t out[6])
{
    sha256_t h;
    sha256_init(&h);
    sha256_update(&h, key, 32);
    sha256_update(&h, frame, n);
    sha256_update(&h, link_ts, 7);
    sha256_final(&h, out, 6);
}

/* Bytes as the firmware receives them (after the ring's drops): does a frame validly signed
   with FUZZ_KEY end at the newest one? Any start byte counts, not only where a parser would
   be (the firmware drops frames longer than 42 bytes and may find one inside). From then on
   the firmware may take protected messages, so the signing oracle stands down. */
#define HIST 512u
static uint8_t hist[HIST];
static uint32_t hist_n; /* bytes delivered so far */

static uint8_t hist_at(uint32_t i)
{
    return hist[i % HIST];
}

static void watch_delivered(uint8_t b)
{
    uint32_t len, s, j = hist_n, k;
    hist[hist_n++ % HIST] = b;
    for (len = 0; len < 256u; len++) {
        uint8_t f[10 + 255 + 2], sig[13], mac[6];
        const mavlink_msg_entry_t *e;
        uint32_t msgid;
        uint16_t crc;
        if (j < 24u + len)
            break;
        s = j - 24u - len; /* header 10, payload, CRC 2, signature 13: 25 + len bytes */
        if (hist_at(s) != MAVLINK_STX || hist_at(s + 1u) != len || !(hist_at(s + 2u) & 1u))
            continue;
        for (k = 0; k < 12u + len; k++)
            f[k] = hist_at(s + k);
        for (k = 0; k < 13u; k++)
            sig[k] = hist_at(s + 12u + len + k);
        msgid = f[7] | ((uint32_t)f[8] << 8) | ((uint32_t)f[9] << 16);
        e = mavlink_get_msg_entry(msgid);
        crc = crc16_byte(crc16_buf(CRC16_INIT, &f[1], (uint16_t)(9u + len)),
                         e ? e->crc_extra : 0);
        if (!e || f[10u + len] != (uint8_t)crc || f[11u + len] != (uint8_t)(crc >> 8))
            continue;
        sign48(FUZZ_KEY, f, (uint16_t)(12u + len), sig, mac);
        if (memcmp(mac, &sig[7], 6) == 0)
            valid_sig_seen = 1;
    }
}

static void oracle(const char *what)
{
    if (broken || (keyed && !valid_sig_seen))
        fail(what);
}

/* What one frame the firmware sent says must stay within the protocol. */
static void check_message(const mavlink_message_t *m)
{
    if (m->msgid == MAVLINK_MSG_ID_SCOUT_COMMAND_ACK && mavlink_msg_scout_command_ack_get_result(m) != 8)
        oracle("command taken without a valid signature");
    if (m->msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_REQUEST)
        oracle("upload started without a valid signature");
    if (m->msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_ACK && mavlink_msg_scout_traj_ack_get_result(m) != 9)
        oracle("trajectory message taken without a valid signature");
    if (m->msgid == MAVLINK_MSG_ID_STATUSTEXT) {
        char text[50];
        mavlink_msg_statustext_get_text(m, text);
        if (memcmp(text, "Scout: signing", 14) == 0)
            oracle("key changed without a valid signature");
    }
    switch (m->msgid) {
    case MAVLINK_MSG_ID_SCOUT_TRAJ_REQUEST:
        if (mavlink_msg_scout_traj_request_get_seq(m) >= TRAJ_CAPACITY)
            fail("item requested beyond the trajectory capacity");
        break;
    case MAVLINK_MSG_ID_SCOUT_TRAJ_ACK:
        if (mavlink_msg_scout_traj_ack_get_result(m) > 9)
            fail("trajectory result out of range");
        if (mavlink_msg_scout_traj_ack_get_result(m) == 0 &&
            (mavlink_msg_scout_traj_ack_get_seq(m) == 0 ||
             mavlink_msg_scout_traj_ack_get_seq(m) > TRAJ_CAPACITY))
            fail("accepted trajectory of impossible length");
        break;
    case MAVLINK_MSG_ID_SCOUT_COMMAND_ACK:
        if (mavlink_msg_scout_command_ack_get_result(m) > 8 ||
            mavlink_msg_scout_command_ack_get_state(m) > 5)
            fail("command result or state out of range");
        break;
    case MAVLINK_MSG_ID_SCOUT_STATUS:
        if (mavlink_msg_scout_status_get_state(m) > 5 ||
            mavlink_msg_scout_status_get_traj_count(m) > TRAJ_CAPACITY ||
            mavlink_msg_scout_status_get_traj_capacity(m) != TRAJ_CAPACITY ||
            mavlink_msg_scout_status_get_signing(m) > 2)
            fail("status out of range");
        break;
    case MAVLINK_MSG_ID_SCOUT_TELEMETRY:
        if (mavlink_msg_scout_telemetry_get_state(m) > 5 ||
            mavlink_msg_scout_telemetry_get_wp_index(m) >= TRAJ_CAPACITY)
            fail("telemetry out of range");
        break;
    case MAVLINK_MSG_ID_PARAM_VALUE:
        if (mavlink_msg_param_value_get_param_index(m) >= P_COUNT ||
            mavlink_msg_param_value_get_param_count(m) != P_COUNT)
            fail("parameter index out of range");
        break;
    default:
        break;
    }
}

static void check_output(void)
{
    uint32_t i;
    if (trace && stub_tx_len)
        fwrite(stub_tx, 1, stub_tx_len, trace);
    for (i = 0; i < stub_tx_len; i++) {
        mavlink_status_t r;
        uint8_t res;
        if ((out_status.parse_state == MAVLINK_PARSE_STATE_IDLE ||
             out_status.parse_state == MAVLINK_PARSE_STATE_UNINIT) &&
            stub_tx[i] != MAVLINK_STX)
            fail("byte outside a MAVLink 2 frame in the output");
        res = mavlink_frame_char_buffer(&out_msg, &out_status, stub_tx[i], NULL, &r);
        if (res == MAVLINK_FRAMING_BAD_CRC || res == MAVLINK_FRAMING_BAD_SIGNATURE ||
            out_status.parse_error)
            fail("malformed frame in the output");
        if (res == MAVLINK_FRAMING_OK && (out_msg.incompat_flags || out_msg.magic != MAVLINK_STX))
            fail("output frame not plain MAVLink 2");
        if (res == MAVLINK_FRAMING_OK)
            check_message(&out_msg);
        if (res == MAVLINK_FRAMING_OK && auto_items &&
            out_msg.msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_REQUEST)
            answer_request(&out_msg);
    }
    stub_tx_len = 0;
}

static void check_state(void)
{
    uint8_t c;
    if (app_state() > 5)
        fail("state out of range");
    for (c = 0; c < SCOUT_CH; c++)
        if ((stub_servo_want & (1u << c)) &&
            (stub_servo_cur[c] < 800 || stub_servo_cur[c] > 5200 || stub_servo_target[c] < 800 ||
             stub_servo_target[c] > 5200))
            fail("servo pulse outside 400..2600 us");
}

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
        watch_delivered(b);
        app_rx_byte(b);
    }
    if (app_control_due())
        app_control_update();
    app_poll();
    if (app_control_due())
        app_control_update();
    check_output();
    check_state();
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

static void put_wire(const uint8_t *p, uint32_t n)
{
    if (wire_head == wire_len)
        wire_head = wire_len = 0; /* all delivered: start over */
    if (wire_len + n > WIRE_MAX)
        n = WIRE_MAX - wire_len;
    memcpy(&wire[wire_len], p, n);
    wire_len += n;
}

/* A frame with a correct CRC (and signature when asked) around a payload from the input. */
static void build_frame(uint8_t flags, uint8_t sel, const uint8_t *payload, uint8_t len)
{
    uint8_t f[MAVLINK_NUM_NON_PAYLOAD_BYTES + 255 + MAVLINK_SIGNATURE_BLOCK_LEN];
    uint32_t msgid = SELECT[sel % (sizeof SELECT / sizeof SELECT[0])];
    const mavlink_msg_entry_t *e = mavlink_get_msg_entry(msgid);
    uint8_t v1 = (flags & 8u) && msgid < 256u, signed_ = (flags & 3u) && !v1;
    uint16_t crc, n = 0;

    f[n++] = v1 ? MAVLINK_STX_MAVLINK1 : MAVLINK_STX;
    f[n++] = len;
    if (!v1) {
        f[n++] = signed_ ? MAVLINK_IFLAG_SIGNED : 0;
        f[n++] = 0;
    }
    f[n++] = seq++;
    f[n++] = (flags & 16u) ? 1u : 255u;
    f[n++] = 190;
    f[n++] = (uint8_t)msgid;
    if (!v1) {
        f[n++] = (uint8_t)(msgid >> 8);
        f[n++] = (uint8_t)(msgid >> 16);
    }
    memcpy(&f[n], payload, len);
    n = (uint16_t)(n + len);
    crc = crc16_buf(CRC16_INIT, &f[1], (uint16_t)(n - 1u));
    crc = crc16_byte(crc, e ? e->crc_extra : 0);
    f[n] = (uint8_t)crc;
    f[n + 1u] = (uint8_t)(crc >> 8);
    if (signed_) {
        uint8_t *s = &f[n + 2u], key[32], i;
        memcpy(key, FUZZ_KEY, sizeof key);
        if (flags & 2u)
            key[0] ^= 0x80u;
        if (!(flags & 4u))
            sign_ts++;
        s[0] = 0; /* link id */
        for (i = 0; i < 6; i++)
            s[1 + i] = (uint8_t)(sign_ts >> (8u * i));
        sign48(key, f, (uint16_t)(n + 2u), s, s + 7);
        put_wire(f, (uint32_t)n + 2u + MAVLINK_SIGNATURE_BLOCK_LEN);
    } else {
        put_wire(f, (uint32_t)n + 2u);
    }
}

static uint8_t param_record[PARAM_RECORD_LEN];
static uint8_t have_param_record;

/* The EEPROM parameter record the firmware itself writes for its defaults (computed once). */
static void make_param_record(void)
{
    float v[P_COUNT];
    stub_reset();
    params_defaults(v);
    v[P_TELEM_HZ] = 50.0f; /* not the default, so that loading it changes something */
    v[P_PERIOD_MS] = 20.0f;
    params_save_begin(v);
    while (params_save_poll(v))
        ;
    memcpy(param_record, &stub_eeprom[PARAM_EEPROM_BASE], sizeof param_record);
    have_param_record = 1;
}

static void put_ts_record(uint64_t ts)
{
    uint8_t r[SIGN_TS_RECORD_LEN], i;
    uint16_t crc;
    r[0] = 'T';
    for (i = 0; i < 6; i++)
        r[1 + i] = (uint8_t)(ts >> (8u * i));
    crc = crc16_buf(CRC16_INIT, r, SIGN_TS_RECORD_LEN - 2u);
    r[SIGN_TS_RECORD_LEN - 2u] = (uint8_t)crc;
    r[SIGN_TS_RECORD_LEN - 1u] = (uint8_t)(crc >> 8);
    memcpy(&stub_eeprom[SIGN_TS_ADDR1], r, sizeof r);
}

static void put_key_record(void)
{
    uint8_t r[SIGN_KEY_RECORD_LEN];
    uint16_t crc;
    r[0] = 'S';
    r[1] = 'K';
    r[2] = SIGN_LAYOUT_VERSION;
    r[3] = 1;
    memcpy(&r[4], FUZZ_KEY, sizeof FUZZ_KEY);
    crc = crc16_buf(CRC16_INIT, r, SIGN_KEY_RECORD_LEN - 2u);
    r[SIGN_KEY_RECORD_LEN - 2u] = (uint8_t)crc;
    r[SIGN_KEY_RECORD_LEN - 1u] = (uint8_t)(crc >> 8);
    memcpy(&stub_eeprom[SIGN_KEY_ADDR0], r, sizeof r);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const uint8_t causes[4] = {0x01, 0x08, 0x02, 0x04};
    size_t i = 2;
    uint8_t cfg, cfg2, c;

    if (size < 2)
        return 0;
    if (!have_param_record) {
        const char *t = getenv("FUZZ_LINK_TRACE");
        make_param_record();
        trace = t ? fopen(t, "ab") : NULL;
    }
    cfg = data[0];
    cfg2 = data[1];
    stub_reset();
    memcpy(stub_adc_sum, START_SUMS, sizeof START_SUMS);
    if (cfg & 4u)
        put_key_record();
    if (cfg & 8u)
        memcpy(&stub_eeprom[PARAM_EEPROM_BASE], param_record, sizeof param_record);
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
        put_key_record();
        memcpy(&stub_eeprom[SIGN_KEY_ADDR1], &stub_eeprom[SIGN_KEY_ADDR0], SIGN_KEY_RECORD_LEN);
        stub_eeprom[SIGN_KEY_ADDR0 + 9u] ^= 0x55u;
        stub_eeprom[SIGN_KEY_ADDR1 + 9u] ^= 0x55u;
    }
    if (cfg2 & 2u)
        put_ts_record(FUZZ_T0 + 500u);
    if (cfg2 & 4u)
        stub_eeprom_fail_writes = 3;
    if (cfg2 & 8u)
        stub_cycles_per_call = 5000;
    auto_items = (cfg2 & 16u) != 0;
    auto_signed = (cfg & 4u) != 0;
    keyed = (cfg & 4u) != 0;
    broken = (cfg2 & 1u) != 0;
    valid_sig_seen = 0;
    hist_n = 0;
    wire_head = wire_len = ring_head = ring_len = 0;
    ms_run = 0;
    sign_ts = FUZZ_T0 + 1000000u; /* frames signed here are newer than the seeds' (pymavlink) */
    seq = 0;
    memset(&out_status, 0, sizeof out_status);
    app_init(causes[cfg & 3u]);

    while (i < size && ms_run < MAX_MS) {
        uint8_t b = data[i++];
        if (b < 0x80u) {
            size_t n = (size_t)b + 1u;
            if (n > size - i)
                n = size - i;
            put_wire(&data[i], (uint32_t)n);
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
            build_frame(b, sel, &data[i], len);
            i += len;
            drain_wire();
        } else {
            for (c = 0; c < SCOUT_CH && i < size; c++)
                stub_adc_sum[c] = (uint16_t)(data[i++] * 16u);
        }
    }
    run_for(20); /* what the last bytes started */
    if (trace)
        fflush(trace);
    return 0;
}
