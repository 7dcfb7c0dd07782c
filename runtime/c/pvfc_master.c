/* The verification bench's co-simulation master loop in C (runtime/cloop.py drives it chunk by chunk).
 *
 * Order per sample k at t_k = k h: the sensors read the plant's true state x = [q; dq]; the controller
 * (the generated C API, or an FMI 2 Co-Simulation FMU through its function pointers) gets the measured
 * state and gives the tensions for [t_k, t_k + h]; the sample is recorded; the actuators turn the
 * command into the applied tension; the plant (CasADi RK4) advances over [t_k, t_k + h]; an FMU is then
 * stepped (fmi2DoStep). The derived signals of the sample (end-effector position, energies, field, path
 * distance) come from a CasADi Function of the plant library, at the true state.
 * Python does the same with one ctypes call per function and sample; this loop is the same order
 * without the per-call overhead, so a 3600-s run at 1 kHz takes seconds, not minutes.
 */
#include <stddef.h>
#include <string.h>

#include "pvfc_io.h"

typedef void (*pm_fn)(void);  /* any entry point; called through its version's type */
typedef int (*pm_casadi_fn)(const double **arg, double **res, int *iw, double *w, int mem);
typedef unsigned int (*pm_step_fn)(void *st, const void *par, const double *q, const double *dq, double h,
                                   void *out);
typedef int (*pm_fmi2_set_real)(void *c, const unsigned int *vr, size_t n, const double *value);
typedef int (*pm_fmi2_get_real)(void *c, const unsigned int *vr, size_t n, double *value);
typedef int (*pm_fmi2_get_integer)(void *c, const unsigned int *vr, size_t n, int *value);
typedef int (*pm_fmi2_do_step)(void *c, double t, double h, int no_prior);
typedef int (*pm_fmi3_set_float64)(void *c, const unsigned int *vr, size_t n, const double *value, size_t nv);
typedef int (*pm_fmi3_get_float64)(void *c, const unsigned int *vr, size_t n, double *value, size_t nv);
typedef int (*pm_fmi3_get_int32)(void *c, const unsigned int *vr, size_t n, int *value, size_t nv);
typedef int (*pm_fmi3_do_step)(void *c, double t, double h, _Bool no_prior, _Bool *event, _Bool *terminate,
                               _Bool *early_return, double *last_time);

#define PM_MAX_X (2 * PVFC_IO_MAX_NQ)
#define PM_MAX_ARG 8
#define PM_KIND_C 0
#define PM_KIND_FMI2 1
#define PM_KIND_FMI3 2

typedef struct {
    int nq, nt;
    double h;
    /* plant */
    pm_casadi_fn plant;        /* (q, dq, T, h, wall) -> (q_next, dq_next) */
    int *plant_iw;
    double *plant_w;
    const double *wall;
    /* signals at the true state: (q, dq, p, wall) -> (x[n_pos], E_robot, E_wall, V[nq], d) */
    pm_casadi_fn signals;
    int *signals_iw;
    double *signals_w;
    const double *p;
    int n_sig;                 /* doubles per signal record: n_pos + 1 + 1 + nq + 1 */
    int n_pos;                 /* entries of the task point's position: 2 (planar robot) or 3 (spatial) */
    /* controller */
    int kind;
    pm_step_fn step;           /* kind C: <robot>_pvfc_step */
    void *st;
    const void *par;
    void *out;                 /* kind C: the output struct, T first */
    size_t out_size;
    void *component;           /* kinds FMI2, FMI3: the entry points of that version */
    pm_fn set_real;
    pm_fn get_real;
    pm_fn get_integer;
    pm_fn do_step;
    const unsigned int *vr_in;   /* q1..qm, dq1..dqm */
    const unsigned int *vr_out;  /* real outputs, T1..Tn first */
    size_t n_out;
    const unsigned int *vr_status;
    double *fmi_out;
    /* sensing and actuation; NULL: ideal */
    pvfc_io *io;
    /* state between chunks */
    double x[PM_MAX_X];
    double x_meas0[PM_MAX_X];  /* the measurement the controller was initialised with: sample 0's */
    int have_meas0;
    long k;                    /* next sample index */
    long failed_at;            /* sample of a failed FMI call or plant evaluation, -1 */
    int failed_status;
} pm_loop;

/* Records, one row per sample (NULL to skip): rec_x 2 nq doubles (true state), rec_xm 2 nq (measured),
 * rec_out out_size bytes (kind C) or n_out doubles (an FMU), rec_status one int (an FMU),
 * rec_sig n_sig doubles. */
typedef struct {
    double *x, *xm, *sig;
    unsigned char *out;
    int *status;
} pm_records;

static int pm_fail(pm_loop *L, int status) {
    L->failed_at = L->k;
    L->failed_status = status;
    return status ? status : -1;
}

static int pm_sample(pm_loop *L, const pm_records *r, long row, double *x_meas, const double **T_cmd) {
    const int nq = L->nq, nx = 2 * L->nq;
    const double *arg[PM_MAX_ARG];
    double *res[PM_MAX_ARG];
    if (L->have_meas0) {
        memcpy(x_meas, L->x_meas0, sizeof(double) * (size_t)nx);
        L->have_meas0 = 0;
    } else if (L->io) {
        pvfc_io_sense(L->io, L->x, x_meas);
    } else {
        memcpy(x_meas, L->x, sizeof(double) * (size_t)nx);
    }
    if (L->kind == PM_KIND_C) {
        L->step(L->st, L->par, x_meas, x_meas + nq, L->h, L->out);
        *T_cmd = (const double *)L->out;
        if (r->out) memcpy(r->out + (size_t)row * L->out_size, L->out, L->out_size);
    } else {
        int s, s2, s3, status = 0;
        if (L->kind == PM_KIND_FMI2) {
            s = ((pm_fmi2_set_real)L->set_real)(L->component, L->vr_in, (size_t)nx, x_meas);
            s2 = ((pm_fmi2_get_real)L->get_real)(L->component, L->vr_out, L->n_out, L->fmi_out);
            s3 = ((pm_fmi2_get_integer)L->get_integer)(L->component, L->vr_status, 1, &status);
        } else {
            s = ((pm_fmi3_set_float64)L->set_real)(L->component, L->vr_in, (size_t)nx, x_meas, (size_t)nx);
            s2 = ((pm_fmi3_get_float64)L->get_real)(L->component, L->vr_out, L->n_out, L->fmi_out, L->n_out);
            s3 = ((pm_fmi3_get_int32)L->get_integer)(L->component, L->vr_status, 1, &status, 1);
        }
        if (s > 1 || s2 > 1 || s3 > 1) return pm_fail(L, s > 1 ? s : (s2 > 1 ? s2 : s3));
        *T_cmd = L->fmi_out;
        if (r->out) memcpy(r->out + (size_t)row * L->n_out * sizeof(double), L->fmi_out, L->n_out * sizeof(double));
        if (r->status) r->status[row] = status;
    }
    if (r->x) memcpy(r->x + (size_t)row * (size_t)nx, L->x, sizeof(double) * (size_t)nx);
    if (r->xm) memcpy(r->xm + (size_t)row * (size_t)nx, x_meas, sizeof(double) * (size_t)nx);
    if (r->sig) {
        double *sig = r->sig + (size_t)row * (size_t)L->n_sig;
        arg[0] = L->x; arg[1] = L->x + nq; arg[2] = L->p; arg[3] = L->wall;
        const int np = L->n_pos;
        res[0] = sig; res[1] = sig + np; res[2] = sig + np + 1; res[3] = sig + np + 2; res[4] = sig + np + 2 + nq;
        if (L->signals(arg, res, L->signals_iw, L->signals_w, 0)) return pm_fail(L, -2);
    }
    return 0;
}

/* Samples k .. k + n - 1. Each is followed by its period (plant, then an FMU's doStep) unless `last` is
 * set and it is the chunk's final sample: the run's closing sample records the state at the final time. */
int pm_run(pm_loop *L, const pm_records *r, long n, int last) {
    const int nq = L->nq, nx = 2 * L->nq;
    double x_meas[PM_MAX_X], x_next[PM_MAX_X], T_app[PVFC_IO_MAX_NT];
    const double *arg[PM_MAX_ARG];
    double *res[PM_MAX_ARG];
    long row;
    for (row = 0; row < n; ++row) {
        const double *T_cmd = NULL;
        const double t = (double)L->k * L->h;
        int s = pm_sample(L, r, row, x_meas, &T_cmd);
        if (s) return s;
        if (last && row == n - 1) break;
        if (L->io) {
            pvfc_io_actuate(L->io, T_cmd, T_app);
        } else {
            memcpy(T_app, T_cmd, sizeof(double) * (size_t)L->nt);
        }
        arg[0] = L->x; arg[1] = L->x + nq; arg[2] = T_app; arg[3] = &L->h; arg[4] = L->wall;
        res[0] = x_next; res[1] = x_next + nq;
        if (L->plant(arg, res, L->plant_iw, L->plant_w, 0)) return pm_fail(L, -3);
        memcpy(L->x, x_next, sizeof(double) * (size_t)nx);
        if (L->kind == PM_KIND_FMI2) {
            int sd = ((pm_fmi2_do_step)L->do_step)(L->component, t, L->h, 1);
            if (sd > 1) return pm_fail(L, sd);
        } else if (L->kind == PM_KIND_FMI3) {
            _Bool event = 0, terminate = 0, early = 0;
            double last = 0.0;
            int sd = ((pm_fmi3_do_step)L->do_step)(L->component, t, L->h, 1, &event, &terminate, &early, &last);
            if (sd > 1 || terminate) return pm_fail(L, sd > 1 ? sd : 4);
        }
        L->k += 1;
    }
    return 0;
}
