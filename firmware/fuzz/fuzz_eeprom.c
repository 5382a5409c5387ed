/* EEPROM records for the link fuzzer's configurations: parameters, signing key, timestamp. */
#include <string.h>         /* memcpy */
#include "core/params.h"    /* params_defaults, params_save_*: a valid EEPROM record */
#include "core/sign.h"      /* SIGN_KEY_ADDR0, record layout */
#include "core/crc16.h"     /* crc16_*: CRCs of records */
#include "fuzz_link.h"      /* stub_eeprom, stub_reset, FUZZ_KEY */

static uint8_t param_record[PARAM_RECORD_LEN];

/* The EEPROM parameter record the firmware itself writes for its defaults (computed once). */
void fuzz_make_param_record(void)
{
    float v[P_COUNT];
    stub_reset();
    params_defaults(v);
    v[P_TELEM_HZ] = 50.0f; /* not the default, so that loading it changes something */
    v[P_PERIOD_MS] = 20.0f;
    params_save_begin(v);
    while (params_save_poll(v))
        ;
    memcpy(param_record, &stub_eeprom[PARAM_EEPROM_BASE], sizeof param_record);
}

/* The record fuzz_make_param_record computed, as if the firmware had saved it. */
void fuzz_put_param_record(void)
{
    memcpy(&stub_eeprom[PARAM_EEPROM_BASE], param_record, sizeof param_record);
}

void fuzz_put_ts_record(uint64_t ts)
{
    uint8_t r[SIGN_TS_RECORD_LEN], i;
    uint16_t crc;
    r[0] = 'T';
    for (i = 0; i < 6; i++)
        r[1 + i] = (uint8_t)(ts >> (8u * i));
    crc = crc16_buf(CRC16_INIT, r, SIGN_TS_RECORD_LEN - 2u);
    r[SIGN_TS_RECORD_LEN - 2u] = (uint8_t)crc;
    r[SIGN_TS_RECORD_LEN - 1u] = (uint8_t)(crc >> 8);
    memcpy(&stub_eeprom[SIGN_TS_ADDR1], r, sizeof r);
}

void fuzz_put_key_record(void)
{
    uint8_t r[SIGN_KEY_RECORD_LEN];
    uint16_t crc;
    r[0] = 'S';
    r[1] = 'K';
    r[2] = SIGN_LAYOUT_VERSION;
    r[3] = 1;
    memcpy(&r[4], FUZZ_KEY, sizeof FUZZ_KEY);
    crc = crc16_buf(CRC16_INIT, r, SIGN_KEY_RECORD_LEN - 2u);
    r[SIGN_KEY_RECORD_LEN - 2u] = (uint8_t)crc;
    r[SIGN_KEY_RECORD_LEN - 1u] = (uint8_t)(crc >> 8);
    memcpy(&stub_eeprom[SIGN_KEY_ADDR0], r, sizeof r);
}
