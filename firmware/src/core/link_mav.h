/* The MAVLink library as link.c (receive) and link_send.c (transmit) use it; theirs alone. */
/* One channel, one receive buffer sized for the largest message we accept (SETUP_SIGNING, 42 B;
   longer frames are dropped and counted), helpers static inline so that unused ones cost
   nothing. Frames we send are unsigned (stock tools read them); received signatures are checked
   by sign.c (the library's checker keeps its SHA-256 tables in RAM), so the library's own
   signing code is compiled out. */
#ifndef SCOUT_CORE_LINK_MAV_H
#define SCOUT_CORE_LINK_MAV_H

#include <stdint.h> /* fixed-width integers */

#define MAVLINK_COMM_NUM_BUFFERS 1
#define MAVLINK_MAX_PAYLOAD_LEN 42
#define MAVLINK_HELPER static inline
#define MAVLINK_USE_CONVENIENCE_FUNCTIONS
#define MAVLINK_NO_SIGN_PACKET
#define MAVLINK_NO_SIGNATURE_CHECK
#define MAVLINK_GET_CHANNEL_STATUS   /* ours below: one status shared by receive and transmit */
#define MAVLINK_GET_MSG_ENTRY        /* ours below: the CRC table lives in flash */
#define MAVLINK_START_UART_SEND(chan, len) link_tx_start(len)
#define MAVLINK_SEND_UART_BYTES(chan, buf, len) link_tx_bytes(buf, len)
#define MAVLINK_END_UART_SEND(chan, len) link_tx_end()

#include "mavlink_types.h" /* mavlink_status_t, mavlink_message_t, mavlink_msg_entry_t */

extern mavlink_system_t mavlink_system; /* sysid (param), compid 1 (autopilot) */
extern mavlink_status_t link_mav_status;

const mavlink_msg_entry_t *link_msg_entry(uint32_t msgid); /* link.c: from the flash table */
void link_tx_start(uint16_t len);                           /* link_send.c */
void link_tx_bytes(const uint8_t *buf, uint16_t len);
void link_tx_end(void);

static inline mavlink_status_t *mavlink_get_channel_status(uint8_t chan)
{
    (void)chan;
    return &link_mav_status;
}

static inline const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid)
{
    return link_msg_entry(msgid);
}

#include "scout/mavlink.h" /* generated dialect (scout.xml + common + standard + minimal) */

#endif
