/* MAVLink 2 signing, receiving side: the key, replay protection, and their EEPROM records. */
#ifndef SCOUT_CORE_SIGN_H
#define SCOUT_CORE_SIGN_H

#include <stdint.h> /* fixed-width integers */

/* SCOUT_SIGNING values (SCOUT_STATUS.signing). */
enum { SIGN_OFF = 0, SIGN_ON = 1, SIGN_BROKEN = 2 };

/* Verdict on one frame (link_event_t.auth). */
enum {
    AUTH_OFF = 0,      /* no key provisioned, or a message that needs no signature: taken */
    AUTH_OK = 1,       /* valid signature, fresh timestamp: taken */
    AUTH_UNSIGNED = 2, /* a key is provisioned and the frame carries no signature: refused */
    AUTH_BAD = 3,      /* signature does not match the key (or the key record is unreadable) */
    AUTH_REPLAY = 4,   /* timestamp not newer than the stream's last, or older than allowed */
    AUTH_PENDING = 5   /* sign_check_begin / _step: no verdict yet, call sign_check_step again */
};

#define SIGN_KEY_LEN 32u
#define SIGN_BLOCK_LEN 13u             /* link id, 48-bit timestamp, 48-bit signature */
#define SIGN_HEADER_LEN 10u            /* magic .. msgid of a MAVLink 2 frame */
#define SIGN_NEW_STREAM_WINDOW 6000000u /* 60 s in 10 us units: the spec's limit for new streams */
#define SIGN_SAVE_MS 60000u            /* the timestamp is saved at least once a minute */
#define SIGN_STREAMS 2u                /* (sysid, compid, link id) tuples remembered */

/* EEPROM: two key slots and two timestamp slots, each 'S' 'K' / 'T', CRC-16/MCRF4XX LE last. */
#define SIGN_KEY_ADDR0 0x200u /* 'S' 'K' version generation key[32] crc16 (38 B) */
#define SIGN_KEY_ADDR1 0x230u
#define SIGN_KEY_RECORD_LEN 38u
#define SIGN_TS_ADDR0 0x260u  /* 'T' timestamp[6] crc16 (9 B) */
#define SIGN_TS_ADDR1 0x270u
#define SIGN_TS_RECORD_LEN 9u
#define SIGN_LAYOUT_VERSION 1u

void sign_init(void); /* at boot: key and timestamp from EEPROM */
uint8_t sign_state(void);
uint64_t sign_timestamp(void); /* highest accepted timestamp (10 us units since 2015) */

/* Check one signed frame: header (SIGN_HEADER_LEN bytes as on the wire), payload (len bytes as
   on the wire), ck (CRC, 2 bytes), sig (SIGN_BLOCK_LEN bytes). On AUTH_OK the stream's timestamp
   advances; urgent = 1 asks for the timestamp to be saved now (commands that act). */
uint8_t sign_check(const uint8_t *header, const uint8_t *payload, uint8_t len, const uint8_t *ck,
                   const uint8_t *sig, uint8_t sysid, uint8_t compid, uint8_t urgent);
/* The same check spread over loop passes, so that it never delays a control update:
   sign_check_begin applies the timestamp rules and starts the hash (no compression); on
   AUTH_PENDING, sign_check_step does at most one SHA-256 compression per call (~29k cycles)
   until it returns the verdict (2 or 3 calls for our messages). payload, ck and sig must stay
   in place until then (link.c holds the frame); the header is taken at once. One check at a
   time: a new begin abandons the one in progress. */
uint8_t sign_check_begin(const uint8_t *header, const uint8_t *payload, uint8_t len,
                         const uint8_t *ck, const uint8_t *sig, uint8_t sysid, uint8_t compid,
                         uint8_t urgent);
uint8_t sign_check_step(void);

/* SETUP_SIGNING: a new key (all zero = signing off) and the host's first timestamp (frames
   from initial_timestamp on are newer than the saved one). Takes effect at once; the records
   are written by sign_poll. */
void sign_setup(const uint8_t key[SIGN_KEY_LEN], uint64_t initial_timestamp);

/* Non-blocking EEPROM writes, one byte per call at most: the key record after sign_setup, the
   timestamp when asked (urgent) or once a minute while it moves. Returns 1 while a record is
   being written or one is asked for (0: a reset now loses nothing that was asked to be saved). */
uint8_t sign_poll(uint32_t now_ms);

#endif
