/* Bare-metal Cortex-M4F board for the firmware example: SysTick tick and register stubs standing in
 * for the encoder interface and the cable motor drivers (start-up code: startup_cortex_m4.c). */
#include "board.h"
#include "firmware.h"

/* --- Cortex-M4 core registers (ARMv7-M architecture reference manual) ---------------------- */
#define SYST_CSR (*(volatile unsigned long *)0xE000E010u)
#define SYST_RVR (*(volatile unsigned long *)0xE000E014u)
#define SYST_CVR (*(volatile unsigned long *)0xE000E018u)

/* Core clock assumed by the SysTick reload (16 MHz: the internal oscillator after reset). */
#define BOARD_CORE_HZ 16000000ul

/* Stand-ins for peripherals: on a real board these are encoder/ADC and PWM/CAN driver registers. */
static volatile seed_real encoder_q[SEED_NQ] = {(seed_real)0.275412, (seed_real)1.1601192};
static volatile seed_real encoder_dq[SEED_NQ];
static volatile seed_real motor_tension[SEED_NT];
static volatile unsigned int motor_status;
static volatile unsigned long ticks;

void SysTick_Handler(void);
void SysTick_Handler(void) { ticks++; }

void board_init(unsigned long period_us) {
    SYST_RVR = BOARD_CORE_HZ / 1000000ul * period_us - 1ul;
    SYST_CVR = 0u;
    SYST_CSR = 7u; /* core clock, interrupt, enable */
}

void board_wait_tick(void) {
    unsigned long seen = ticks;
    while (ticks == seen) __asm__ volatile("wfi");
}

void board_read_joints(seed_real q[SEED_NQ], seed_real dq[SEED_NQ]) {
    int i;
    for (i = 0; i < SEED_NQ; ++i) {
        q[i] = encoder_q[i];
        dq[i] = encoder_dq[i];
    }
}

void board_write_tensions(const seed_real T[SEED_NT], unsigned int status) {
    int i;
    for (i = 0; i < SEED_NT; ++i) motor_tension[i] = T[i];
    motor_status = status;
}

int board_should_stop(unsigned long iteration) {
    (void)iteration;
    return 0;
}

int main(void) {
    (void)firmware_run();
    return 0;
}
