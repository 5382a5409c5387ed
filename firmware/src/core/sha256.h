/* SHA-256 (FIPS 180-4), compact: 100-byte context, round constants in flash, no allocation. */
#ifndef SCOUT_CORE_SHA256_H
#define SCOUT_CORE_SHA256_H

#include <stdint.h> /* fixed-width integers */

/* The block buffer doubles as the message schedule (16 words, computed in place). */
typedef struct {
    uint32_t h[8];   /* chaining state */
    union {
        uint8_t b[64];
        uint32_t w[16];
    } blk;           /* pending bytes of the current block */
    uint32_t len;    /* bytes hashed so far (messages up to 4 GiB) */
} sha256_t;

void sha256_init(sha256_t *s);
void sha256_update(sha256_t *s, const void *data, uint16_t n);
/* Finish and write the first n (1..32) bytes of the digest; MAVLink signing uses 6. */
void sha256_final(sha256_t *s, uint8_t *out, uint8_t n);

#endif
