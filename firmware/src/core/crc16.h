/* CRC-16/MCRF4XX (MAVLink's X.25 checksum): EEPROM records and trajectory digests. */
#ifndef SCOUT_CORE_CRC16_H
#define SCOUT_CORE_CRC16_H

#include <stdint.h> /* fixed-width integers */

#define CRC16_INIT 0xFFFFu
uint16_t crc16_byte(uint16_t crc, uint8_t b);
uint16_t crc16_buf(uint16_t crc, const void *buf, uint16_t n);

#endif
