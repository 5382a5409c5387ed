/* The app units' shared state and helpers; the rest of the firmware sees only app.h. */
/* Units: app.c, app_commands.c, app_rx.c, app_traj.c, app_telemetry.c. */
#ifndef SCOUT_CORE_APP_INTERNAL_H
#define SCOUT_CORE_APP_INTERNAL_H

#include <stdint.h>   /* fixed-width integers */
#include "app.h"      /* SCOUT_STATE_* */
#include "control.h"  /* control_cfg_t, control_state_t */
#include "upload.h"   /* upload_t, upload_out_t */
#include "stream.h"   /* stream_t, STREAM_* */
#include "params.h"   /* P_COUNT */
#include "link.h"     /* link_event_t */

/* SCOUT_CMD, SCOUT_CMD_RESULT, SCOUT_FLAGS: scout_contract.h (generated from the dialect). */

#define TELEM_RESERVE 48u /* transmit room kept free of telemetry for requests and acks */
/* Received bytes are taken (a bounded share per pass, one frame acted on: at most ~2 ms, e.g.
   a PARAM_SET) only when the next control update is due RX_SLACK_MS or more from now; the
   UART ring keeps them meanwhile (at 5 ms, 2 ms closed per period: 23 B at 115200 baud). */
#define RX_SLACK_MS 3

/* All of the app's state, in one struct so that app_init_early clears it at once; defined in
   app.c. Its size is static RAM (budget 4096 B): nothing is added here lightly. */
typedef struct {
    float pv[P_COUNT];      /* parameter values */
    control_cfg_t cfg;      /* derived from pv */
    control_state_t ctl;
    traj_t bank[2];         /* loaded trajectory and upload staging */
    upload_t up;
    stream_t st;            /* the loaded trajectory as a queue (STREAM_OPEN) */
    uint8_t active, loaded; /* bank of the loaded trajectory; whether one is */
    uint8_t state, reset_cause, param_status;
    uint8_t hold_by_link, warm, adc_stale, saving, sign_saving, reboot;
    uint8_t host_seen, up_sys, up_comp;
    uint8_t param_stream;   /* next parameter of a PARAM_REQUEST_LIST, P_COUNT = none */
    uint8_t cmd_cached, last_cmd, last_result;
    uint16_t last_nonce, overruns, link_losses, adc_count;
    uint16_t verify_since;  /* when the frame awaiting its signature check arrived (ms, low bits) */
    uint32_t last_host_hb, next_due, t0, hold_at, reboot_at;
    uint32_t update_ms, traj_ms, last_telem, next_hb;
    uint32_t cycles_last, cycles_max, updates;
} app_t;

extern app_t app;

/* Inline: the control update asks both on every period, and a call across units would cost
   it cycles (the other units are not on that path). */
static inline uint8_t app_running(void)
{
    return app.state == SCOUT_STATE_RUNNING || app.state == SCOUT_STATE_DONE;
}

static inline uint8_t app_streaming(void)
{
    return app.loaded && (app.st.flags & STREAM_OPEN);
}

/* app.c: state and servos */
uint8_t app_link_alive(uint32_t now); /* the host's heartbeat within HB_TIMEOUT_MS */
void app_freeze_all(void);            /* every servo holds its pulse */
void app_attach_measured(void);       /* every servo attached at the measured angle */
void app_apply_params(void);          /* the whole configuration from app.pv */

/* app_commands.c */
void app_on_command(const link_event_t *ev, uint32_t now); /* SCOUT_COMMAND, answered */

/* app_traj.c: the trajectory's upload and stream dialogues */
void app_send_upload(const upload_out_t *out);
void app_on_count(const link_event_t *ev, uint32_t now);
void app_on_item(const link_event_t *ev, uint32_t now);
void app_on_stream_open(const link_event_t *ev);
void app_on_stream_item(const link_event_t *ev);
void app_stream_poll(uint32_t now);

/* app_rx.c: received frames */
void app_send_param(uint8_t idx); /* PARAM_VALUE of parameter idx, the value in force */
uint8_t app_verify_step(void);    /* a step of the held frame's signature check; 1: not done */

/* app_telemetry.c */
void app_send_telemetry(void);
void app_send_status(uint32_t now);

#endif
