/* Sensing/actuation model of the verification bench: what the controller sees of the plant's state and
 * what the cables apply of the controller's tensions. C99, no allocation, no I/O, no globals: all state
 * lives in the caller's pvfc_io, so instances are independent and reproducible.
 *
 * Sensing, at each sample, x = [q (nq); dq (nq)]:
 *   q_meas  = quantise(q) + N(0, sigma_q^2), quantise(q) = D round(q / D), D = 2 pi / counts_per_rev
 *             (an offset-calibrated encoder: round, not floor; counts_per_rev == 0: no quantisation).
 *   dq_meas = dq + N(0, sigma_dq^2) without quantisation. With quantisation the encoder gives no
 *             velocity: dq_meas = dq_est + N(0, sigma_dq^2), from an alpha-beta tracking filter on q_meas
 *               q_p = q_est + h dq_est,  r = q_meas - q_p,  q_est = q_p + alpha r,  dq_est += (beta / h) r
 *             with critically damped gains p = exp(-2 pi f_b h), alpha = 1 - p^2, beta = (1 - p)^2,
 *             f_b = velocity_bandwidth. The filter starts converged at the first sense call (the bench
 *             starts at rest): q_est = q_meas, dq_est = dq. The controller gets q_meas, not q_est.
 * Actuation, once per sample after the controller:
 *   T_delayed = the command of `delay` samples ago (the first command until that many exist);
 *   T_act    += a (T_delayed - T_act), a = 1 - exp(-h / tension_lag): a first-order lag discretised
 *               exactly for an input held over the period (T_act is its value at the period's end),
 *               T_act starting at the first delayed command; tension_lag == 0: T_act = T_delayed;
 *   T_applied = T_act + N(0, sigma_T^2).
 * Noise: one xoshiro256** stream per instance, seeded through splitmix64 from `seed`, Gaussians by
 * Box-Muller (cos first, the sin value kept as the spare). Fixed draw order: sense draws nq normals for
 * q, then nq for dq, each group only when its sigma > 0; actuate draws nt normals only when sigma_T > 0.
 * With everything zero/off, sense and actuate copy their input bit for bit.
 * Outputs may alias inputs. The configuration is read by reset and by the calls: change it only
 * together with a new pvfc_io_reset. */
#ifndef PVFC_IO_H
#define PVFC_IO_H

#include <stdint.h>

#define PVFC_IO_MAX_NQ 8   /* the spec's bound on the links of a serial arm (MAX_LINKS); platforms have <= 6 */
#define PVFC_IO_MAX_NT 64  /* the spec's bound on the cable count (modeling/spec.py MAX_CABLES) */
#define PVFC_IO_MAX_DELAY 8

typedef struct {
    /* configuration, set by the caller before pvfc_io_reset */
    int nq, nt;                /* joints, cables (1..MAX) */
    double h;                  /* control period [s], > 0 */
    double counts_per_rev;     /* encoder counts per revolution; 0: no quantisation */
    double velocity_bandwidth; /* [Hz] bandwidth of the alpha-beta velocity estimator (used when quantised) */
    double sigma_q;            /* additive white Gaussian noise on q [rad] */
    double sigma_dq;           /* additive white Gaussian noise on dq [rad/s] */
    int delay;                 /* computation delay in whole periods, 0..PVFC_IO_MAX_DELAY */
    double sigma_T;            /* additive white Gaussian tension noise [N] */
    double tension_lag;        /* first-order actuator time constant [s]; 0: none */
    unsigned long long seed;   /* noise seed */
    /* state (written by pvfc_io_reset and the calls below; the caller does not touch it) */
    uint64_t rng[4];           /* xoshiro256** state */
    double spare;              /* second Box-Muller normal, valid when has_spare */
    int has_spare;
    int sensed, actuated;      /* a first call has been made (start-up initialisation done) */
    int head;                  /* oldest entry of the command queue */
    double step;               /* encoder resolution D [rad]; 0: none */
    double alpha, beta_h;      /* alpha-beta gains, beta_h = beta / h */
    double lag_gain;           /* a */
    double q_est[PVFC_IO_MAX_NQ], dq_est[PVFC_IO_MAX_NQ];
    double queue[PVFC_IO_MAX_DELAY][PVFC_IO_MAX_NT];
    double T_act[PVFC_IO_MAX_NT];
} pvfc_io;

/* 0 ok; nonzero: bad configuration (1 NULL, 2 nq/nt, 3 h, 4 counts_per_rev/velocity_bandwidth,
 * 5 a sigma, 6 delay, 7 tension_lag). Also restarts the noise stream, the filter and the queue. */
int pvfc_io_reset(pvfc_io *io);
/* x = [q (nq); dq (nq)] at a sample */
void pvfc_io_sense(pvfc_io *io, const double *x_true, double *x_meas);
/* once per sample, after the controller */
void pvfc_io_actuate(pvfc_io *io, const double *T_cmd, double *T_applied);

#endif /* PVFC_IO_H */
