/* Cortex-M4F start-up, independent of the robot and the board: vector table, reset handler (copies
 * .data, clears .bss, enables the FPU, calls main). Addresses follow cortex_m4.ld. A board that uses
 * SysTick defines SysTick_Handler; otherwise the weak default below takes the vector. */

#define SCB_CPACR (*(volatile unsigned long *)0xE000ED88u)

extern unsigned long _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void) __attribute__((weak, alias("Default_Handler")));

void Default_Handler(void) {
    for (;;) {
    }
}

void Reset_Handler(void) {
    /* volatile: keeps GCC from turning these loops into memcpy/memset calls, which would link
     * newlib's versions (~470 B of flash) for a copy done once at reset. */
    const unsigned long *src = &_sidata;
    volatile unsigned long *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0ul;
    SCB_CPACR |= 0xFul << 20; /* full access to the FPU (CP10, CP11) before any float instruction */
    __asm__ volatile("dsb\n\tisb");
    (void)main();
    for (;;) {
    }
}

/* Vector table: initial stack pointer, then the exception handlers (ARMv7-M, 16 core entries). */
typedef void (*startup_vector)(void);
__attribute__((section(".isr_vector"), used)) static const startup_vector vectors[16] = {
    (startup_vector)(unsigned long)&_estack, Reset_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, 0, 0, 0, 0, Default_Handler, Default_Handler, 0,
    Default_Handler, SysTick_Handler};
