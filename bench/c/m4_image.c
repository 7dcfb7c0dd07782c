/* Minimal Cortex-M4F image for any robot: init, then one step per loop iteration on volatile inputs
 * (so nothing is optimised away). Linked with examples/firmware/startup_cortex_m4.c and cortex_m4.ld
 * for the size and stack figures of robots other than seed, whose firmware example is seed-specific. */
#include "pvfc_robot.h"

static volatile pvfc_real sensor_q[PVFC_NQ];
static volatile pvfc_real sensor_dq[PVFC_NQ];
static volatile pvfc_real actuator_T[PVFC_NT];

int main(void) {
    pvfc_params par;
    pvfc_state st;
    pvfc_output out;
    pvfc_real q[PVFC_NQ], dq[PVFC_NQ];
    int i;
    pvfc_params_default(&par);
    for (i = 0; i < PVFC_NQ; ++i) {
        q[i] = sensor_q[i];
        dq[i] = sensor_dq[i];
    }
    (void)pvfc_init(&st, &par, q, dq);
    for (;;) {
        for (i = 0; i < PVFC_NQ; ++i) {
            q[i] = sensor_q[i];
            dq[i] = sensor_dq[i];
        }
        (void)pvfc_step(&st, &par, q, dq, (pvfc_real)1e-3, &out);
        for (i = 0; i < PVFC_NT; ++i) actuator_T[i] = out.T[i];
    }
}
