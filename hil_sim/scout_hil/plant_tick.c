/* One tick of the compiled plant, in C, for both of its callers: plant.py (one call per tick in
 * the Python process) and scout-bridge (which loads this library and steps the plant itself
 * between the ticks it simulates, hil_sim/PROTOCOL.md "RUN"). Appended to plant_rhs.c when
 * plant.py compiles it: the same plant_t.
 *
 * Every function here is the C transcription of a numpy one, operation for operation, so that
 * both give the same bits (built with -ffp-contract=off: no fused multiply-add):
 *   plant_step    Plant.step with scout_model.integrate.rk4_step (the held arms, the RK4 sums
 *                 in rk4_step's order);
 *   plant_command ServoBank.command (servo.py);
 *   plant_pots    PotBank.millivolts (pot.py), the noise row drawn by the caller (the one
 *                 seeded stream stays in pot.py).
 * tests/hil/test_hil_plant.py checks them against those bit for bit.                       */
#include <math.h>
#include <string.h>
#include "plant.h"

size_t plant_size(void) { return sizeof(plant_t); }

static int rhs(plant_t *P, const double *x, double *out)
{
    memcpy(P->x, x, sizeof(double) * (size_t)P->nx);
    if (plant_rhs(P))
        return -1;
    memcpy(out, P->xdot, sizeof(double) * (size_t)P->nx);
    return 0;
}

/* x(t + h) by rk4_step: k1..k4, then x + ((2 k2 + k1) + 2 k3 + k4) (h / 6) */
static int rk4(plant_t *P, double *x, double h)
{
    double k1[4 * MAX_CH + 6], k2[4 * MAX_CH + 6], k3[4 * MAX_CH + 6], k4[4 * MAX_CH + 6];
    double y[4 * MAX_CH + 6];
    const int nx = P->nx;
    const double h2 = h / 2, h6 = h / 6;
    if (rhs(P, x, k1))
        return -1;
    for (int i = 0; i < nx; i++)
        y[i] = x[i] + h2 * k1[i];
    if (rhs(P, y, k2))
        return -1;
    for (int i = 0; i < nx; i++)
        y[i] = x[i] + h2 * k2[i];
    if (rhs(P, y, k3))
        return -1;
    for (int i = 0; i < nx; i++)
        y[i] = x[i] + h * k3[i];
    if (rhs(P, y, k4))
        return -1;
    for (int i = 0; i < nx; i++) {
        double s = 2 * k2[i];
        s += k1[i];
        s += 2 * k3[i];
        s += k4[i];
        s *= h6;
        x[i] = x[i] + s;
    }
    return 0;
}

/* Plant.step: an arm whose servos have not all been driven yet is held (its speeds zeroed, its
 * derivatives masked), then `substeps` RK4 steps of dt / substeps from P->x. Returns -1 when
 * the mass matrix is not positive definite (the caller names it). */
int plant_step(plant_t *P, double dt, int substeps)
{
    const int N = P->N, n = P->n, A = P->A;
    const int npos = P->flexible ? 2 * N : N;
    double x[4 * MAX_CH + 6];
    memcpy(x, P->x, sizeof(double) * (size_t)P->nx);
    int all = 1;
    for (int a = 0; a < A; a++) {
        int driven = 1;
        for (int j = 0; j < n; j++)
            driven &= P->ever[a * n + j] != 0.0;
        for (int j = 0; j < n; j++)
            P->free[a * n + j] = driven ? 1.0 : 0.0;
        all &= driven;
    }
    P->any_held = !all;
    if (!all)
        for (int i = npos; i < 2 * npos; i++)       /* the speeds of a held arm: zero */
            x[i] *= P->free[i % N];
    const double h = dt / substeps;
    for (int s = 0; s < substeps; s++) {
        if (rk4(P, x, h))
            return -1;
        P->t += h;
    }
    memcpy(P->x, x, sizeof(double) * (size_t)P->nx);
    return 0;
}

/* ServoBank.command: the latest measured pulse (us) and attached flag (0/1) per servo */
void plant_command(plant_t *P, const double *pulse_us, const double *attached)
{
    for (int i = 0; i < P->N; i++) {
        int att = attached[i] != 0.0;
        int ok = att && pulse_us[i] >= P->vlo[i] && pulse_us[i] <= P->vhi[i];
        if (ok) {
            P->pulse_us[i] = pulse_us[i];
            P->target[i] = P->a0[i] + (pulse_us[i] - P->p0[i]) * P->rpu[i];
        }
        P->driving[i] = att && !isnan(P->pulse_us[i]) ? 1.0 : 0.0;
        if (P->driving[i] != 0.0)
            P->ever[i] = 1.0;
    }
}

/* PotBank.millivolts of every ADC channel at the plant's joint angles, `noise` one row (V) */
void plant_pots(plant_t *P, const double *noise, double *mv)
{
    for (int i = 0; i < P->N; i++)
        P->q_all[P->ch[i]] = P->x[i];
    for (int c = 0; c < P->n_adc; c++) {
        double v = P->pot_gain[c] * P->q_all[c];
        v += P->pot_offset[c];
        v += noise[c];
        v = v > 0.0 ? v : 0.0;
        v = v < 5.0 ? v : 5.0;
        v *= 1000.0;
        mv[c] = rint(v);
    }
}
