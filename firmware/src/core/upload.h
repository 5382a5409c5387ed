/* Trajectory upload, receiving side: count / request item / item / ack, mission-protocol style. */
#ifndef SCOUT_CORE_UPLOAD_H
#define SCOUT_CORE_UPLOAD_H

#include <stdint.h> /* fixed-width integers */
#include "traj.h"   /* traj_t, waypoint_t, traj_limits_t */

#define UPLOAD_RETRY_MS 250u  /* re-request an item after this long without it */
#define UPLOAD_MAX_RETRIES 12u /* then give up with SCOUT_TRAJ_ERR_TIMEOUT (~3.25 s without
                                  progress; the host resends faster, upload.py) */

/* Results are SCOUT_TRAJ_RESULT values (scout_contract.h); SCOUT_TRAJ_ERR_AUTH is answered by
   the app, not this module. */

enum { UP_SEND_REQUEST = 1, UP_SEND_ACK = 2 };

typedef struct {
    uint8_t kind;   /* UP_SEND_REQUEST or UP_SEND_ACK */
    uint8_t result; /* ACK: SCOUT_TRAJ_RESULT */
    uint8_t joint;  /* ACK: offending channel or 255 */
    uint16_t id, seq, crc;
} upload_msg_t;

/* What an event asks the link to send, in order (at most two messages). */
typedef struct {
    uint8_t n;
    upload_msg_t m[2];
} upload_out_t;

typedef struct {
    uint8_t active;
    uint16_t id, count, next;
    uint8_t retries;
    uint32_t last_ms;     /* when the current request was sent */
    uint16_t ignored;     /* items with an unexpected seq (duplicates, reordering) */
    uint8_t asked_again;  /* the next item was asked for again since the last one was stored */
    uint8_t have_done;    /* the last finished upload, to answer retried items */
    upload_msg_t done;
} upload_t;

void upload_init(upload_t *u);
uint8_t upload_active(const upload_t *u);

/* SCOUT_TRAJ_COUNT. busy: the firmware is RUNNING (uploads refused). */
void upload_on_count(upload_t *u, traj_t *stage, uint16_t id, uint16_t count, float ff_scale,
                     uint8_t busy, uint32_t now, upload_out_t *out);

/* SCOUT_TRAJ_ITEM. Returns 1 when stage now holds the complete, valid trajectory: the caller
   makes it the loaded one. */
uint8_t upload_on_item(upload_t *u, traj_t *stage, const traj_limits_t *lim, uint16_t id,
                       uint16_t seq, const waypoint_t *w, uint32_t now, upload_out_t *out);

/* Timeouts: re-request, or give up. */
void upload_poll(upload_t *u, uint32_t now, upload_out_t *out);

#endif
