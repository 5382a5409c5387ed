/* The compiled plant's state and parameters (plant_t), one declaration for its three users:
 * plant_rhs.c and plant_tick.c (compiled together by plant.py, this header prepended) and
 * scout-bridge (hil_sim/bridge/plant_run.c), which steps the same library in its own process.
 * plant.py's ctypes mirror of the struct is checked against plant_size() when it loads.     */
#ifndef SCOUT_PLANT_H
#define SCOUT_PLANT_H
#include <stddef.h>
#include <math.h>
#include <string.h>

#define MAX_CH 16
#define MAX_ARMS 4
#define MAX_N 8

typedef int (*accel_fn)(int arms, const double *q, const double *qd, const double *tau,
                        const double *mp, double *qdd);
typedef void (*kin_fn)(int arms, const double *q, const double *qd, const double *base,
                       double *p, double *v, double *J);

typedef struct {
    int A, n, N, flexible, grasp, any_held, nx;      /* nx: whole state length */
    accel_fn accel;
    kin_fn kin;
    double payload[MAX_ARMS];
    double base[MAX_ARMS * 3];
    /* servos (servo.py), per channel; mode: 0 coast, 1 brake, 2 pd (servo.DRIVE_CODES) */
    double target[MAX_CH], band[MAX_CH], k[MAX_CH], c[MAX_CH], slope[MAX_CH], stall[MAX_CH];
    double mode[MAX_CH];
    double driving[MAX_CH];                          /* 1.0 or 0.0 */
    /* hard stops */
    double stop_lo[MAX_CH], stop_hi[MAX_CH], k_stop, d_stop;
    /* flexible joints */
    double k_flex[MAX_CH], j_rotor[MAX_CH];
    /* held arms: 1.0 free, 0.0 held, per channel */
    double free[MAX_CH];
    /* grasp (grasp.py) */
    double m, g[3], K, D, r[MAX_ARMS * 3];
    /* io */
    double x[4 * MAX_CH + 6], xdot[4 * MAX_CH + 6];
    /* diagnostics of the last call */
    double tau_servo[MAX_CH], F[MAX_ARMS * 3];
    /* one tick (plant_tick.c): the servos' pulse acceptance and map (servo.py's
     * ServoBank.command), their last accepted pulse (NaN: none) and whether ever driven */
    double vlo[MAX_CH], vhi[MAX_CH], a0[MAX_CH], p0[MAX_CH], rpu[MAX_CH];
    double pulse_us[MAX_CH], ever[MAX_CH];
    /* the pots of every ADC channel (pot.py's PotBank, its noise drawn by the caller); the
     * channels not simulated read q_all, their start pose; ch: the simulated channel of servo i */
    double pot_gain[MAX_CH], pot_offset[MAX_CH], q_all[MAX_CH];
    int ch[MAX_CH], n_adc;
    double t;                                        /* the plant's clock, s */
} plant_t;

size_t plant_size(void);
int plant_rhs(plant_t *P);
int plant_step(plant_t *P, double dt, int substeps);
void plant_command(plant_t *P, const double *pulse_us, const double *attached);
void plant_pots(plant_t *P, const double *noise, double *mv);

#endif
