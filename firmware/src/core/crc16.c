/* CRC-16/MCRF4XX (0x1021 reflected, init 0xFFFF, no final xor): MAVLink's crc_accumulate. */
#include "crc16.h" /* declarations */

uint16_t crc16_byte(uint16_t crc, uint8_t b)
{
    uint8_t t = (uint8_t)(b ^ (uint8_t)(crc & 0xFFu));
    t ^= (uint8_t)(t << 4);
    return (uint16_t)((crc >> 8) ^ ((uint16_t)t << 8) ^ ((uint16_t)t << 3) ^ ((uint16_t)t >> 4));
}

uint16_t crc16_buf(uint16_t crc, const void *buf, uint16_t n)
{
    const uint8_t *p = (const uint8_t *)buf;
    while (n--)
        crc = crc16_byte(crc, *p++);
    return crc;
}
