/* SHA-256 (FIPS 180-4), compact: 101-byte context, round constants in flash, no allocation.
   Resumable: sha256_absorb and sha256_final_step do at most one compression (one 64-byte block,
   ~29k cycles on the AVR) per call, so a caller can spread a hash over several loop passes. */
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
    uint8_t fin;     /* sha256_final_step: 1 = padding block done, only the length block left */
} sha256_t;

void sha256_init(sha256_t *s);
void sha256_update(sha256_t *s, const void *data, uint16_t n);
/* Finish and write the first n (1..32) bytes of the digest; MAVLink signing uses 6. */
void sha256_final(sha256_t *s, uint8_t *out, uint8_t n);

/* Take bytes of data up to the end of the current block, compressing the block if it became
   full: at most one compression; returns how many of the n bytes were taken. */
uint16_t sha256_absorb(sha256_t *s, const void *data, uint16_t n);
/* sha256_final in steps of at most one compression: 0 = call again, 1 = out holds the digest. */
uint8_t sha256_final_step(sha256_t *s, uint8_t *out, uint8_t n);

#endif
