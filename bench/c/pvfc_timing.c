/* Timing harness for the generated step: cycles through recorded states (re-initialising the flywheel
 * at each wrap, as a fresh run would), times batches of steps with CLOCK_MONOTONIC and prints the
 * median, minimum and maximum per-step time over the batches. With "count" instead of a batch size it
 * runs the same loop without any clock reads, for instruction counting under callgrind. BATCH,START (a
 * batch size, a comma and a sample index) starts the timed loop at that recorded sample instead of the first, so
 * that several short runs together cover a long recording. With "clipped"
 * the box is narrowed in adaptive mode to a fraction of its width (WIDTH, default 0.02), so that nearly every
 * sample leaves the box at gamma_nominal and takes the step's rare kernels: the law, the structure and the
 * interval kernel, the minimax gamma where no gamma >= 0 is left (a box that narrow), the finish kernel, and the
 * distribution where the tension still leaves the box (a wider one). "clipped WIDTH line" does the same with the
 * paper's distribution (tension_distribution = 0: one point of the null space, no interval over it), the rare
 * path as it was before the whole null space: the law, the minimax gamma, the finish kernel (a build without the
 * search, PVFC_NULL_SPACE_SEARCH 0, takes that path with or without "line"). With "bad" every step is
 * given h = -1: the law refuses the sample (an invalid step) and the safe kernel gives the tension, at the
 * recorded, finite q.
 * usage: pvfc_timing STATES.bin STEPS H BATCH|count [clipped [WIDTH [line]] | bad] */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "pvfc_robot.h"
#include "pvfc_states.h"

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char **argv) {
    double *rows = NULL, *batch_ns = NULL, h, checksum = 0.0, width = 0.02;
    long n, steps, batch, n_batches, b, s, k = 0, start = 0;
    char *end = NULL;
    int i, count_only, clipped, bad, line;
    pvfc_real (*q)[PVFC_NQ], (*dq)[PVFC_NQ];
    pvfc_params par;
    pvfc_state st;
    pvfc_output o;

    bad = argc == 6 && strcmp(argv[5], "bad") == 0;
    clipped = argc >= 6 && argc <= 8 && strcmp(argv[5], "clipped") == 0;
    line = clipped && argc == 8 && strcmp(argv[7], "line") == 0;
    if ((argc != 5 && !clipped && !(bad && argc == 6)) || (clipped && argc == 8 && !line)) {
        fprintf(stderr, "usage: %s STATES.bin STEPS H BATCH[,START]|count [clipped [WIDTH [line]] | bad]\n", argv[0]);
        return 2;
    }
    if (argc >= 7) width = atof(argv[6]);
    if (!(width > 0.0 && width <= 1.0)) {
        fprintf(stderr, "WIDTH must be in (0, 1]\n");
        return 2;
    }
    steps = atol(argv[2]);
    h = atof(argv[3]);
    count_only = strcmp(argv[4], "count") == 0;
    if (count_only) {
        batch = steps > 0 ? steps : 1;
    } else {
        batch = strtol(argv[4], &end, 10);
        if (*end == ',') start = strtol(end + 1, &end, 10);
        if (*end != '\0') batch = 0;
    }
    if (steps < 0 || batch <= 0 || start < 0) {
        fprintf(stderr, "STEPS must be >= 0, BATCH > 0 and START >= 0\n");
        return 2;
    }
    n = pvfc_read_states(argv[1], PVFC_STATE_WIDTH, &rows);
    if (n == 0) return 1;
    /* Convert once, outside the timed loop: the controller sees its own precision. */
    q = malloc(sizeof *q * (size_t)n);
    dq = malloc(sizeof *dq * (size_t)n);
    n_batches = steps / batch;
    batch_ns = malloc(sizeof *batch_ns * (size_t)(n_batches > 0 ? n_batches : 1));
    if (!q || !dq || !batch_ns) {
        fprintf(stderr, "out of memory\n");
        return 1;
    }
    for (s = 0; s < n; ++s) {
        for (i = 0; i < PVFC_NQ; ++i) {
            q[s][i] = (pvfc_real)rows[s * PVFC_STATE_WIDTH + i];
            dq[s][i] = (pvfc_real)rows[s * PVFC_STATE_WIDTH + PVFC_NQ + i];
        }
    }
    pvfc_params_default(&par);
    if (clipped) {
        par.gamma_mode = 1;
#if PVFC_NULL_SPACE_SEARCH
        if (line) par.tension_distribution = 0;
#endif
        for (i = 0; i < PVFC_NT; ++i) par.T_max[i] = par.T_min[i] + (pvfc_real)width * (par.T_max[i] - par.T_min[i]);
    }
    (void)pvfc_init(&st, &par, q[0], dq[0]);
    /* Warm-up: one pass over the trajectory (caches, branch predictors, CPU clock). */
    if (!count_only) {
        for (s = 0; s < n; ++s) (void)pvfc_step(&st, &par, q[s], dq[s], (pvfc_real)(bad ? -1.0 : h), &o);
        k = start % n;
        (void)pvfc_init(&st, &par, q[k], dq[k]);
    }
    for (b = 0; b < n_batches; ++b) {
        double t0 = count_only ? 0.0 : now_ns();
        for (s = 0; s < batch; ++s) {
            (void)pvfc_step(&st, &par, q[k], dq[k], (pvfc_real)(bad ? -1.0 : h), &o);
            checksum += (double)o.T[0];
            if (++k == n) {
                k = 0;
                (void)pvfc_init(&st, &par, q[0], dq[0]);
            }
        }
        if (!count_only) batch_ns[b] = (now_ns() - t0) / (double)batch;
    }
    if (count_only) {
        printf("steps %ld checksum %.17g\n", steps, checksum);
    } else if (n_batches > 0) {
        qsort(batch_ns, (size_t)n_batches, sizeof *batch_ns, cmp_double);
        printf("steps %ld batches %ld median_ns %.3f min_ns %.3f max_ns %.3f checksum %.17g\n",
               n_batches * batch, n_batches, batch_ns[n_batches / 2], batch_ns[0], batch_ns[n_batches - 1],
               checksum);
    }
    free(rows);
    free(q);
    free(dq);
    free(batch_ns);
    return 0;
}
