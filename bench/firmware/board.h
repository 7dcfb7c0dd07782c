/* Board support interface of the firmware example: the only place that touches hardware.
 * board_cortex_m4.c implements it for a bare-metal Cortex-M4F (SysTick, register stubs),
 * board_linux.c for a Linux process (clock_nanosleep, stdout), e.g. armhf under qemu-arm. */
#ifndef BOARD_H
#define BOARD_H

#include "seed_pvfc.h"

/* Start the fixed-rate tick of period_us microseconds. */
void board_init(unsigned long period_us);
/* Block until the next tick: the control loop runs once per tick. */
void board_wait_tick(void);
/* Sensors: joint angles [rad] and velocities [rad/s] (encoder + velocity estimate on a real board). */
void board_read_joints(seed_real q[SEED_NQ], seed_real dq[SEED_NQ]);
/* Cable drivers: tension set points [N] for the next period, with the controller's status bits. */
void board_write_tensions(const seed_real T[SEED_NT], unsigned int status);
/* Returns nonzero when the loop should stop (never on the bare-metal board). */
int board_should_stop(unsigned long iteration);

#endif /* BOARD_H */
