/*
 * pvfc FMU core: state machine, get/set by value reference, doStep, logging, FMU state.
 * Hand-written, shared by every pvfc FMU; see pvfc_fmu.h.
 *
 * Misuse never crashes and never half-applies a call: every argument is checked first,
 * the call is refused with PF_ERROR and a logged message that names the function, the
 * value reference and the reason, and the instance is left as it was.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "pvfc_fmu.h"

const char *const pf_log_category_names[LOG_N_CATEGORIES] = {"logEvents", "logStatusWarning", "logStatusError"};

static const char *const mode_names[] = {"instantiated", "initialization mode", "step mode", "terminated",
                                         "error"};

static const char *mode_name(unsigned int mode) {
    unsigned int i;
    for (i = 0; i < 5; ++i) {
        if (mode == (1u << i)) return mode_names[i];
    }
    return "unknown";
}

void pf_log(ModelInstance *inst, PfStatus status, LogCategory cat, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!inst || !inst->forward) return;
    /* Errors always reach the importer; the categories filter the rest. */
    if (status < PF_ERROR && !(inst->logging_on && inst->log_categories[cat])) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->forward(inst, status, pf_log_category_names[cat], buf);
}

void pf_init_instance(ModelInstance *inst, const char *name, int logging_on) {
    int i;
    memset(inst, 0, sizeof *inst);
    strncpy(inst->name, name ? name : "", sizeof inst->name - 1);
    inst->logging_on = logging_on;
    for (i = 0; i < LOG_N_CATEGORIES; ++i) inst->log_categories[i] = 1;
    pf_reset(inst);
}

static int category_index(const char *name) {
    int c;
    for (c = 0; c < LOG_N_CATEGORIES; ++c) {
        if (name && strcmp(name, pf_log_category_names[c]) == 0) return c;
    }
    return -1;
}

void pf_set_debug_logging(ModelInstance *inst, const char *fn, int logging_on, size_t n,
                          const char *const categories[], PfStatus *status) {
    size_t i;
    int c;
    *status = PF_OK;
    if (n > 0 && !categories) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: categories is NULL but nCategories = %lu", fn,
               (unsigned long)n);
        *status = PF_ERROR;
        return;
    }
    for (i = 0; i < n; ++i) {  /* all names first: a refused call changes nothing */
        if (category_index(categories[i]) < 0) {
            pf_log(inst, PF_ERROR, LOG_STATUS_ERROR,
                   "%s: unknown log category \"%s\" (known: logEvents, logStatusWarning, "
                   "logStatusError)", fn, categories[i] ? categories[i] : "(null)");
            *status = PF_ERROR;
            return;
        }
    }
    inst->logging_on = logging_on;
    for (c = 0; c < LOG_N_CATEGORIES; ++c) inst->log_categories[c] = n == 0;
    for (i = 0; i < n; ++i) inst->log_categories[category_index(categories[i])] = 1;
}

PfStatus pf_check_mode(ModelInstance *inst, const char *fn, unsigned int allowed) {
    if (inst->s.mode & allowed) return PF_OK;
    pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: not allowed in %s", fn, mode_name(inst->s.mode));
    return PF_ERROR;
}

static double *real_at(ModelInstance *inst, const VariableInfo *v) {
    return (double *)((char *)&inst->s.data + v->offset);
}

static int *int_at(ModelInstance *inst, const VariableInfo *v) {
    return (int *)((char *)&inst->s.data + v->offset);
}

static const char *type_name(VarType t) {
    switch (t) {
    case VT_REAL: return "Real/Float64";
    case VT_INTEGER: return "Integer/Int32";
    case VT_BOOLEAN: return "Boolean";
    default: return "Enumeration (FMI 2: Integer, FMI 3: Int64)";
    }
}

static int type_matches(const ModelInstance *inst, VarType have, VarType want) {
    return have == want || (want == VT_INTEGER && have == VT_ENUMERATION && inst->enum_as_integer);
}

/* Look up vr and check that it has the type the caller asked for. */
static const VariableInfo *lookup(ModelInstance *inst, const char *fn, unsigned int vr, VarType type) {
    const VariableInfo *v;
    if (vr >= N_VARIABLES) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: unknown value reference %u (this FMU has 0..%d)", fn, vr,
               N_VARIABLES - 1);
        return NULL;
    }
    v = &model_variables[vr];
    if (!type_matches(inst, v->type, type)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: variable %s (value reference %u) is %s, not %s", fn,
               v->name, vr, type_name(v->type), type_name(type));
        return NULL;
    }
    return v;
}

static PfStatus check_array(ModelInstance *inst, const char *fn, const void *vr, size_t n, const void *values) {
    if (n > 0 && (!vr || !values)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: NULL value reference or value array", fn);
        return PF_ERROR;
    }
    return PF_OK;
}

#define GET_MODES (MODE_INIT | MODE_STEP | MODE_TERMINATED | MODE_ERROR)

static void refresh(ModelInstance *inst) {
    if (!inst->s.dirty) return;
    if (!inst->s.initialized) (void)model_initialize(inst, NULL);  /* initialization mode: what exit would give */
    model_evaluate(inst);
    inst->s.dirty = 0;
}

static PfStatus get_checks(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                           const void *values) {
    size_t i;
    if (pf_check_mode(inst, fn, GET_MODES) != PF_OK) return PF_ERROR;
    if (check_array(inst, fn, vr, n, values) != PF_OK) return PF_ERROR;
    for (i = 0; i < n; ++i) {
        if (!lookup(inst, fn, vr[i], type)) return PF_ERROR;
    }
    return PF_OK;
}

PfStatus pf_get_real(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n, double values[]) {
    size_t i;
    if (get_checks(inst, fn, VT_REAL, vr, n, values) != PF_OK) return PF_ERROR;
    refresh(inst);
    for (i = 0; i < n; ++i) {
        const VariableInfo *v = &model_variables[vr[i]];
        values[i] = v->causality == CA_INDEPENDENT ? inst->s.time : *real_at(inst, v);
    }
    return PF_OK;
}

PfStatus pf_get_int(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                    int values[]) {
    size_t i;
    if (get_checks(inst, fn, type, vr, n, values) != PF_OK) return PF_ERROR;
    refresh(inst);
    for (i = 0; i < n; ++i) values[i] = *int_at(inst, &model_variables[vr[i]]);
    return PF_OK;
}

PfStatus pf_refuse_type(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n) {
    if (n == 0) return PF_OK;
    if (vr && vr[0] < N_VARIABLES) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: variable %s (value reference %u) is %s; this FMU has no "
               "variables of this type", fn, model_variables[vr[0]].name, vr[0],
               type_name(model_variables[vr[0]].type));
    } else {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: this FMU has no variables of this type", fn);
    }
    return PF_ERROR;
}

/* May v be set in the current mode? */
static PfStatus settable(ModelInstance *inst, const char *fn, const VariableInfo *v, unsigned int vr) {
    unsigned int allowed;
    if (v->causality == CA_OUTPUT || v->causality == CA_INDEPENDENT) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: variable %s (value reference %u) is %s and cannot be set",
               fn, v->name, vr, v->causality == CA_OUTPUT ? "an output" : "the independent variable");
        return PF_ERROR;
    }
    if (v->causality == CA_INPUT || v->variability == VA_TUNABLE) {
        allowed = MODE_INSTANTIATED | MODE_INIT | MODE_STEP;
    } else {
        allowed = MODE_INSTANTIATED | MODE_INIT;
    }
    if (!(inst->s.mode & allowed)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: %s %s (value reference %u) cannot be set in %s", fn,
               v->causality == CA_INPUT ? "input" : (v->variability == VA_FIXED ? "fixed parameter" : "parameter"),
               v->name, vr, mode_name(inst->s.mode));
        return PF_ERROR;
    }
    return PF_OK;
}

PfStatus pf_set_real(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n,
                     const double values[]) {
    size_t i;
    PfStatus status = PF_OK;
    if (pf_check_mode(inst, fn, MODE_INSTANTIATED | MODE_INIT | MODE_STEP) != PF_OK) return PF_ERROR;
    if (check_array(inst, fn, vr, n, values) != PF_OK) return PF_ERROR;
    for (i = 0; i < n; ++i) {
        const VariableInfo *v = lookup(inst, fn, vr[i], VT_REAL);
        if (!v || settable(inst, fn, v, vr[i]) != PF_OK) return PF_ERROR;
        if (!isfinite(values[i]) && v->causality == CA_PARAMETER) {
            pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: parameter %s (value reference %u) must be finite, got %g",
                   fn, v->name, vr[i], values[i]);
            return PF_ERROR;
        }
        if (v->has_range && v->causality == CA_PARAMETER && !(values[i] >= v->min && values[i] <= v->max)) {
            pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: parameter %s (value reference %u) must be in [%g, %g], "
                   "got %g", fn, v->name, vr[i], v->min, v->max, values[i]);
            return PF_ERROR;
        }
    }
    for (i = 0; i < n; ++i) {
        const VariableInfo *v = &model_variables[vr[i]];
        if (!isfinite(values[i])) {
            /* Accepted on purpose: the model answers a bad sample with its safe reaction. */
            pf_log(inst, PF_WARNING, LOG_STATUS_WARNING, "%s: input %s (value reference %u) = %g is not finite",
                   fn, v->name, vr[i], values[i]);
            status = PF_WARNING;
        }
        *real_at(inst, v) = values[i];
        model_after_set(inst, v);
    }
    if (n > 0) inst->s.dirty = 1;
    return status;
}

PfStatus pf_set_int(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                    const int values[]) {
    size_t i;
    if (pf_check_mode(inst, fn, MODE_INSTANTIATED | MODE_INIT | MODE_STEP) != PF_OK) return PF_ERROR;
    if (check_array(inst, fn, vr, n, values) != PF_OK) return PF_ERROR;
    for (i = 0; i < n; ++i) {
        const VariableInfo *v = lookup(inst, fn, vr[i], type);
        if (!v || settable(inst, fn, v, vr[i]) != PF_OK) return PF_ERROR;
        if (v->has_range && (values[i] < v->min || values[i] > v->max)) {
            pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: %s (value reference %u) must be in [%g, %g], got %d", fn,
                   v->name, vr[i], v->min, v->max, values[i]);
            return PF_ERROR;
        }
    }
    for (i = 0; i < n; ++i) {
        const VariableInfo *v = &model_variables[vr[i]];
        *int_at(inst, v) = type == VT_BOOLEAN ? (values[i] != 0) : values[i];
        model_after_set(inst, v);
    }
    if (n > 0) inst->s.dirty = 1;
    return PF_OK;
}

PfStatus pf_enter_init(ModelInstance *inst, const char *fn, double start_time) {
    if (pf_check_mode(inst, fn, MODE_INSTANTIATED) != PF_OK) return PF_ERROR;
    if (!isfinite(start_time)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: start time must be finite, got %g", fn, start_time);
        return PF_ERROR;
    }
    inst->s.time = start_time;
    inst->s.mode = MODE_INIT;
    inst->s.dirty = 1;
    return PF_OK;
}

PfStatus pf_exit_init(ModelInstance *inst, const char *fn) {
    PfStatus status;
    if (pf_check_mode(inst, fn, MODE_INIT) != PF_OK) return PF_ERROR;
    status = model_initialize(inst, fn);
    inst->s.initialized = 1;
    inst->s.dirty = 1;
    if (status >= PF_ERROR) {
        /* FMI: after Error only getters (to inspect), reset and free are allowed */
        inst->s.mode = MODE_ERROR;
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: initialization failed at t = %g; reset or free the instance",
               fn, inst->s.time);
        return PF_ERROR;
    }
    inst->s.mode = MODE_STEP;
    pf_log(inst, PF_OK, LOG_EVENTS, "%s: initialized at t = %g", fn, inst->s.time);
    return status;
}

PfStatus pf_do_step(ModelInstance *inst, const char *fn, double t, double h) {
    PfStatus status;
    double tol;
    if (pf_check_mode(inst, fn, MODE_STEP) != PF_OK) return PF_ERROR;
    if (!(isfinite(h) && h > 0.0)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: communication step size must be positive and finite, got %g",
               fn, h);
        return PF_ERROR;
    }
    tol = 1e-9 * (fabs(inst->s.time) > 1.0 ? fabs(inst->s.time) : 1.0);
    if (!(isfinite(t) && fabs(t - inst->s.time) <= tol)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: current communication point %.17g does not match the FMU "
               "time %.17g", fn, t, inst->s.time);
        return PF_ERROR;
    }
    if (!isfinite(t + h)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: the step would end at t + h = %g, which is not finite "
               "(t = %.17g, h = %.17g)", fn, t + h, t, h);
        return PF_ERROR;
    }
    status = model_do_step(inst, h);
    if (status <= PF_WARNING) {
        inst->s.time = t + h;
        inst->s.dirty = 1;
    }
    return status;
}

PfStatus pf_terminate(ModelInstance *inst, const char *fn) {
    /* FMI 2 and 3 allow terminate after the first step only (stepComplete / Step Mode) */
    if (pf_check_mode(inst, fn, MODE_STEP) != PF_OK) return PF_ERROR;
    inst->s.mode = MODE_TERMINATED;
    return PF_OK;
}

void pf_reset(ModelInstance *inst) {
    memset(&inst->s, 0, sizeof inst->s);
    model_defaults(&inst->s.data);
    inst->s.mode = MODE_INSTANTIATED;
    inst->s.time = 0.0;
    inst->s.dirty = 1;
    inst->s.initialized = 0;
}

/* ---- serialized FMU state ------------------------------------------------------------- */
/* Layout: SerialHeader, InstanceState, then a 64-bit FNV-1a checksum over both. A blob is accepted only when
 * the header names this FMU, every field is one the FMU can reach (pf_check_state, which names the field
 * that is not) and the checksum matches (the blob was not changed after serialization). */
#define PF_MAGIC "PVFCFMU2"
#define PF_TOKEN_LEN 64

typedef struct {
    char magic[8];
    char token[PF_TOKEN_LEN];
    unsigned long size;
} SerialHeader;

static uint64_t checksum(const unsigned char *p, size_t n) {
    uint64_t h = 14695981039346656037u;  /* FNV-1a, 64 bit */
    size_t i;
    for (i = 0; i < n; ++i) {
        h ^= p[i];
        h *= 1099511628211u;
    }
    return h;
}

static void put_u64(unsigned char *p, uint64_t x) {
    int i;
    for (i = 0; i < 8; ++i) p[i] = (unsigned char)(x >> (8 * i));
}

static uint64_t get_u64(const unsigned char *p) {
    uint64_t x = 0;
    int i;
    for (i = 7; i >= 0; --i) x = (x << 8) | p[i];
    return x;
}

#define PF_PAYLOAD (sizeof(SerialHeader) + sizeof(InstanceState))

size_t pf_serialized_size(void) { return PF_PAYLOAD + 8; }

void pf_serialize(const InstanceState *st, unsigned char *buf) {
    SerialHeader h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, PF_MAGIC, 8);
    strncpy(h.token, INSTANTIATION_TOKEN, PF_TOKEN_LEN - 1);
    h.size = (unsigned long)sizeof(InstanceState);
    memcpy(buf, &h, sizeof h);
    memcpy(buf + sizeof h, st, sizeof *st);
    put_u64(buf + PF_PAYLOAD, checksum(buf, PF_PAYLOAD));
}

PfStatus pf_deserialize(ModelInstance *inst, const char *fn, const unsigned char *buf, size_t size,
                        InstanceState *out) {
    SerialHeader h;
    InstanceState tmp;
    if (!buf) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serializedState is NULL", fn);
        return PF_ERROR;
    }
    if (size != pf_serialized_size()) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serialized state has %lu bytes, expected %lu", fn,
               (unsigned long)size, (unsigned long)pf_serialized_size());
        return PF_ERROR;
    }
    memcpy(&h, buf, sizeof h);
    h.token[PF_TOKEN_LEN - 1] = '\0';
    if (memcmp(h.magic, PF_MAGIC, 8) != 0 || strcmp(h.token, INSTANTIATION_TOKEN) != 0 ||
        h.size != (unsigned long)sizeof(InstanceState)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serialized state was not made by this FMU (%s)", fn,
               INSTANTIATION_TOKEN);
        return PF_ERROR;
    }
    memcpy(&tmp, buf + sizeof h, sizeof tmp);
    if (pf_check_state(inst, fn, &tmp) != PF_OK) return PF_ERROR;
    if (get_u64(buf + PF_PAYLOAD) != checksum(buf, PF_PAYLOAD)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serialized state is corrupt (checksum mismatch: it was "
               "changed after serialization)", fn);
        return PF_ERROR;
    }
    *out = tmp;
    return PF_OK;
}

/* A state from outside (a deserialized buffer, an FMU state pointer) must be one this FMU could have reached
 * itself: one mode, flags 0/1, a finite time, every parameter finite and in its range, Booleans 0/1, and
 * whatever the model checks (model_check_state: its internal state and cached outputs). Inputs may be
 * anything: a non-finite input is accepted (with a warning) and answered by the model. */
PfStatus pf_check_state(ModelInstance *inst, const char *fn, const InstanceState *st) {
    size_t i;
    const unsigned int m = st->mode;
    /* exitInitializationMode sets initialized and enters step mode; only step mode terminates */
    const int after_init = m == MODE_STEP || m == MODE_TERMINATED;
    if (!(m == MODE_INSTANTIATED || m == MODE_INIT || after_init) ||
        (st->dirty != 0 && st->dirty != 1) || st->initialized != after_init || !isfinite(st->time)) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serialized state is corrupt (mode %u (%s) with initialized = "
               "%d, time %g)", fn, m, mode_name(m), st->initialized, st->time);
        return PF_ERROR;
    }
    for (i = 1; i < N_VARIABLES; ++i) {
        const VariableInfo *v = &model_variables[i];
        const char *at = (const char *)&st->data + v->offset;
        if (v->causality != CA_PARAMETER) continue;
        if (v->type == VT_REAL) {
            double x;
            memcpy(&x, at, sizeof x);
            if (!isfinite(x) || (v->has_range && !(x >= v->min && x <= v->max))) {
                pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serialized state is corrupt (%s = %g)", fn, v->name, x);
                return PF_ERROR;
            }
        } else {
            int k;
            memcpy(&k, at, sizeof k);
            if ((v->has_range && (k < v->min || k > v->max)) || (v->type == VT_BOOLEAN && k != 0 && k != 1)) {
                pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: serialized state is corrupt (%s = %d)", fn, v->name, k);
                return PF_ERROR;
            }
        }
    }
    return model_check_state(inst, fn, &st->data, m, st->initialized);
}

void pf_restore_state(ModelInstance *inst, const InstanceState *st) {
    inst->s = *st;
    inst->s.dirty = 1;  /* a blob's cached outputs could be forged: the checksum protects against damage only */
    model_state_restored(inst);
}
