/* Linux board for the firmware example (native or armhf under qemu-arm): a CLOCK_MONOTONIC
 * absolute-deadline tick, sensor stubs that hold the seed start pose, tensions printed on stdout.
 * usage: firmware [ITERATIONS]   (default 10) */
#define _POSIX_C_SOURCE 200112L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "board.h"
#include "firmware.h"

static struct timespec next_tick;
static long period_ns;
static unsigned long iterations = 10;

void board_init(unsigned long period_us) {
    period_ns = (long)period_us * 1000L;
    clock_gettime(CLOCK_MONOTONIC, &next_tick);
}

void board_wait_tick(void) {
    next_tick.tv_nsec += period_ns;
    while (next_tick.tv_nsec >= 1000000000L) {
        next_tick.tv_nsec -= 1000000000L;
        next_tick.tv_sec += 1;
    }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next_tick, NULL);
}

void board_read_joints(seed_real q[SEED_NQ], seed_real dq[SEED_NQ]) {
    /* Stub sensors: the seed start pose (end effector at c + 0.55 (cos 1, sin 1)), at rest. */
    q[0] = (seed_real)0.275412;
    q[1] = (seed_real)1.1601192;
    dq[0] = 0;
    dq[1] = 0;
}

void board_write_tensions(const seed_real T[SEED_NT], unsigned int status) {
    int i;
    printf("status %u T", status);
    for (i = 0; i < SEED_NT; ++i) printf(" %.6f", (double)T[i]);
    printf("\n");
}

int board_should_stop(unsigned long iteration) {
    return iteration >= iterations;
}

int main(int argc, char **argv) {
    unsigned int seen;
    if (argc > 1) iterations = strtoul(argv[1], NULL, 10);
    seen = firmware_run();
    printf("iterations %lu status_seen %u\n", iterations, seen);
    return (seen & SEED_STATUS_BAD_SAMPLE) ? 1 : 0;
}
