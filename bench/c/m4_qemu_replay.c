/* Replay a recorded trajectory through the generated controller on an emulated Cortex-M4 (QEMU
 * mps2-an386, bare metal, board support in mps2_an386.c): the same computation as pvfc_replay.c (init at
 * the first sample, then one step per sample; T, tau, gamma, status per sample as binary64), with the
 * host files read and written through semihosting, and the instructions of the step loop counted.
 *
 * Semihosting command line: IMAGE STATES.bin OUT.bin REPORT.txt (qemu: -semihosting-config arg=...).
 * The control period is compiled in: -DPVFC_REPLAY_H=<seconds>.
 *
 * Counting: under qemu -icount shift=0 every guest instruction advances virtual time by 1 ns, and the
 * CMSDK timer ticks at 25 MHz of virtual time, so one tick is 40 instructions. The samples are processed
 * in chunks of PVFC_CHUNK: the chunk's states are read and converted first, then the step loop is timed
 * alone (no semihosting inside), then the same loop without the step call (its overhead, subtracted by
 * the host), then the chunk's results are written. A calibration loop of known length (2 instructions
 * per iteration) checks the instructions-per-tick ratio. REPORT.txt gets one line of "key value" pairs. */
#include "pvfc_robot.h"
#include "mps2_an386.h"

#ifndef PVFC_REPLAY_H
#error "build with -DPVFC_REPLAY_H=<control period in seconds>"
#endif
#ifndef PVFC_CHUNK
#define PVFC_CHUNK 1024
#endif
#define CALIBRATION_LOOPS 1000000ul
#define CMDLINE_SIZE 512

static double rows[PVFC_CHUNK * PVFC_STATE_WIDTH];
static pvfc_real q[PVFC_CHUNK][PVFC_NQ], dq[PVFC_CHUNK][PVFC_NQ];
static pvfc_output outs[PVFC_CHUNK];
static double result[PVFC_CHUNK * PVFC_RESULT_WIDTH];
static char cmdline[CMDLINE_SIZE];

static unsigned long timed_steps(pvfc_state *st, const pvfc_params *par, long m) {
    unsigned long t0, t1;
    long k;
    t0 = mps2_timer_ticks();
    for (k = 0; k < m; ++k) (void)pvfc_step(st, par, q[k], dq[k], (pvfc_real)PVFC_REPLAY_H, &outs[k]);
    t1 = mps2_timer_ticks();
    return t1 - t0;
}

/* The loop above without the step: the same indexing, kept by an empty asm that "uses" the operands. */
static unsigned long timed_empty_loop(long m) {
    unsigned long t0, t1;
    long k;
    t0 = mps2_timer_ticks();
    for (k = 0; k < m; ++k) __asm__ volatile("" : : "r"(q[k]), "r"(dq[k]), "r"(&outs[k]) : "memory");
    t1 = mps2_timer_ticks();
    return t1 - t0;
}

static unsigned long calibration_ticks(void) {
    unsigned long n = CALIBRATION_LOOPS, t0, t1;
    t0 = mps2_timer_ticks();
    __asm__ volatile("1:\n\tsubs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
    t1 = mps2_timer_ticks();
    return t1 - t0;
}

static int fail(const char *what, const char *path, int code) {
    mps2_puts("m4_qemu_replay: ");
    mps2_puts(what);
    if (path) {
        mps2_puts(" ");
        mps2_puts(path);
    }
    mps2_puts("\n");
    return code;
}

/* --- a line of "key value" pairs, without stdio --------------------------------------------------- */
static char line[512];
static unsigned long line_len;

static void put_text(const char *s) {
    while (*s && line_len + 1 < sizeof line) line[line_len++] = *s++;
}

static void put_field(const char *key, unsigned long long v) {
    char digits[24];
    int n = 0;
    if (line_len) put_text(" ");
    put_text(key);
    put_text(" ");
    do {
        digits[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v && n < (int)sizeof digits);
    while (n) {
        char c[2];
        c[0] = digits[--n];
        c[1] = '\0';
        put_text(c);
    }
}

/* Split the command line in place at spaces; returns the number of words. */
static int split(char *s, char **words, int max) {
    int n = 0;
    while (*s && n < max) {
        while (*s == ' ') *s++ = '\0';
        if (!*s) break;
        words[n++] = s;
        while (*s && *s != ' ') ++s;
    }
    return n;
}

int main(void) {
    char *argv[5];
    int argc, fin, fout, frep;
    long size, n, done, m, k;
    int i;
    unsigned long long step_ticks = 0, loop_ticks = 0;
    unsigned long chunks = 0, calib;
    unsigned int seen = 0u;
    const unsigned long row_bytes = PVFC_STATE_WIDTH * sizeof(double);
    const unsigned long result_bytes = PVFC_RESULT_WIDTH * sizeof(double);
    pvfc_params par;
    pvfc_state st;

    if (mps2_cmdline(cmdline, sizeof cmdline) != 0) return fail("no semihosting command line", 0, MPS2_EXIT_USAGE);
    argc = split(cmdline, argv, 5);
    if (argc != 4) return fail("usage: IMAGE STATES.bin OUT.bin REPORT.txt, got", cmdline, MPS2_EXIT_USAGE);

    fin = mps2_open(argv[1], MPS2_OPEN_RB);
    if (fin < 0) return fail("cannot open state file", argv[1], MPS2_EXIT_OPEN);
    size = mps2_flen(fin);
    if (size <= 0 || (unsigned long)size % row_bytes != 0)
        return fail("state file is empty or not a whole number of rows:", argv[1], MPS2_EXIT_FORMAT);
    n = (long)((unsigned long)size / row_bytes);
    fout = mps2_open(argv[2], MPS2_OPEN_WB);
    if (fout < 0) return fail("cannot write", argv[2], MPS2_EXIT_OPEN);

    mps2_timer_start();
    calib = calibration_ticks();
    pvfc_params_default(&par);
    for (done = 0; done < n; done += m) {
        m = n - done < PVFC_CHUNK ? n - done : PVFC_CHUNK;
        if (mps2_read(fin, rows, (unsigned long)m * row_bytes) != (unsigned long)m * row_bytes)
            return fail("short read from", argv[1], MPS2_EXIT_IO);
        for (k = 0; k < m; ++k) {
            const double *row = rows + k * PVFC_STATE_WIDTH;
            for (i = 0; i < PVFC_NQ; ++i) {
                q[k][i] = (pvfc_real)row[i];
                dq[k][i] = (pvfc_real)row[PVFC_NQ + i];
            }
        }
        if (done == 0) (void)pvfc_init(&st, &par, q[0], dq[0]);
        step_ticks += timed_steps(&st, &par, m);
        loop_ticks += timed_empty_loop(m);
        ++chunks;
        for (k = 0; k < m; ++k) {
            double *r = result + k * PVFC_RESULT_WIDTH;
            for (i = 0; i < PVFC_NT; ++i) r[i] = (double)outs[k].T[i];
            for (i = 0; i < PVFC_NQ; ++i) r[PVFC_NT + i] = (double)outs[k].tau[i];
            r[PVFC_NT + PVFC_NQ] = (double)outs[k].gamma;
            r[PVFC_NT + PVFC_NQ + 1] = (double)outs[k].status;
            seen |= outs[k].status;
        }
        if (mps2_write(fout, result, (unsigned long)m * result_bytes) != (unsigned long)m * result_bytes)
            return fail("short write to", argv[2], MPS2_EXIT_IO);
    }
    (void)mps2_close(fin);
    if (mps2_close(fout) != 0) return fail("cannot close", argv[2], MPS2_EXIT_IO);

    put_field("samples", (unsigned long long)n);
    put_field("chunks", chunks);
    put_field("step_ticks", step_ticks);
    put_field("loop_ticks", loop_ticks);
    put_field("timer_hz", MPS2_TIMER_HZ);
    put_field("calibration_loops", CALIBRATION_LOOPS);
    put_field("calibration_ticks", calib);
    put_field("status_seen", seen);
    put_field("real_bytes", sizeof(pvfc_real));
    put_text("\n");
    frep = mps2_open(argv[3], MPS2_OPEN_WB);
    if (frep < 0) return fail("cannot write", argv[3], MPS2_EXIT_OPEN);
    if (mps2_write(frep, line, line_len) != line_len || mps2_close(frep) != 0)
        return fail("short write to", argv[3], MPS2_EXIT_IO);
    return MPS2_EXIT_OK;
}
