/* The plant's right-hand side xdot = f(t, x) in C: the same equations as plant.py's numpy
 * reference (model_eval="stage"), for the RK4 stages of scout_model.integrate.rk4_step (plant_tick.c).
 * The arm dynamics are not here: qdd comes from scout_codegen's compiled model
 * (scout_accel_many, dyn-*.so), the end-effector kinematics from kin.py's kin-*.so; both are
 * passed in as function pointers. Compiled at run time by plant.py (gcc -O2, model cache dir),
 * together with plant_tick.c, which steps it over one tick.
 *
 * State: rigid [q (N), qd (N), xo]; flexible [q (N), th (N), qd (N), thd (N), xo];
 * xo = object position and velocity (6) when the grasp is on. N = arms * n.           */
#include "plant.h"

/* servo.py's ServoBank.torque for one channel: the amplifier's duty u (error beyond the band,
 * clipped at the supply) drives the motor, tau = stall u - (share of time the bridge conducts)
 * slope thd; mode pd: the P+D demand clipped to the motor line. */
static double servo_torque(const plant_t *P, int i, double th, double thd)
{
    double e = P->target[i] - th;
    double mag = fabs(e) - P->band[i];
    int on = mag > 0.0 && P->driving[i] != 0.0;
    double s = P->slope[i] * thd;
    if (P->mode[i] == 2.0) {
        double tau = on ? copysign(mag, e) * P->k[i] - P->c[i] * thd : 0.0;
        double lo = -P->stall[i] - s, hi = P->stall[i] - s;
        return tau < lo ? lo : tau > hi ? hi : tau;
    }
    double u = on ? P->k[i] * mag / P->stall[i] : 0.0;
    if (u > 1.0)
        u = 1.0;
    double closed = P->mode[i] == 1.0 ? P->driving[i] : u;
    return copysign(u, e) * P->stall[i] - closed * s;
}

int plant_rhs(plant_t *P)
{
    const int N = P->N, n = P->n, A = P->A;
    const int npos = P->flexible ? 2 * N : N;
    const double *x = P->x;
    double *out = P->xdot;
    const double *q = x, *qd = x + npos;
    double tau[MAX_CH], qdd[MAX_CH];

    for (int i = 0; i < N; i++) {
        double ts;
        if (P->flexible) {
            double spring = P->k_flex[i] * (x[N + i] - q[i]);
            ts = servo_torque(P, i, x[N + i], x[npos + N + i]);
            tau[i] = spring;
            out[npos + N + i] = (ts - spring) / P->j_rotor[i];
        } else {
            ts = servo_torque(P, i, q[i], qd[i]);
            tau[i] = ts;
        }
        P->tau_servo[i] = ts;
        double lo = P->stop_lo[i] - q[i], hi = q[i] - P->stop_hi[i];
        double pen = (lo > 0.0 ? lo : 0.0) - (hi > 0.0 ? hi : 0.0);
        if (pen != 0.0)
            tau[i] += P->k_stop * pen - P->d_stop * qd[i];
    }
    if (P->grasp) {
        double p[MAX_ARMS * 3], v[MAX_ARMS * 3], J[MAX_ARMS * 3 * MAX_N];
        const double *po = x + 2 * npos, *vo = po + 3;
        double sum[3] = {0, 0, 0}, pm[3] = {0, 0, 0}, vm[3] = {0, 0, 0};
        P->kin(A, q, qd, P->base, p, v, J);
        if (P->m == 0.0) {           /* massless object: where the grasp forces balance */
            for (int a = 0; a < A; a++)
                for (int d = 0; d < 3; d++) {
                    pm[d] += (p[3 * a + d] - P->r[3 * a + d]) / A;
                    vm[d] += v[3 * a + d] / A;
                }
            po = pm;
            vo = vm;
        }
        for (int a = 0; a < A; a++) {
            double *F = P->F + 3 * a;
            for (int d = 0; d < 3; d++) {
                F[d] = P->K * (po[d] + P->r[3 * a + d] - p[3 * a + d]) + P->D * (vo[d] - v[3 * a + d]);
                sum[d] += F[d];
            }
            for (int j = 0; j < n; j++) {   /* tau += J^T F */
                double s = 0.0;
                for (int d = 0; d < 3; d++)
                    s += J[a * 3 * n + d * n + j] * F[d];
                tau[a * n + j] += s;
            }
        }
        for (int d = 0; d < 3; d++) {
            out[2 * npos + d] = P->m > 0.0 ? vo[d] : 0.0;
            out[2 * npos + 3 + d] = P->m > 0.0 ? P->g[d] - sum[d] / P->m : 0.0;
        }
    }
    if (P->accel(A, q, qd, tau, P->payload, qdd))
        return -1;
    for (int i = 0; i < N; i++) {
        out[i] = qd[i];
        out[npos + i] = qdd[i];
        if (P->flexible)
            out[N + i] = x[npos + N + i];
    }
    if (P->any_held)
        for (int i = 0; i < N; i++) {
            out[i] *= P->free[i];
            out[npos + i] *= P->free[i];
            if (P->flexible) {
                out[N + i] *= P->free[i];
                out[npos + N + i] *= P->free[i];
            }
        }
    return 0;
}
