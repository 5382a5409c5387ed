/* MAVLink adaptor, receive side: frames in -> plain events (link_send.c: values -> frames). */
#include <string.h> /* memcpy, memset */
#include "link.h"   /* declarations */
#include "hal.h"    /* hal_flash_read, hal_cycles, markers */
#include "sign.h"   /* sign_check, sign_state: signatures are checked here, not by the library */
#include "link_mav.h" /* the library, configured (with link_send.c) */

mavlink_system_t mavlink_system = {1, 1};
mavlink_status_t link_mav_status; /* one status shared by receive and transmit */
static mavlink_message_t rxmsg; /* the only message buffer */
static uint8_t pending; /* rxmsg holds a frame for us awaiting link_verify: HELD .. CHECKED */
enum { HELD = 1, CHECKING = 2, CHECKED = 3 }; /* check not begun / under way / done (verdict) */
static uint8_t verdict; /* AUTH_* of the CHECKED frame */

link_stats_t link_stats;

static const mavlink_msg_entry_t CORE_FLASH msg_table[] = MAVLINK_MESSAGE_CRCS;
#define MSG_TABLE_N (sizeof msg_table / sizeof msg_table[0])

const mavlink_msg_entry_t *link_msg_entry(uint32_t msgid)
{
    static mavlink_msg_entry_t entry;
    uint16_t lo = 0, hi = MSG_TABLE_N - 1;
    uint32_t id;
    while (lo < hi) { /* bisection over the sorted table, as the library does in RAM */
        uint16_t mid = (uint16_t)((lo + 1u + hi) / 2u);
        hal_flash_read(&id, &msg_table[mid].msgid, sizeof id);
        if (msgid < id)
            hi = (uint16_t)(mid - 1u);
        else
            lo = mid;
    }
    hal_flash_read(&entry, &msg_table[lo], sizeof entry);
    return entry.msgid == msgid ? &entry : NULL;
}

void link_init(uint8_t sysid)
{
    memset(&link_mav_status, 0, sizeof link_mav_status);
    memset(&link_stats, 0, sizeof link_stats);
    mavlink_system.sysid = sysid;
    mavlink_system.compid = MAV_COMP_ID_AUTOPILOT1;
    pending = 0;
    sign_init();
}

void link_set_sysid(uint8_t sysid)
{
    mavlink_system.sysid = sysid;
}

static uint8_t for_us(uint8_t sys, uint8_t comp)
{
    return (sys == 0 || sys == mavlink_system.sysid) &&
           (comp == 0 || comp == mavlink_system.compid);
}

static uint8_t decode(link_event_t *ev)
{
    ev->sysid = rxmsg.sysid;
    ev->compid = rxmsg.compid;
    switch (rxmsg.msgid) {
    case MAVLINK_MSG_ID_HEARTBEAT:
        if (rxmsg.sysid == mavlink_system.sysid)
            break;
        ev->kind = EV_HEARTBEAT;
        return 1;
    case MAVLINK_MSG_ID_SCOUT_COMMAND: {
        mavlink_scout_command_t m;
        mavlink_msg_scout_command_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_COMMAND;
        ev->u.cmd.command = m.command;
        ev->u.cmd.nonce = m.nonce;
        ev->u.cmd.traj_id = m.traj_id;
        return 1;
    }
    case MAVLINK_MSG_ID_SCOUT_TRAJ_COUNT: {
        mavlink_scout_traj_count_t m;
        mavlink_msg_scout_traj_count_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_TRAJ_COUNT;
        ev->u.count.id = m.traj_id;
        ev->u.count.count = m.count;
        ev->u.count.ff_scale = m.ff_scale;
        return 1;
    }
    case MAVLINK_MSG_ID_SCOUT_TRAJ_ITEM: {
        mavlink_scout_traj_item_t m;
        mavlink_msg_scout_traj_item_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_TRAJ_ITEM;
        ev->u.item.id = m.traj_id;
        ev->u.item.seq = m.seq;
        ev->u.item.wp.t_ms = m.t_ms;
        memcpy(ev->u.item.wp.q, m.q, sizeof m.q);
        memcpy(ev->u.item.wp.ff, m.ff, sizeof m.ff);
        return 1;
    }
    case MAVLINK_MSG_ID_SCOUT_STREAM_OPEN: {
        mavlink_scout_stream_open_t m;
        mavlink_msg_scout_stream_open_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_STREAM_OPEN;
        ev->u.count.id = m.stream_id;
        ev->u.count.ff_scale = m.ff_scale;
        return 1;
    }
    case MAVLINK_MSG_ID_SCOUT_STREAM_ITEM: {
        mavlink_scout_stream_item_t m;
        mavlink_msg_scout_stream_item_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_STREAM_ITEM;
        ev->u.sitem.id = m.stream_id;
        ev->u.sitem.seq = m.seq;
        ev->u.sitem.t_ms = m.t_ms;
        ev->u.sitem.flags = m.flags;
        memcpy(ev->u.sitem.wp.q, m.q, sizeof m.q);
        memcpy(ev->u.sitem.wp.ff, m.ff, sizeof m.ff);
        return 1;
    }
    case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t m;
        mavlink_msg_param_set_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_PARAM_SET;
        memcpy(ev->u.param.id, m.param_id, sizeof ev->u.param.id);
        ev->u.param.index = -1;
        ev->u.param.value = m.param_value;
        return 1;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t m;
        mavlink_msg_param_request_read_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_PARAM_READ;
        memcpy(ev->u.param.id, m.param_id, sizeof ev->u.param.id);
        ev->u.param.index = m.param_index;
        return 1;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST: {
        mavlink_param_request_list_t m;
        mavlink_msg_param_request_list_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_PARAM_LIST;
        return 1;
    }
    case MAVLINK_MSG_ID_SETUP_SIGNING: {
        mavlink_setup_signing_t m;
        mavlink_msg_setup_signing_decode(&rxmsg, &m);
        if (!for_us(m.target_system, m.target_component))
            break;
        ev->kind = EV_SETUP_SIGNING;
        memcpy(ev->u.setup.key, m.secret_key, sizeof ev->u.setup.key);
        ev->u.setup.timestamp = m.initial_timestamp;
        return 1;
    }
    default:
        break;
    }
    link_stats.rx_ignored++;
    return 0;
}

/* Messages that need a signature once a key is provisioned: whatever moves the robot, changes
   its parameters, keys or trajectory, or keeps a run alive (the host heartbeat). */
static uint8_t needs_signature(uint32_t msgid)
{
    return msgid == MAVLINK_MSG_ID_HEARTBEAT || msgid == MAVLINK_MSG_ID_SCOUT_COMMAND ||
           msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_COUNT || msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_ITEM ||
           msgid == MAVLINK_MSG_ID_PARAM_SET || msgid == MAVLINK_MSG_ID_SETUP_SIGNING ||
           msgid == MAVLINK_MSG_ID_SCOUT_STREAM_OPEN || msgid == MAVLINK_MSG_ID_SCOUT_STREAM_ITEM;
}

/* Of those, the ones after which the signing timestamp is saved at once, so that they cannot be
   replayed after a reset (the others are covered by the once-a-minute save). */
static uint8_t save_timestamp_after(uint32_t msgid)
{
    return msgid == MAVLINK_MSG_ID_SCOUT_COMMAND || msgid == MAVLINK_MSG_ID_SCOUT_TRAJ_COUNT ||
           msgid == MAVLINK_MSG_ID_PARAM_SET || msgid == MAVLINK_MSG_ID_SETUP_SIGNING ||
           msgid == MAVLINK_MSG_ID_SCOUT_STREAM_OPEN;
}

/* Bytes after the start byte that a rejected frame can have taken: the rest of the MAVLink 2
   header, the longest payload accepted, the CRC (a signed frame is rejected at its CRC). */
#define RESCAN_MAX (MAVLINK_CORE_HEADER_LEN + MAVLINK_MAX_PAYLOAD_LEN + MAVLINK_NUM_CHECKSUM_BYTES)

enum { STEP_MORE, STEP_BAD, STEP_DONE }; /* what one byte did to the frame under way */

/* One byte into the library's parser. STEP_DONE: a frame ended, *res = LINK_NONE (not for us,
   counted), LINK_EVENT (ev filled) or LINK_VERIFY (held). STEP_BAD: the parser rejected the
   frame (bad CRC or message id, length over MAVLINK_MAX_PAYLOAD_LEN, unknown flags), counted. */
static uint8_t step(uint8_t c, link_event_t *ev, uint8_t *res)
{
    mavlink_status_t r; /* receives the parse-error count of this byte */
    uint8_t st;
    uint8_t f = mavlink_frame_char_buffer(&rxmsg, &link_mav_status, c, NULL, &r);
    if (r.packet_rx_drop_count) {
        link_stats.rx_bad = (uint16_t)(link_stats.rx_bad + r.packet_rx_drop_count);
        return STEP_BAD;
    }
    if (link_mav_status.parse_state == MAVLINK_PARSE_STATE_SIGNATURE_WAIT_BAD_CRC) {
        /* a signed frame with a bad CRC: its 13 signature bytes are scanned like any others */
        link_mav_status.parse_state = MAVLINK_PARSE_STATE_IDLE;
        f = MAVLINK_FRAMING_BAD_CRC;
    }
    if (f == MAVLINK_FRAMING_INCOMPLETE)
        return STEP_MORE;
    if (f != MAVLINK_FRAMING_OK) {
        link_stats.rx_bad++;
        return STEP_BAD;
    }
    *res = LINK_NONE;
    if (!decode(ev))
        return STEP_DONE;
    *res = LINK_EVENT;
    ev->auth = AUTH_OFF;
    st = sign_state();
    if (st == SCOUT_SIGNING_OFF || !needs_signature(rxmsg.msgid))
        return STEP_DONE;
    if (st == SCOUT_SIGNING_BROKEN) { /* no key to check against: refuse (fail closed) */
        ev->auth = AUTH_BAD;
        link_stats.rx_bad_sig++;
        return STEP_DONE;
    }
    if (!(rxmsg.incompat_flags & MAVLINK_IFLAG_SIGNED)) { /* MAVLink 1 frames land here too */
        ev->auth = AUTH_UNSIGNED;
        link_stats.rx_unsigned++;
        return STEP_DONE;
    }
    pending = HELD;
    *res = LINK_VERIFY;
    return STEP_DONE;
}

/* The bytes after the start byte of the frame the parser just rejected, up to the last one
   (c), as they came: from rxmsg, where the parser put them. `was` is the parser's state before
   c. Returns how many. */
static uint8_t taken(uint8_t was, uint8_t c, uint8_t *out)
{
    uint8_t n = 0, i;
    if (was == MAVLINK_PARSE_STATE_GOT_STX) { /* c was the length */
        out[0] = c;
        return 1;
    }
    out[n++] = rxmsg.len;
    if (was == MAVLINK_PARSE_STATE_GOT_LENGTH) { /* c was the incompat flags */
        out[n++] = c;
        return n;
    }
    if (!(link_mav_status.flags & MAVLINK_STATUS_FLAG_IN_MAVLINK1)) {
        out[n++] = rxmsg.incompat_flags;
        out[n++] = rxmsg.compat_flags;
    }
    out[n++] = rxmsg.seq;
    out[n++] = rxmsg.sysid;
    out[n++] = rxmsg.compid;
    out[n++] = (uint8_t)(rxmsg.msgid & 0xFFu);
    if (!(link_mav_status.flags & MAVLINK_STATUS_FLAG_IN_MAVLINK1)) {
        out[n++] = (uint8_t)((rxmsg.msgid >> 8) & 0xFFu);
        out[n++] = (uint8_t)((rxmsg.msgid >> 16) & 0xFFu);
    }
    for (i = 0; i < rxmsg.len; i++)
        out[n++] = (uint8_t)_MAV_PAYLOAD(&rxmsg)[i];
    out[n++] = rxmsg.ck[0];
    out[n++] = c; /* = ck[1]: a frame is rejected at its length, its flags or its CRC */
    return n;
}

/* Resynchronisation: when the parser rejects a frame, the bytes it took after that frame's
   start byte are scanned again for the next start byte (a dropped byte made the frame take the
   next one's start; a hit length byte, several frames), from a copy on the stack: a frame that
   began in the copy starts the copy's scan again after its own start byte, one that began
   before it (in earlier calls) is copied out of rxmsg. Each restart begins later in the copy,
   so the bytes parsed for one received byte are bounded (at most RESCAN_MAX^2 / 6 or so, with
   a start byte and a plausible length every third byte: tens of thousands of cycles); every
   frame found is acted on at once. A signed frame found in the copy is held for its check,
   and the copy's bytes after it are dropped (counted in rx_bad): its check takes the receive
   path for several passes and the copy lives only in this call. */
uint8_t link_rx_byte(uint8_t c, link_act_t act)
{
    uint8_t buf[RESCAN_MAX];
    uint8_t n = 1, i = 0, s = 0, mine = 0, out = LINK_NONE;
    link_event_t ev;
    if (pending) { /* the caller skipped link_verify: the held frame is lost, never taken */
        pending = 0;
        link_stats.rx_ignored++;
    }
    buf[0] = c;
    while (i < n) {
        uint8_t was = link_mav_status.parse_state, res = LINK_NONE, k;
        if (was <= MAVLINK_PARSE_STATE_IDLE) { /* a start byte here begins a frame in buf */
            s = i;
            mine = 1;
        }
        k = step(buf[i], &ev, &res);
        if (k == STEP_MORE) {
            i++;
            continue;
        }
        if (k == STEP_BAD) {
            if (mine) {
                i = (uint8_t)(s + 1u);
            } else { /* began before this call: i == 0, n == 1 */
                n = taken(was, buf[0], buf);
                i = 0;
            }
            mine = 0;
            link_mav_status.parse_state = MAVLINK_PARSE_STATE_IDLE;
            continue;
        }
        i++;
        mine = 0;
        if (res == LINK_EVENT) {
            act(&ev);
            out = LINK_EVENT;
        } else if (res == LINK_VERIFY) {
            if (i < n)
                link_stats.rx_bad++;
            return LINK_VERIFY;
        }
    }
    return out;
}

uint8_t link_pending(void)
{
    return pending;
}

uint8_t link_verify(link_event_t *ev)
{
    uint8_t hdr[SIGN_HEADER_LEN]; /* the header as it was on the wire */
    sign_frame_t f;
    uint32_t c0;
    uint8_t auth;
    if (!pending) {
        ev->kind = 0;
        return LINK_NONE;
    }
    if (pending == CHECKED) { /* the verdict, handed out in a pass of its own */
        pending = 0;
        decode(ev); /* it was for us when held */
        ev->auth = verdict;
        if (verdict == AUTH_BAD)
            link_stats.rx_bad_sig++;
        else if (verdict == AUTH_REPLAY)
            link_stats.rx_replay++;
        return LINK_EVENT;
    }
    hdr[0] = rxmsg.magic;
    hdr[1] = rxmsg.len;
    hdr[2] = rxmsg.incompat_flags;
    hdr[3] = rxmsg.compat_flags;
    hdr[4] = rxmsg.seq;
    hdr[5] = rxmsg.sysid;
    hdr[6] = rxmsg.compid;
    hdr[7] = (uint8_t)(rxmsg.msgid & 0xFFu);
    hdr[8] = (uint8_t)((rxmsg.msgid >> 8) & 0xFFu);
    hdr[9] = (uint8_t)((rxmsg.msgid >> 16) & 0xFFu);
    f.header = hdr;
    f.payload = (const uint8_t *)_MAV_PAYLOAD(&rxmsg);
    f.ck = rxmsg.ck;
    f.sig = rxmsg.signature;
    f.len = rxmsg.len;
    f.sysid = rxmsg.sysid;
    f.compid = rxmsg.compid;
    f.urgent = save_timestamp_after(rxmsg.msgid);
    hal_marker_sig(1);
    c0 = hal_cycles();
    if (pending == HELD) {
        link_stats.sig_cycles = 0;
        pending = CHECKING;
        auth = sign_check_begin(&f);
        if (auth == AUTH_PENDING)
            auth = sign_check_step(&f);
    } else {
        auth = sign_check_step(&f);
    }
    link_stats.sig_cycles += hal_cycles() - c0;
    hal_marker_sig(0);
    if (auth != AUTH_PENDING) {
        pending = CHECKED;
        verdict = auth;
    }
    return LINK_NONE;
}
