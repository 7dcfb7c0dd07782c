/* Sensing/actuation model of the verification bench; semantics in pvfc_io.h. */
#include "pvfc_io.h"

#include <math.h>

#define PVFC_TWO_PI 6.283185307179586476925286766559

static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static uint64_t splitmix64(uint64_t *s) {
    uint64_t z = (*s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static uint64_t xoshiro256ss(uint64_t *s) {
    const uint64_t result = rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

/* top 53 bits as a double in [0, 1) */
static double uniform(pvfc_io *io) { return (double)(xoshiro256ss(io->rng) >> 11) * (1.0 / 9007199254740992.0); }

static double normal(pvfc_io *io) {
    double r, u;
    if (io->has_spare) {
        io->has_spare = 0;
        return io->spare;
    }
    r = sqrt(-2.0 * log(1.0 - uniform(io))); /* 1 - u is in (0, 1]: the log stays finite */
    u = PVFC_TWO_PI * uniform(io);
    io->spare = r * sin(u);
    io->has_spare = 1;
    return r * cos(u);
}

static int nonnegative(double x) { return isfinite(x) && x >= 0.0; }

int pvfc_io_reset(pvfc_io *io) {
    uint64_t sm;
    int i, k;
    if (io == 0) return 1;
    if (io->nq < 1 || io->nq > PVFC_IO_MAX_NQ || io->nt < 1 || io->nt > PVFC_IO_MAX_NT) return 2;
    if (!isfinite(io->h) || io->h <= 0.0) return 3;
    if (!nonnegative(io->counts_per_rev) || !isfinite(io->velocity_bandwidth)
        || (io->counts_per_rev > 0.0 && io->velocity_bandwidth <= 0.0)) return 4;
    if (!nonnegative(io->sigma_q) || !nonnegative(io->sigma_dq) || !nonnegative(io->sigma_T)) return 5;
    if (io->delay < 0 || io->delay > PVFC_IO_MAX_DELAY) return 6;
    if (!nonnegative(io->tension_lag)) return 7;

    sm = (uint64_t)io->seed;
    for (i = 0; i < 4; ++i) io->rng[i] = splitmix64(&sm);
    io->spare = 0.0;
    io->has_spare = io->sensed = io->actuated = io->head = 0;

    io->step = io->alpha = io->beta_h = 0.0;
    if (io->counts_per_rev > 0.0) {
        const double p = exp(-PVFC_TWO_PI * io->velocity_bandwidth * io->h);
        io->step = PVFC_TWO_PI / io->counts_per_rev;
        io->alpha = 1.0 - p * p;
        io->beta_h = (1.0 - p) * (1.0 - p) / io->h;
    }
    /* -expm1 keeps a accurate when h << tension_lag */
    io->lag_gain = io->tension_lag > 0.0 ? -expm1(-io->h / io->tension_lag) : 1.0;
    for (i = 0; i < PVFC_IO_MAX_NQ; ++i) io->q_est[i] = io->dq_est[i] = 0.0;
    for (i = 0; i < PVFC_IO_MAX_NT; ++i) {
        io->T_act[i] = 0.0;
        for (k = 0; k < PVFC_IO_MAX_DELAY; ++k) io->queue[k][i] = 0.0;
    }
    return 0;
}

void pvfc_io_sense(pvfc_io *io, const double *x_true, double *x_meas) {
    const int n = io->nq;
    int i;
    for (i = 0; i < n; ++i) { /* all q draws before any dq draw: the documented order */
        double q = x_true[i];
        if (io->step > 0.0) q = io->step * round(q / io->step);
        if (io->sigma_q > 0.0) q += io->sigma_q * normal(io);
        x_meas[i] = q;
    }
    for (i = 0; i < n; ++i) {
        double dq = x_true[n + i];
        if (io->step > 0.0) {
            if (!io->sensed) {
                io->q_est[i] = x_meas[i];
                io->dq_est[i] = dq;
            } else {
                const double q_p = io->q_est[i] + io->h * io->dq_est[i], r = x_meas[i] - q_p;
                io->q_est[i] = q_p + io->alpha * r;
                io->dq_est[i] += io->beta_h * r;
            }
            dq = io->dq_est[i];
        }
        if (io->sigma_dq > 0.0) dq += io->sigma_dq * normal(io);
        x_meas[n + i] = dq;
    }
    io->sensed = 1;
}

void pvfc_io_actuate(pvfc_io *io, const double *T_cmd, double *T_applied) {
    const int n = io->nt, d = io->delay;
    int i, k;
    for (i = 0; i < n; ++i) {
        double T = T_cmd[i];
        if (d > 0) { /* ring of the last d commands; the slot at head holds the one d samples ago */
            if (!io->actuated)
                for (k = 0; k < d; ++k) io->queue[k][i] = T;
            {
                const double oldest = io->queue[io->head][i];
                io->queue[io->head][i] = T;
                T = oldest;
            }
        }
        if (io->tension_lag > 0.0) {
            if (!io->actuated) io->T_act[i] = T;
            io->T_act[i] += io->lag_gain * (T - io->T_act[i]);
            T = io->T_act[i];
        }
        if (io->sigma_T > 0.0) T += io->sigma_T * normal(io);
        T_applied[i] = T;
    }
    if (d > 0) io->head = (io->head + 1) % d;
    io->actuated = 1;
}
