/* The link fuzzer's checks of what the firmware sends and does, and the signing oracle. */
/*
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
#include <stdio.h>          /* fprintf: what a failed check saw; the trace */
#include <stdlib.h>         /* abort */
#include <string.h>         /* memcpy, memset */
#include "core/app.h"       /* app_*: the firmware logic under test */
#include "core/crc16.h"     /* crc16_*: CRCs of the frames watched for a signature */
#include "core/traj.h"      /* TRAJ_CAPACITY */
#include "core/params.h"    /* P_COUNT */
#include "scout/mavlink.h"  /* generated dialect: a parser for the output */
#include "fuzz_link.h"      /* stub_*, FUZZ_KEY, fuzz_sign48, fuzz_answer_request */

FILE *fuzz_trace;
static mavlink_message_t out_msg; /* parser of what the firmware sends */
static mavlink_status_t out_status;
static uint8_t auto_items; /* the automatic host answers each TRAJ_REQUEST */
static uint8_t keyed, broken, valid_sig_seen; /* the signing oracle */
#define HIST 512u
static uint8_t hist[HIST];
static uint32_t hist_n; /* bytes delivered so far (the last HIST kept) */

void fuzz_checks_reset(uint8_t keyed_, uint8_t broken_, uint8_t auto_items_)
{
    auto_items = auto_items_;
    keyed = keyed_;
    broken = broken_;
    valid_sig_seen = 0;
    hist_n = 0;
    memset(&out_status, 0, sizeof out_status);
}

void fuzz_fail(const char *what)
{
    fprintf(stderr, "fuzz_link: check failed: %s (t = %u ms)\n", what, (unsigned)stub_ms);
    if (fuzz_trace) {
        fwrite(stub_tx, 1, stub_tx_len, fuzz_trace); /* the frames of this millisecond too */
        fclose(fuzz_trace);
    }
    abort();
}

/* Bytes as the firmware receives them (after the ring's drops): does a frame validly signed
   with FUZZ_KEY end at the newest one? Any start byte counts, not only where a parser would
   be (the firmware drops frames longer than 42 bytes and may find one inside). From then on
   the firmware may take protected messages, so the signing oracle stands down. */
static uint8_t hist_at(uint32_t i)
{
    return hist[i % HIST];
}

void fuzz_watch_delivered(uint8_t b)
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
        fuzz_sign48(FUZZ_KEY, f, (uint16_t)(12u + len), sig, mac);
        if (memcmp(mac, &sig[7], 6) == 0)
            valid_sig_seen = 1;
    }
}

static void oracle(const char *what)
{
    if (broken || (keyed && !valid_sig_seen))
        fuzz_fail(what);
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
            fuzz_fail("item requested beyond the trajectory capacity");
        break;
    case MAVLINK_MSG_ID_SCOUT_TRAJ_ACK:
        if (mavlink_msg_scout_traj_ack_get_result(m) > 9)
            fuzz_fail("trajectory result out of range");
        if (mavlink_msg_scout_traj_ack_get_result(m) == 0 &&
            (mavlink_msg_scout_traj_ack_get_seq(m) == 0 ||
             mavlink_msg_scout_traj_ack_get_seq(m) > TRAJ_CAPACITY))
            fuzz_fail("accepted trajectory of impossible length");
        break;
    case MAVLINK_MSG_ID_SCOUT_COMMAND_ACK:
        if (mavlink_msg_scout_command_ack_get_result(m) > 8 ||
            mavlink_msg_scout_command_ack_get_state(m) > 5)
            fuzz_fail("command result or state out of range");
        break;
    case MAVLINK_MSG_ID_SCOUT_STATUS:
        if (mavlink_msg_scout_status_get_state(m) > 5 ||
            mavlink_msg_scout_status_get_traj_count(m) > TRAJ_CAPACITY ||
            mavlink_msg_scout_status_get_traj_capacity(m) != TRAJ_CAPACITY ||
            mavlink_msg_scout_status_get_signing(m) > 2)
            fuzz_fail("status out of range");
        break;
    case MAVLINK_MSG_ID_SCOUT_TELEMETRY:
        if (mavlink_msg_scout_telemetry_get_state(m) > 5 ||
            mavlink_msg_scout_telemetry_get_wp_index(m) >= TRAJ_CAPACITY)
            fuzz_fail("telemetry out of range");
        break;
    case MAVLINK_MSG_ID_PARAM_VALUE:
        if (mavlink_msg_param_value_get_param_index(m) >= P_COUNT ||
            mavlink_msg_param_value_get_param_count(m) != P_COUNT)
            fuzz_fail("parameter index out of range");
        break;
    default:
        break;
    }
}

void fuzz_check_output(void)
{
    uint32_t i;
    if (fuzz_trace && stub_tx_len)
        fwrite(stub_tx, 1, stub_tx_len, fuzz_trace);
    for (i = 0; i < stub_tx_len; i++) {
        mavlink_status_t r;
        uint8_t res;
        if ((out_status.parse_state == MAVLINK_PARSE_STATE_IDLE ||
             out_status.parse_state == MAVLINK_PARSE_STATE_UNINIT) &&
            stub_tx[i] != MAVLINK_STX)
            fuzz_fail("byte outside a MAVLink 2 frame in the output");
        res = mavlink_frame_char_buffer(&out_msg, &out_status, stub_tx[i], NULL, &r);
        if (res == MAVLINK_FRAMING_BAD_CRC || res == MAVLINK_FRAMING_BAD_SIGNATURE ||
            out_status.parse_error)
            fuzz_fail("malformed frame in the output");
        if (res == MAVLINK_FRAMING_OK && (out_msg.incompat_flags || out_msg.magic != MAVLINK_STX))
            fuzz_fail("output frame not plain MAVLink 2");
        if (res == MAVLINK_FRAMING_OK)
            check_message(&out_msg);
        if (res == MAVLINK_FRAMING_OK && auto_items &&
            out_msg.msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_REQUEST)
            fuzz_answer_request(&out_msg);
    }
    stub_tx_len = 0;
}

void fuzz_check_state(void)
{
    uint8_t c;
    if (app_state() > 5)
        fuzz_fail("state out of range");
    for (c = 0; c < SCOUT_CH; c++)
        if ((stub_servo_want & (1u << c)) &&
            (stub_servo_cur[c] < 800 || stub_servo_cur[c] > 5200 || stub_servo_target[c] < 800 ||
             stub_servo_target[c] > 5200))
            fuzz_fail("servo pulse outside 400..2600 us");
}
