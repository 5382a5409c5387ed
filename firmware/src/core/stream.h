/* Streaming: the trajectory store as a bounded queue that the host keeps filled while it runs. */
#ifndef SCOUT_CORE_STREAM_H
#define SCOUT_CORE_STREAM_H

#include <stdint.h> /* fixed-width integers */
#include "traj.h"   /* traj_t, waypoint_t, traj_limits_t */

/* The queue is the loaded trajectory's own store (traj_t.wp, TRAJ_CAPACITY points): the points
   before the current segment are shifted out (stream_compact) and the times kept relative to
   the first one left (base), so that traj.c interpolates it as any trajectory, in uint16 ms.
   Results are SCOUT_STREAM_RESULT values (scout_contract.h). */

#define STREAM_OPEN 1u    /* the loaded trajectory is a stream */
#define STREAM_STARTED 2u /* START took it: a second START would replay a consumed queue */
#define STREAM_END 4u     /* the point flagged last is queued: no dry spell, DONE at the end */
#define STREAM_DRY 8u     /* the clock stands at the last point (underrun) */
#define STREAM_NOTIFY 16u /* tell the host (consumed points, a dry spell): an ACK is due */

typedef struct {
    uint32_t base;      /* stream time of wp[0] [ms] */
    uint16_t next;      /* seq expected next (wraps) */
    uint16_t underruns; /* dry spells of this stream */
    uint8_t flags;
} stream_t;

/* What SCOUT_STREAM_ACK reports. */
typedef struct {
    uint8_t result, joint, free, depth;
    uint16_t seq, underruns;
} stream_ack_t;

/* SCOUT_STREAM_OPEN into the store t (the caller makes it the loaded trajectory when it returns
   SCOUT_STREAM_ACCEPTED with *fresh set; a repeated OPEN leaves the queue as it is). */
uint8_t stream_open(stream_t *s, traj_t *t, uint16_t id, float ff_scale, uint8_t *fresh);

/* SCOUT_STREAM_ITEM: t_abs is the point's stream time [ms]; *w its targets (t_ms unused). seg is
   the control cursor (the current segment's first point), moved when the queue is compacted. */
void stream_item(stream_t *s, traj_t *t, const traj_limits_t *lim, uint8_t *seg, uint16_t id,
                 uint16_t seq, uint32_t t_abs, const waypoint_t *w, uint8_t last, stream_ack_t *ack);

/* The queue's state as an ACK reports it (result ACCEPTED). */
void stream_report(const stream_t *s, const traj_t *t, uint8_t seg, stream_ack_t *ack);

/* Shift the points before seg out of the store (seg becomes 0); returns how many. */
uint8_t stream_compact(stream_t *s, traj_t *t, uint8_t *seg);

/* The control update's time in the store's frame (ms from wp[0]), from the stream time now - *t0:
   past the last point of a stream not ended, the clock stops there (*t0 moves on, the point is
   held at rest) and a dry spell is counted. *abs gets the stream time. */
uint32_t stream_clock(stream_t *s, const traj_t *t, uint32_t now, uint32_t *t0, uint32_t *abs);

/* The run is over: the stream's last point (flagged) reached. */
uint8_t stream_done(const stream_t *s, const traj_t *t, uint32_t rel_ms);

#endif
