/* Firmware-style use of the generated seed controller: a fixed-rate loop that reads the joint
 * sensors, runs one PVFC sample and writes the cable tensions, all through board.h.
 * Everything lives on the stack of firmware_run: no heap, no stdio, no globals in the control path. */
#include "seed_pvfc.h"
#include "board.h"
#include "firmware.h"

/* Control period [s] and its tick in microseconds: the spec's controller.period (1 ms). */
#define FIRMWARE_PERIOD_US 1000ul
#define FIRMWARE_PERIOD_S ((seed_real)FIRMWARE_PERIOD_US * (seed_real)1e-6)

unsigned int firmware_run(void) {
    seed_params par;
    seed_state st;
    seed_output out;
    seed_real q[SEED_NQ], dq[SEED_NQ];
    unsigned int status, seen = 0u;
    unsigned long k;

    seed_params_default(&par);          /* tune par here (gamma_nominal, limits...) if needed */
    board_init(FIRMWARE_PERIOD_US);
    board_read_joints(q, dq);
    seen |= seed_pvfc_init(&st, &par, q, dq);
    for (k = 0; !board_should_stop(k); ++k) {
        board_wait_tick();
        board_read_joints(q, dq);
        status = seed_pvfc_step(&st, &par, q, dq, FIRMWARE_PERIOD_S, &out);
        /* out.T is always finite and, on bad samples, a safe held tension: write it regardless. */
        board_write_tensions(out.T, status);
        seen |= status;
    }
    return seen;
}
