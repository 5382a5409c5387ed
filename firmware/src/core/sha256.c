/* SHA-256 (FIPS 180-4), resumable one compression at a time; constants in flash, no allocation. */
#include <string.h> /* memcpy */
#include "sha256.h" /* declarations */
#include "hal.h"    /* CORE_FLASH, hal_flash_read */

static const uint32_t CORE_FLASH K[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
};

static const uint32_t CORE_FLASH H0[8] = {
    0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19,
};

/* Rotate right by n: whole bytes are register moves on the AVR, the rest at most 4 one-bit
   rotates, left or right (a plain (x >> n) | (x << (32 - n)) costs 32 one-bit shifts). */
static inline __attribute__((always_inline)) uint32_t rotr(uint32_t x, uint8_t n)
{
    uint8_t bits = n & 7u, left = bits > 4u;
    if (left) /* one byte further right, then back left by 8 - bits */
        n = (uint8_t)(n + 8u);
    if (n & 16u)
        x = (x >> 16) | (x << 16);
    if (n & 8u)
        x = (x >> 8) | (x << 24);
    if (left)
        for (bits = (uint8_t)(8u - bits); bits; bits--)
            x = (x << 1) | (x >> 31);
    else
        for (; bits; bits--)
            x = (x >> 1) | (x << 31);
    return x;
}

static uint32_t load_be32(const uint8_t *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

/* Schedule word i (16-word window, in place) plus round constant i; inlined into the rounds
   (a call per round cost ~6% of a compression). */
static inline __attribute__((always_inline)) uint32_t kw(uint32_t *w, uint8_t i)
{
    uint32_t k;
    if (i >= 16) {
        uint32_t w15 = w[(i + 1u) & 15u], w2 = w[(i + 14u) & 15u];
        w[i & 15u] += (rotr(w2, 17) ^ rotr(w2, 19) ^ (w2 >> 10)) + w[(i + 9u) & 15u] +
                      (rotr(w15, 7) ^ rotr(w15, 18) ^ (w15 >> 3));
    }
    hal_flash_read(&k, &K[i], sizeof k);
    return k + w[i & 15u];
}

#define BSIG0(x) (rotr(x, 2) ^ rotr(x, 13) ^ rotr(x, 22))
#define BSIG1(x) (rotr(x, 6) ^ rotr(x, 11) ^ rotr(x, 25))
/* One round on named variables: the caller renames them round by round (unrolled by 8), so the
   working state stays in registers and locals instead of an array indexed at run time. */
#define ROUND(a, b, c, d, e, f, g, h, i)                                                       \
    do {                                                                                       \
        uint32_t t1 = h + BSIG1(e) + (g ^ (e & (f ^ g))) + kw(w, (uint8_t)(i));               \
        d += t1;                                                                               \
        h = t1 + BSIG0(a) + ((a & b) | (c & (a | b)));                                         \
    } while (0)

/* Rounds r0 .. r1 - 1 (multiples of 8) on the working variables v[0..7], schedule in w. */
static void rounds(uint32_t *v, uint32_t *w, uint8_t r0, uint8_t r1)
{
    uint32_t a = v[0], b = v[1], c = v[2], d = v[3], e = v[4], f = v[5], g = v[6], h = v[7];
    uint8_t i;
    for (i = r0; i < r1; i += 8) {
        ROUND(a, b, c, d, e, f, g, h, i);
        ROUND(h, a, b, c, d, e, f, g, i + 1u);
        ROUND(g, h, a, b, c, d, e, f, i + 2u);
        ROUND(f, g, h, a, b, c, d, e, i + 3u);
        ROUND(e, f, g, h, a, b, c, d, i + 4u);
        ROUND(d, e, f, g, h, a, b, c, i + 5u);
        ROUND(c, d, e, f, g, h, a, b, i + 6u);
        ROUND(b, c, d, e, f, g, h, a, i + 7u);
    }
    v[0] = a;
    v[1] = b;
    v[2] = c;
    v[3] = d;
    v[4] = e;
    v[5] = f;
    v[6] = g;
    v[7] = h;
}

static void load_schedule(sha256_t *s)
{
    uint8_t i;
    for (i = 0; i < 16; i++)
        s->blk.w[i] = load_be32(&s->blk.b[4u * i]); /* in place: each word reads its own 4 bytes */
}

/* One compression of the full block. */
static void compress(sha256_t *s)
{
    uint32_t v[8];
    uint8_t i;
    load_schedule(s);
    memcpy(v, s->h, sizeof v);
    rounds(v, s->blk.w, 0, 64);
    for (i = 0; i < 8; i++)
        s->h[i] += v[i];
}

/* Half of a compression, the working variables kept in h itself (no second copy of the state).
   The chaining words added back at the end are H0 (chain HALF_H0: the first block, H0 is in
   flash) or the two words saved in keep (HALF_KEEP: the last block of a digest of at most 8
   bytes, the other words are not output). The first call does rounds 0..31 (chain says
   which), the next one rounds 32..63 and returns 1. */
enum { HALF_NONE = 0, HALF_H0 = 1, HALF_KEEP = 2 };

static uint8_t compress_half(sha256_t *s, uint8_t chain)
{
    uint32_t h0[8];
    uint8_t i;
    if (s->half == HALF_NONE) {
        load_schedule(s);
        s->keep[0] = s->h[0];
        s->keep[1] = s->h[1];
        rounds(s->h, s->blk.w, 0, 32);
        s->half = chain;
        return 0;
    }
    rounds(s->h, s->blk.w, 32, 64);
    if (s->half == HALF_H0) {
        hal_flash_read(h0, H0, sizeof h0);
        for (i = 0; i < 8; i++)
            s->h[i] += h0[i];
    } else {
        s->h[0] += s->keep[0];
        s->h[1] += s->keep[1];
    }
    s->half = HALF_NONE;
    return 1;
}

void sha256_init(sha256_t *s)
{
    hal_flash_read(s->h, H0, sizeof s->h);
    s->len = 0;
    s->fin = 0;
    s->half = 0;
}

uint16_t sha256_absorb(sha256_t *s, const void *data, uint16_t n)
{
    const uint8_t *p = (const uint8_t *)data;
    uint16_t k = 0;
    if (s->half) { /* the first block's second half */
        compress_half(s, HALF_NONE);
        return 0;
    }
    while (k < n) {
        s->blk.b[s->len & 63u] = p[k++];
        if ((++s->len & 63u) == 0) {
            if (s->len == 64u)
                compress_half(s, HALF_H0); /* the first block: in two halves */
            else
                compress(s);
            break;
        }
    }
    return k;
}

void sha256_update(sha256_t *s, const void *data, uint16_t n)
{
    const uint8_t *p = (const uint8_t *)data;
    while (n || s->half) {
        uint16_t k = sha256_absorb(s, p, n);
        p += k;
        n = (uint16_t)(n - k);
    }
}

/* The digest's first n bytes from the chaining state. */
static void output(const sha256_t *s, uint8_t *out, uint8_t n)
{
    uint8_t i;
    for (i = 0; i < n && i < 32u; i++)
        out[i] = (uint8_t)(s->h[i >> 2] >> (24 - 8 * (i & 3u)));
}

/* fin bits: 0x80 placed; a block compressed after the data (the length block is not the
   first); the block in halves is the last one. */
#define FIN_PAD 1u
#define FIN_NOT_FIRST 2u
#define FIN_LAST 4u

uint8_t sha256_final_step(sha256_t *s, uint8_t *out, uint8_t n)
{
    uint32_t bits = s->len << 3;
    uint8_t i = 0;

    if (s->half) { /* the second half of a block begun in an earlier call */
        uint8_t last = (s->fin & FIN_LAST) != 0;
        compress_half(s, HALF_NONE);
        if (last)
            output(s, out, n);
        return last;
    }
    if (!(s->fin & FIN_PAD)) {
        i = (uint8_t)(s->len & 63u);
        s->blk.b[i++] = 0x80;
        s->fin |= FIN_PAD;
        if (i > 56u) { /* no room for the length: this block is padding only */
            while (i < 64u)
                s->blk.b[i++] = 0;
            if (s->len < 64u)
                compress_half(s, HALF_H0);
            else
                compress(s);
            s->fin |= FIN_NOT_FIRST;
            return 0;
        }
    }
    while (i < 56u)
        s->blk.b[i++] = 0;
    for (i = 0; i < 4; i++) {
        s->blk.b[56u + i] = 0; /* the length's high word: 0 below 512 MiB */
        s->blk.b[60u + i] = (uint8_t)(bits >> (24 - 8 * i));
    }
    if (s->len < 64u && !(s->fin & FIN_NOT_FIRST)) { /* the only block */
        s->fin |= FIN_LAST;
        compress_half(s, HALF_H0);
        return 0;
    }
    if (n <= 8u) { /* the last block of a short digest */
        s->fin |= FIN_LAST;
        compress_half(s, HALF_KEEP);
        return 0;
    }
    compress(s);
    output(s, out, n);
    return 1;
}

void sha256_final(sha256_t *s, uint8_t *out, uint8_t n)
{
    while (!sha256_final_step(s, out, n))
        ;
}
