/* SHA-256 (FIPS 180-4), compact: 101-byte context, round constants in flash, no allocation;
   resumable one compression at a time (sha256_absorb, sha256_final_step). */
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

/* Schedule word i (16-word window, in place) plus round constant i. */
static uint32_t kw(uint32_t *w, uint8_t i)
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

static void compress(sha256_t *s)
{
    uint32_t v[8], *w = s->blk.w;
    uint8_t i;

    for (i = 0; i < 16; i++)
        w[i] = load_be32(&s->blk.b[4u * i]); /* in place: each word reads its own 4 bytes */
    memcpy(v, s->h, sizeof v);
    for (i = 0; i < 64; i++) {
        /* the working variables a..h are v[o], v[o + 1], ... (mod 8): each round moves o back
           by one instead of moving seven words */
        uint8_t o = (uint8_t)(0u - i) & 7u;
        uint32_t a = v[o], b = v[(o + 1u) & 7u], c = v[(o + 2u) & 7u], e = v[(o + 4u) & 7u];
        uint32_t t1 = v[(o + 7u) & 7u] + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) +
                      ((e & v[(o + 5u) & 7u]) ^ (~e & v[(o + 6u) & 7u])) + kw(w, i);
        uint32_t t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
        v[(o + 3u) & 7u] += t1;
        v[(o + 7u) & 7u] = t1 + t2;
    }
    for (i = 0; i < 8; i++)
        s->h[i] += v[i];
}

void sha256_init(sha256_t *s)
{
    hal_flash_read(s->h, H0, sizeof s->h);
    s->len = 0;
    s->fin = 0;
}

uint16_t sha256_absorb(sha256_t *s, const void *data, uint16_t n)
{
    const uint8_t *p = (const uint8_t *)data;
    uint16_t k = 0;
    while (k < n) {
        s->blk.b[s->len & 63u] = p[k++];
        if ((++s->len & 63u) == 0) {
            compress(s);
            break;
        }
    }
    return k;
}

void sha256_update(sha256_t *s, const void *data, uint16_t n)
{
    const uint8_t *p = (const uint8_t *)data;
    while (n) {
        uint16_t k = sha256_absorb(s, p, n);
        p += k;
        n = (uint16_t)(n - k);
    }
}

uint8_t sha256_final_step(sha256_t *s, uint8_t *out, uint8_t n)
{
    uint32_t bits_hi = s->len >> 29, bits_lo = s->len << 3;
    uint8_t i = 0;

    if (!s->fin) {
        i = (uint8_t)(s->len & 63u);
        s->blk.b[i++] = 0x80;
        if (i > 56u) { /* no room for the length: this block is padding only */
            while (i < 64u)
                s->blk.b[i++] = 0;
            compress(s);
            s->fin = 1;
            return 0;
        }
    }
    while (i < 56u)
        s->blk.b[i++] = 0;
    for (i = 0; i < 4; i++) {
        s->blk.b[56u + i] = (uint8_t)(bits_hi >> (24 - 8 * i));
        s->blk.b[60u + i] = (uint8_t)(bits_lo >> (24 - 8 * i));
    }
    compress(s);
    for (i = 0; i < n && i < 32u; i++)
        out[i] = (uint8_t)(s->h[i >> 2] >> (24 - 8 * (i & 3u)));
    return 1;
}

void sha256_final(sha256_t *s, uint8_t *out, uint8_t n)
{
    while (!sha256_final_step(s, out, n))
        ;
}
