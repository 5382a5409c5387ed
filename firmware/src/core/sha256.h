/* SHA-256 (FIPS 180-4), resumable one compression at a time; constants in flash, no allocation. */
/* sha256_absorb and sha256_final_step do at most one compression (one 64-byte block), for
   MAVLink signatures half of one (~26k cycles on the AVR), per call, so a caller can spread a
   hash over several loop passes. */
#ifndef SCOUT_CORE_SHA256_H
#define SCOUT_CORE_SHA256_H

#include <stdint.h> /* fixed-width integers */

/* The block buffer doubles as the message schedule (16 words, computed in place). */
typedef struct {
    uint32_t h[8];   /* chaining state; the working variables during a compression in halves */
    union {
        uint8_t b[64];
        uint32_t w[16];
    } blk;           /* pending bytes of the current block */
    uint32_t keep[2]; /* h[0], h[1] before a compression in halves */
    uint32_t len;    /* bytes hashed so far (messages up to 512 MiB) */
    uint8_t fin;     /* sha256_final_step's progress */
    uint8_t half;    /* a compression in halves: 0 none, else its first half is done */
} sha256_t;

void sha256_init(sha256_t *s);
void sha256_update(sha256_t *s, const void *data, uint16_t n);
/* Finish and write the first n (1..32) bytes of the digest; MAVLink signing uses 6. */
void sha256_final(sha256_t *s, uint8_t *out, uint8_t n);

/* Resumable use, each call bounded: take bytes of data up to the end of the current block and
   compress the block if it became full; returns how many of the n bytes were taken (0 while
   it finishes a compression begun in the previous call). The first block is compressed in two
   halves (two calls), the others whole. */
uint16_t sha256_absorb(sha256_t *s, const void *data, uint16_t n);
/* sha256_final in steps: 0 = call again, 1 = out holds the digest. Each call compresses at most
   one block, or half of one: the first block, and the last block of a digest of at most 8
   bytes (MAVLink signing takes 6), go in halves. */
uint8_t sha256_final_step(sha256_t *s, uint8_t *out, uint8_t n);

#endif
