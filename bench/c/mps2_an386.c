/* Start-up, fault handlers, semihosting and timer of QEMU's mps2-an386 (see mps2_an386.h).
 * The same reset sequence as the firmware example's startup_cortex_m4.c (.data copy, .bss clear, FPU on),
 * but every fault exception ends the emulation with a message and MPS2_EXIT_FAULT instead of spinning,
 * and main's return value becomes the emulator's exit status. */
#include "mps2_an386.h"

#define SCB_CPACR (*(volatile unsigned long *)0xE000ED88u)
#define SCB_CFSR (*(volatile unsigned long *)0xE000ED28u)
#define SCB_HFSR (*(volatile unsigned long *)0xE000ED2Cu)

/* CMSDK APB timer 0 (ARM DDI 0479: CTRL, VALUE, RELOAD, INTSTATUS/INTCLEAR). */
#define TIMER0_CTRL (*(volatile unsigned long *)0x40000000u)
#define TIMER0_VALUE (*(volatile unsigned long *)0x40000004u)
#define TIMER0_RELOAD (*(volatile unsigned long *)0x40000008u)

/* ARM semihosting operations (ARM IHI 0072: Semihosting for AArch32 and AArch64). */
#define SYS_OPEN 0x01
#define SYS_CLOSE 0x02
#define SYS_WRITE0 0x04
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define SYS_FLEN 0x0C
#define SYS_GET_CMDLINE 0x15
#define SYS_EXIT_EXTENDED 0x20
#define ADP_STOPPED_APPLICATION_EXIT 0x20026ul

extern unsigned long _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(void);
void Reset_Handler(void);
void mps2_fault_handler(void) __attribute__((naked));
void mps2_fault_report(const unsigned long *frame);

static long semihost(unsigned long op, const void *arg) {
    register unsigned long r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return (long)r0;
}

static unsigned long length(const char *s) {
    unsigned long n = 0;
    while (s[n]) ++n;
    return n;
}

int mps2_open(const char *path, int mode) {
    unsigned long arg[3];
    arg[0] = (unsigned long)path;
    arg[1] = (unsigned long)mode;
    arg[2] = length(path);
    return (int)semihost(SYS_OPEN, arg);
}

int mps2_close(int handle) {
    unsigned long arg[1];
    arg[0] = (unsigned long)handle;
    return (int)semihost(SYS_CLOSE, arg);
}

long mps2_flen(int handle) {
    unsigned long arg[1];
    arg[0] = (unsigned long)handle;
    return semihost(SYS_FLEN, arg);
}

/* SYS_READ and SYS_WRITE return the number of bytes *not* transferred. */
unsigned long mps2_read(int handle, void *buf, unsigned long len) {
    unsigned long arg[3];
    long left;
    arg[0] = (unsigned long)handle;
    arg[1] = (unsigned long)buf;
    arg[2] = len;
    left = semihost(SYS_READ, arg);
    return (left < 0 || (unsigned long)left > len) ? 0ul : len - (unsigned long)left;
}

unsigned long mps2_write(int handle, const void *buf, unsigned long len) {
    unsigned long arg[3];
    long left;
    arg[0] = (unsigned long)handle;
    arg[1] = (unsigned long)buf;
    arg[2] = len;
    left = semihost(SYS_WRITE, arg);
    return (left < 0 || (unsigned long)left > len) ? 0ul : len - (unsigned long)left;
}

int mps2_cmdline(char *buf, unsigned long size) {
    unsigned long arg[2];
    arg[0] = (unsigned long)buf;
    arg[1] = size;
    return (int)semihost(SYS_GET_CMDLINE, arg);
}

void mps2_puts(const char *s) { (void)semihost(SYS_WRITE0, s); }

void mps2_exit(int code) {
    unsigned long arg[2];
    arg[0] = ADP_STOPPED_APPLICATION_EXIT;
    arg[1] = (unsigned long)code;
    (void)semihost(SYS_EXIT_EXTENDED, arg);
    for (;;) {
    }
}

void mps2_timer_start(void) {
    TIMER0_CTRL = 0u;
    TIMER0_RELOAD = 0xFFFFFFFFul;
    TIMER0_VALUE = 0xFFFFFFFFul;
    TIMER0_CTRL = 1u; /* enable, system clock, no interrupt */
}

unsigned long mps2_timer_ticks(void) { return 0xFFFFFFFFul - TIMER0_VALUE; }

static void put_hex(const char *label, unsigned long v) {
    char buf[24];
    int i;
    for (i = 0; label[i] && i < 12; ++i) buf[i] = label[i];
    buf[i++] = '0';
    buf[i++] = 'x';
    for (int s = 28; s >= 0; s -= 4) buf[i++] = "0123456789abcdef"[(v >> s) & 0xFu];
    buf[i] = '\0';
    mps2_puts(buf);
}

/* Any fault: name the exception (IPSR), the fault status registers and the faulting pc from the
 * exception frame, then exit. The handler proper only finds the frame (MSP or PSP, by EXC_RETURN). */
void mps2_fault_handler(void) {
    __asm__ volatile("tst lr, #4\n\t"
                     "ite eq\n\t"
                     "mrseq r0, msp\n\t"
                     "mrsne r0, psp\n\t"
                     "b mps2_fault_report");
}

void mps2_fault_report(const unsigned long *frame) {
    unsigned long ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    mps2_puts("mps2-an386: fault exception");
    put_hex(" ipsr ", ipsr & 0x1FFul);
    put_hex(" cfsr ", SCB_CFSR);
    put_hex(" hfsr ", SCB_HFSR);
    put_hex(" pc ", frame[6]); /* stacked r0-r3, r12, lr, pc, xpsr */
    mps2_puts("\n");
    mps2_exit(MPS2_EXIT_FAULT);
}

void Reset_Handler(void) {
    /* volatile: keeps GCC from turning these loops into memcpy/memset calls. */
    const unsigned long *src = &_sidata;
    volatile unsigned long *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss;) *dst++ = 0ul;
    SCB_CPACR |= 0xFul << 20; /* full access to the FPU (CP10, CP11) before any float instruction */
    __asm__ volatile("dsb\n\tisb");
    mps2_exit(main());
}

/* Vector table: initial stack pointer, reset, then every core exception to the fault handler. */
typedef void (*mps2_vector)(void);
__attribute__((section(".isr_vector"), used)) static const mps2_vector vectors[16] = {
    (mps2_vector)(unsigned long)&_estack, Reset_Handler, mps2_fault_handler, mps2_fault_handler,
    mps2_fault_handler, mps2_fault_handler, mps2_fault_handler, 0, 0, 0, 0, mps2_fault_handler,
    mps2_fault_handler, 0, mps2_fault_handler, mps2_fault_handler};
