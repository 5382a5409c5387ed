/* Torque -> servo command: the study's integer speed map. */
#include "speed_map.h" /* declarations */

int32_t scout_map(int32_t x, int32_t in_min, int32_t in_max, int32_t out_min, int32_t out_max)
{
    return (x - in_min) * (out_max - out_min) / (in_max - in_min) + out_min;
}

int16_t torque_to_mnm(float u)
{
    float m = u * 1000.0f;
    if (!(m == m))
        return 0;
    if (m >= 32767.0f)
        return 32767;
    if (m <= -32767.0f)
        return -32767;
    return (int16_t)(m >= 0.0f ? m + 0.5f : m - 0.5f);
}

/* floor(n / d) for 0 <= n < 256 * d: 8 shift-subtract steps instead of the libgcc 32-bit
   division (~600 cycles on the AVR). */
static uint8_t udiv_u8(uint32_t n, uint16_t d)
{
    uint32_t dd = (uint32_t)d << 7;
    uint8_t q = 0, i;
    for (i = 0; i < 8; i++) {
        q = (uint8_t)(q << 1);
        if (n >= dd) {
            n -= dd;
            q |= 1u;
        }
        dd >>= 1;
    }
    return q;
}

uint8_t speed_from_torque(int16_t u_mnm, int16_t u_limit_mnm)
{
    int32_t a = u_mnm < 0 ? -(int32_t)u_mnm : u_mnm;
    if (u_limit_mnm <= 0 || a >= u_limit_mnm)
        return 255; /* saturated: map() would give >= 255 */
    /* map(a, 0, L, 1, 255) = a * 254 / L + 1 with a < L: the quotient is below 254 */
    return (uint8_t)(udiv_u8((uint32_t)a * 254u, (uint16_t)u_limit_mnm) + 1u);
}
