/* MAVLink adaptor: frames in -> plain events, values -> frames out (the only MAVLink user). */
#ifndef SCOUT_CORE_LINK_H
#define SCOUT_CORE_LINK_H

#include <stdint.h> /* fixed-width integers */
#include "scout.h"  /* SCOUT_CH */
#include "traj.h"   /* waypoint_t */
#include "sign.h"   /* AUTH_*, SIGN_KEY_LEN */

enum {
    EV_HEARTBEAT = 1, /* from another system (the host) */
    EV_COMMAND,
    EV_TRAJ_COUNT,
    EV_TRAJ_ITEM,
    EV_PARAM_SET,
    EV_PARAM_READ,
    EV_PARAM_LIST,
    EV_SETUP_SIGNING,
    EV_STREAM_OPEN, /* u.count: id, ff_scale */
    EV_STREAM_ITEM
};

/* link_rx_byte results. */
enum {
    LINK_NONE = 0,  /* nothing complete (or a frame dropped and counted) */
    LINK_EVENT = 1, /* frames acted on (link_rx_byte), ev filled (link_verify): its auth says
                       whether it may act */
    LINK_VERIFY = 2 /* a signed frame awaits its signature check: call link_verify before the
                       next byte (the frame is held in the one receive buffer) */
};

typedef struct {
    uint8_t kind;
    uint8_t auth;          /* AUTH_*: AUTH_OFF / AUTH_OK may act, the others are refused */
    uint8_t sysid, compid; /* sender */
    union {
        struct { uint8_t command; uint16_t nonce, traj_id; } cmd;
        struct { uint16_t id, count; float ff_scale; } count;
        struct { uint16_t id, seq; waypoint_t wp; } item;
        struct { uint16_t id, seq; uint32_t t_ms; waypoint_t wp; uint8_t flags; } sitem;
        struct { char id[16]; int16_t index; float value; } param;
        struct { uint8_t key[SIGN_KEY_LEN]; uint64_t timestamp; } setup;
    } u;
} link_event_t;

typedef struct {
    uint16_t rx_bad;      /* bad CRC, unknown id, parser errors */
    uint16_t rx_ignored;  /* valid but not for us or not handled */
    uint16_t tx_dropped;  /* frames that did not fit the transmit buffer */
    uint16_t rx_unsigned; /* protected frames without a signature while a key is provisioned */
    uint16_t rx_bad_sig;  /* protected frames whose signature does not match */
    uint16_t rx_replay;   /* signed frames with a stale timestamp */
    uint32_t sig_cycles;  /* cost of the last signature check (its steps added up) */
} link_stats_t;

extern link_stats_t link_stats;

void link_init(uint8_t sysid);
void link_set_sysid(uint8_t sysid);
typedef void (*link_act_t)(const link_event_t *ev);
/* One received byte: act(ev) for each frame for us it completes (usually none or one; after a
   damaged frame, the bytes it took are scanned again and can hold several), then LINK_EVENT if
   act was called, LINK_VERIFY if a frame must first have its signature checked (link_verify),
   else LINK_NONE. With a key provisioned, HEARTBEAT, SCOUT_COMMAND, SCOUT_TRAJ_COUNT / ITEM,
   SCOUT_STREAM_OPEN / ITEM, PARAM_SET and SETUP_SIGNING need a valid signature; unsigned ones
   are acted on at once with auth set. */
uint8_t link_rx_byte(uint8_t c, link_act_t act);
/* One step of the held frame's signature check (at most half a SHA-256 compression, ~26k
   cycles; marker PA2 high meanwhile): LINK_NONE while the check goes on (4 steps for our
   messages); the call after the last step returns LINK_EVENT with ev filled (the frame is
   then acted on in a pass of its own, not after a step). */
uint8_t link_verify(link_event_t *ev);
uint8_t link_pending(void); /* a frame awaits link_verify */

/* Bytes on the wire of an unsigned MAVLink 2 frame with payload_len bytes. */
#define LINK_FRAME_LEN(payload_len) ((uint16_t)(12u + (payload_len)))
#define LINK_TELEMETRY_FRAME LINK_FRAME_LEN(94u)
#define LINK_PARAM_VALUE_FRAME LINK_FRAME_LEN(25u)
#define LINK_STREAM_ACK_FRAME LINK_FRAME_LEN(12u)

/* Telemetry contents (SCOUT_TELEMETRY). */
typedef struct {
    uint32_t time_boot_ms, traj_time_ms, cycles;
    uint16_t flags;
    uint8_t state, wp_index;
    int16_t q[SCOUT_CH], qd[SCOUT_CH], q_des[SCOUT_CH], u[SCOUT_CH];
    uint16_t pulse[SCOUT_CH], pulse_target[SCOUT_CH];
    uint8_t speed[SCOUT_CH];
} link_telemetry_t;

typedef struct {
    uint32_t time_boot_ms, cycles_max, updates;
    uint16_t flags, traj_id, traj_count, period_ms, overruns, rx_overflow, link_losses,
        stack_free, ram_static;
    uint8_t state, reset_cause, param_status;
    char law[8]; /* control law name, NUL-padded */
} link_status_t;

/* Senders: each drops the whole frame (counted) when the transmit buffer lacks room. */
void link_send_heartbeat(uint8_t state, uint8_t attached, uint8_t critical);
void link_send_status(const link_status_t *s);
void link_send_telemetry(const link_telemetry_t *t);
void link_send_traj_request(uint8_t to_sys, uint8_t to_comp, uint16_t id, uint16_t seq);
void link_send_traj_ack(uint8_t to_sys, uint8_t to_comp, uint16_t id, uint8_t result,
                        uint16_t seq, uint8_t joint, uint16_t crc);
void link_send_stream_ack(uint8_t to_sys, uint8_t to_comp, uint16_t id, uint8_t result, uint16_t seq,
                          uint8_t free_slots, uint8_t depth, uint16_t underruns, uint8_t joint);
void link_send_command_ack(uint8_t to_sys, uint8_t to_comp, uint8_t command, uint16_t nonce,
                           uint8_t result, uint8_t state);
void link_send_param_value(const char *id, float value, uint16_t count, uint16_t index);
/* STATUSTEXT; text is a CORE_FLASH string of at most 50 chars (string literals would take RAM
   on the AVR). */
void link_send_text(uint8_t severity, const char *text);

#endif
