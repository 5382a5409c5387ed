/* The link fuzzer's units' shared declarations: the stub hardware and what each unit offers. */
/* Units: fuzz_link.c (the libFuzzer entry: input decoding, the main loop), fuzz_frames.c (frames
   sent to the firmware), fuzz_eeprom.c (EEPROM records), fuzz_checks.c (what the output must
   satisfy). */
#ifndef SCOUT_FUZZ_LINK_H
#define SCOUT_FUZZ_LINK_H

#include <stdint.h>         /* fixed-width integers */
#include <stdio.h>          /* FILE */
#include "core/scout.h"     /* SCOUT_CH */
#include "scout/mavlink.h"  /* mavlink_message_t */

/* host_hal.c (tests/firmware): the stub hardware */
extern uint32_t stub_ms;
extern uint8_t stub_tx[];
extern uint32_t stub_tx_len;
extern uint16_t stub_tx_space;
extern uint16_t stub_adc_sum[SCOUT_CH];
extern uint16_t stub_adc_count;
extern uint8_t stub_adc_full;
extern uint16_t stub_servo_cur[SCOUT_CH], stub_servo_target[SCOUT_CH];
extern uint8_t stub_servo_want;
extern uint16_t stub_resume_ticks[SCOUT_CH];
extern uint8_t stub_resume_mask;
extern uint8_t stub_eeprom[4096];
extern uint8_t stub_eeprom_busy_polls;
extern uint8_t stub_eeprom_fail_writes;
extern uint32_t stub_cycles_per_call;
void stub_reset(void);
void stub_servo_frame(void);

#define FUZZ_T0 400000000000ull /* first signing timestamp (as the seeds use) */
extern const uint8_t FUZZ_KEY[32]; /* the key provisioned in EEPROM and signing with */

/* fuzz_frames.c: frames sent to the firmware */
void fuzz_frames_reset(uint8_t auto_signed_); /* per input: sequence, timestamps, the auto host */
/* A frame with a correct CRC (and signature when asked) around a payload from the input. */
void fuzz_build_frame(uint8_t flags, uint8_t sel, const uint8_t *payload, uint8_t len);
void fuzz_answer_request(const mavlink_message_t *m); /* the automatic host's item */
void fuzz_sign48(const uint8_t *key, const uint8_t *frame, uint16_t n, const uint8_t *link_ts,
                 uint8_t out[6]);

/* fuzz_eeprom.c: EEPROM records as the firmware writes them */
void fuzz_make_param_record(void); /* once, before the first input (it uses the stubs) */
void fuzz_put_param_record(void);
void fuzz_put_ts_record(uint64_t ts);
void fuzz_put_key_record(void);

/* fuzz_checks.c: the output's checks and the signing oracle (a failure aborts) */
extern FILE *fuzz_trace; /* FUZZ_LINK_TRACE: every byte the firmware sent, or NULL */
void fuzz_checks_reset(uint8_t keyed_, uint8_t broken_, uint8_t auto_items_); /* per input */
void fuzz_fail(const char *what);
void fuzz_watch_delivered(uint8_t b);  /* each byte handed to the firmware */
void fuzz_check_output(void);          /* what the firmware sent this millisecond */
void fuzz_check_state(void);

/* fuzz_link.c */
void fuzz_put_wire(const uint8_t *p, uint32_t n); /* bytes onto the wire, after those queued */

#endif
