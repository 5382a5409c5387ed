/* MAVLink adaptor: frames in -> plain events, values -> frames out (the only MAVLink user). */
#ifndef SCOUT_CORE_LINK_H
#define SCOUT_CORE_LINK_H

#include <stdint.h> /* fixed-width integers */
#include "scout.h"  /* SCOUT_CH */
#include "traj.h"   /* waypoint_t */

enum {
    EV_HEARTBEAT = 1, /* from another system (the host) */
    EV_COMMAND,
    EV_TRAJ_COUNT,
    EV_TRAJ_ITEM,
    EV_PARAM_SET,
    EV_PARAM_READ,
    EV_PARAM_LIST
};

typedef struct {
    uint8_t kind;
    uint8_t sysid, compid; /* sender */
    union {
        struct { uint8_t command; uint16_t nonce, traj_id; } cmd;
        struct { uint16_t id, count; float ff_scale; } count;
        struct { uint16_t id, seq; waypoint_t wp; } item;
        struct { char id[16]; int16_t index; float value; } param;
    } u;
} link_event_t;

typedef struct {
    uint16_t rx_bad;      /* bad CRC, unknown id, parser errors */
    uint16_t rx_ignored;  /* valid but not for us or not handled */
    uint16_t tx_dropped;  /* frames that did not fit the transmit buffer */
} link_stats_t;

extern link_stats_t link_stats;

void link_init(uint8_t sysid);
void link_set_sysid(uint8_t sysid);
/* One received byte; returns 1 and fills ev when it completes a frame for us. */
uint8_t link_rx_byte(uint8_t c, link_event_t *ev);

/* Bytes on the wire of an unsigned MAVLink 2 frame with payload_len bytes. */
#define LINK_FRAME_LEN(payload_len) ((uint16_t)(12u + (payload_len)))
#define LINK_TELEMETRY_FRAME LINK_FRAME_LEN(94u)
#define LINK_PARAM_VALUE_FRAME LINK_FRAME_LEN(25u)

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
void link_send_command_ack(uint8_t to_sys, uint8_t to_comp, uint8_t command, uint16_t nonce,
                           uint8_t result, uint8_t state);
void link_send_param_value(const char *id, float value, uint16_t count, uint16_t index);
void link_send_text(uint8_t severity, const char *text); /* STATUSTEXT, text <= 50 chars */

#endif
