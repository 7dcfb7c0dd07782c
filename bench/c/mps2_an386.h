/* Board support for QEMU's mps2-an386 (ARM MPS2 + AN386: Cortex-M4 with FPU), for the emulated replay.
 *
 * Memory map (QEMU hw/arm/mps2.c, AN385/AN386 images; see mps2_an386.ld):
 *   0x00000000  4 MiB  ZBT SSRAM1  (code: -kernel loads the image here, the vector table at 0)
 *   0x20000000  4 MiB  ZBT SSRAM2/3 (data, bss, stack)
 *   0x40000000         CMSDK APB timer 0 (32-bit down counter on the 25 MHz system clock)
 * I/O goes through ARM semihosting (bkpt 0xab; QEMU: -semihosting-config enable=on,target=native):
 * host files, the command line, the exit status. No heap, no newlib stdio, no syscalls stubs. */
#ifndef MPS2_AN386_H
#define MPS2_AN386_H

/* Clock of the CMSDK timer (QEMU: SYSCLK_FRQ of the MPS2 boards). Under -icount shift=0 one guest
 * instruction is 1 ns of virtual time, so one timer tick is 1e9 / MPS2_TIMER_HZ = 40 instructions. */
#define MPS2_TIMER_HZ 25000000ul

/* Exit status of the image (SYS_EXIT_EXTENDED subcode: qemu-system-arm's own exit status). */
#define MPS2_EXIT_OK 0
#define MPS2_EXIT_USAGE 2      /* bad semihosting command line */
#define MPS2_EXIT_OPEN 3       /* a host file could not be opened */
#define MPS2_EXIT_FORMAT 4     /* the state file is empty or not a whole number of rows */
#define MPS2_EXIT_IO 5         /* short read or write */
#define MPS2_EXIT_FAULT 9      /* a fault exception (HardFault, BusFault...): the handler's message says which */

/* Semihosting open modes (ISO C fopen mode index). */
#define MPS2_OPEN_RB 1
#define MPS2_OPEN_WB 5

/* Host files: a handle >= 0, or -1. Read and write return the number of bytes transferred. */
int mps2_open(const char *path, int mode);
int mps2_close(int handle);
long mps2_flen(int handle);
unsigned long mps2_read(int handle, void *buf, unsigned long len);
unsigned long mps2_write(int handle, const void *buf, unsigned long len);
/* The command line QEMU passes (-semihosting-config arg=... or kernel + -append): 0 on success. */
int mps2_cmdline(char *buf, unsigned long size);
/* A NUL-terminated message on the host's console (SYS_WRITE0). */
void mps2_puts(const char *s);
/* Stop the emulator with this exit status. */
void mps2_exit(int code) __attribute__((noreturn));

/* Free-running timer: mps2_timer_start() once, then mps2_timer_ticks() counts up from 0 at
 * MPS2_TIMER_HZ (wraps after 2^32 ticks: 171 s of virtual time). */
void mps2_timer_start(void);
unsigned long mps2_timer_ticks(void);

#endif /* MPS2_AN386_H */
