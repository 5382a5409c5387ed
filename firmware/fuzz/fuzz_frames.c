/* What the link fuzzer sends the firmware beside raw bytes: built frames, the automatic host. */
#include <stdint.h>         /* fixed-width integers */
#include <string.h>         /* memcpy, memset */
#include "core/sha256.h"    /* sha256_*: signing the frames built here */
#include "core/crc16.h"     /* crc16_*: CRCs of frames */
#include "scout/mavlink.h"  /* generated dialect: ids, CRC extras, the item message */
#include "fuzz_link.h"      /* fuzz_put_wire */

const uint8_t FUZZ_KEY[32] = {1,  2,  3,  4,  5,  6,  7,  8,  9,  10, 11,
                              12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22,
                              23, 24, 25, 26, 27, 28, 29, 30, 31, 32};

static const uint32_t SELECT[] = {
    MAVLINK_MSG_ID_HEARTBEAT,          MAVLINK_MSG_ID_SCOUT_COMMAND,
    MAVLINK_MSG_ID_SCOUT_TRAJ_COUNT,   MAVLINK_MSG_ID_SCOUT_TRAJ_ITEM,
    MAVLINK_MSG_ID_PARAM_SET,          MAVLINK_MSG_ID_PARAM_REQUEST_READ,
    MAVLINK_MSG_ID_PARAM_REQUEST_LIST, MAVLINK_MSG_ID_SETUP_SIGNING,
    MAVLINK_MSG_ID_PARAM_VALUE,        MAVLINK_MSG_ID_SCOUT_TRAJ_ACK,
    MAVLINK_MSG_ID_COMMAND_LONG,       MAVLINK_MSG_ID_STATUSTEXT,
};

static uint64_t sign_ts;
static uint8_t seq;
static uint8_t auto_signed;

void fuzz_frames_reset(uint8_t auto_signed_)
{
    auto_signed = auto_signed_;
    sign_ts = FUZZ_T0 + 1000000u; /* frames signed here are newer than the seeds' (pymavlink) */
    seq = 0;
}

/* Start pose in wire units (1e-4 rad), for the items the automatic host sends. */
static const int16_t START_Q[SCOUT_CH] = {-6747, -24951, 23529, 6747, -24951, 23529};

/* The automatic host: the item the firmware asks for. */
void fuzz_answer_request(const mavlink_message_t *m)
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
    fuzz_build_frame(auto_signed ? 1u : 0u, 3 /* SCOUT_TRAJ_ITEM */, (const uint8_t *)&it,
                MAVLINK_MSG_ID_SCOUT_TRAJ_ITEM_LEN);
}

void fuzz_sign48(const uint8_t *key, const uint8_t *frame, uint16_t n, const uint8_t *link_ts,
                   uint8_t out[6])
{
    sha256_t h;
    sha256_init(&h);
    sha256_update(&h, key, 32);
    sha256_update(&h, frame, n);
    sha256_update(&h, link_ts, 7);
    sha256_final(&h, out, 6);
}

void fuzz_build_frame(uint8_t flags, uint8_t sel, const uint8_t *payload, uint8_t len)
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
        fuzz_sign48(key, f, (uint16_t)(n + 2u), s, s + 7);
        fuzz_put_wire(f, (uint32_t)n + 2u + MAVLINK_SIGNATURE_BLOCK_LEN);
    } else {
        fuzz_put_wire(f, (uint32_t)n + 2u);
    }
}
