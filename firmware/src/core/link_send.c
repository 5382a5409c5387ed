/* MAVLink adaptor, transmit side: values -> frames (link.c: frames in). */
#include <string.h>   /* memset */
#include "link.h"     /* declarations */
#include "hal.h"      /* hal_uart_write, hal_uart_tx_space, hal_flash_read */
#include "sign.h"     /* sign_state, sign_timestamp (in SCOUT_STATUS) */
#include "link_mav.h" /* the library, configured */

static uint8_t tx_drop; /* the frame being sent did not fit: its bytes go nowhere */

void link_tx_start(uint16_t len)
{
    tx_drop = hal_uart_tx_space() < len;
    if (tx_drop)
        link_stats.tx_dropped++;
}

void link_tx_bytes(const uint8_t *buf, uint16_t len)
{
    if (!tx_drop)
        hal_uart_write(buf, len);
}

void link_tx_end(void)
{
    tx_drop = 0;
}

void link_send_heartbeat(uint8_t state, uint8_t attached, uint8_t critical)
{
    uint8_t base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (attached ? MAV_MODE_FLAG_SAFETY_ARMED : 0);
    uint8_t st = state == SCOUT_STATE_BOOT      ? MAV_STATE_BOOT
                 : critical                     ? MAV_STATE_CRITICAL
                 : state == SCOUT_STATE_RUNNING ? MAV_STATE_ACTIVE
                                                : MAV_STATE_STANDBY;
    mavlink_msg_heartbeat_send(MAVLINK_COMM_0, MAV_TYPE_GENERIC, MAV_AUTOPILOT_GENERIC, base, state,
                               st);
}

void link_send_status(const link_status_t *s)
{
    mavlink_msg_scout_status_send(MAVLINK_COMM_0, s->time_boot_ms, s->state, s->flags,
                                  s->reset_cause, s->param_status, s->traj_id, s->traj_count,
                                  TRAJ_CAPACITY, s->period_ms, s->cycles_max, s->updates,
                                  s->overruns, link_stats.rx_bad, link_stats.rx_ignored,
                                  s->rx_overflow, link_stats.tx_dropped, s->link_losses,
                                  s->stack_free, s->ram_static, s->law, sign_state(),
                                  link_stats.rx_unsigned, link_stats.rx_bad_sig,
                                  link_stats.rx_replay, link_stats.sig_cycles, sign_timestamp());
}

void link_send_telemetry(const link_telemetry_t *t)
{
    mavlink_msg_scout_telemetry_send(MAVLINK_COMM_0, t->time_boot_ms, t->traj_time_ms, t->cycles,
                                     t->flags, t->state, t->wp_index, t->q, t->qd, t->q_des, t->u,
                                     t->pulse, t->pulse_target, t->speed);
}

void link_send_traj_request(uint8_t to_sys, uint8_t to_comp, uint16_t id, uint16_t seq)
{
    mavlink_msg_scout_traj_request_send(MAVLINK_COMM_0, to_sys, to_comp, id, seq);
}

void link_send_traj_ack(uint8_t to_sys, uint8_t to_comp, uint16_t id, uint8_t result,
                        uint16_t seq, uint8_t joint, uint16_t crc)
{
    mavlink_msg_scout_traj_ack_send(MAVLINK_COMM_0, to_sys, to_comp, id, result, seq, joint, crc);
}

void link_send_stream_ack(uint8_t to_sys, uint8_t to_comp, uint16_t id, uint8_t result, uint16_t seq,
                          uint8_t free_slots, uint8_t depth, uint16_t underruns, uint8_t joint)
{
    mavlink_msg_scout_stream_ack_send(MAVLINK_COMM_0, to_sys, to_comp, id, result, seq, free_slots,
                                      depth, underruns, joint);
}

void link_send_command_ack(uint8_t to_sys, uint8_t to_comp, uint8_t command, uint16_t nonce,
                           uint8_t result, uint8_t state)
{
    mavlink_msg_scout_command_ack_send(MAVLINK_COMM_0, to_sys, to_comp, command, nonce, result,
                                       state);
}

void link_send_param_value(const char *id, float value, uint16_t count, uint16_t index)
{
    mavlink_msg_param_value_send(MAVLINK_COMM_0, id, value, MAV_PARAM_TYPE_REAL32, count, index);
}

void link_send_text(uint8_t severity, const char *text)
{
    char buf[50];
    uint8_t n;
    memset(buf, 0, sizeof buf);
    for (n = 0; n < sizeof buf; n++) {
        hal_flash_read(&buf[n], &text[n], 1);
        if (!buf[n])
            break;
    }
    mavlink_msg_statustext_send(MAVLINK_COMM_0, severity, buf, 0, 0);
}
