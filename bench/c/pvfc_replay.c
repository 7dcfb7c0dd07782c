/* Replay a recorded trajectory through the generated controller: init at the first sample, then one
 * step per sample; writes T, tau, gamma, status per sample as binary64 so that builds of any precision
 * and any target (x86, armhf under qemu) can be compared bit for bit.
 * usage: pvfc_replay STATES.bin OUT.bin H */
#include <stdio.h>
#include <stdlib.h>

#include "pvfc_robot.h"
#include "pvfc_states.h"

int main(int argc, char **argv) {
    double *rows = NULL, h;
    long n, k;
    int i;
    FILE *out;
    pvfc_params par;
    pvfc_state st;
    pvfc_output o;
    pvfc_real q[PVFC_NQ], dq[PVFC_NQ];
    double result[PVFC_RESULT_WIDTH];

    if (argc != 4) {
        fprintf(stderr, "usage: %s STATES.bin OUT.bin H\n", argv[0]);
        return 2;
    }
    h = atof(argv[3]);
    n = pvfc_read_states(argv[1], PVFC_STATE_WIDTH, &rows);
    if (n == 0) return 1;
    out = fopen(argv[2], "wb");
    if (!out) {
        fprintf(stderr, "cannot write %s\n", argv[2]);
        free(rows);
        return 1;
    }
    pvfc_params_default(&par);
    for (k = 0; k < n; ++k) {
        const double *row = rows + k * PVFC_STATE_WIDTH;
        for (i = 0; i < PVFC_NQ; ++i) {
            q[i] = (pvfc_real)row[i];
            dq[i] = (pvfc_real)row[PVFC_NQ + i];
        }
        if (k == 0) (void)pvfc_init(&st, &par, q, dq);
        (void)pvfc_step(&st, &par, q, dq, (pvfc_real)h, &o);
        for (i = 0; i < PVFC_NT; ++i) result[i] = (double)o.T[i];
        for (i = 0; i < PVFC_NQ; ++i) result[PVFC_NT + i] = (double)o.tau[i];
        result[PVFC_NT + PVFC_NQ] = (double)o.gamma;
        result[PVFC_NT + PVFC_NQ + 1] = (double)o.status;
        if (fwrite(result, sizeof(double), PVFC_RESULT_WIDTH, out) != PVFC_RESULT_WIDTH) {
            fprintf(stderr, "short write to %s\n", argv[2]);
            fclose(out);
            free(rows);
            return 1;
        }
    }
    free(rows);
    return fclose(out) == 0 ? 0 : 1;
}
