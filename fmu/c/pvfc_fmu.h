/*
 * pvfc FMU core: the FMI-version-independent part of every pvfc FMU.
 *
 * Hand-written and shared by all robots (in the style of the Modelica Reference-FMUs):
 * fmi2Functions.c and fmi3Functions.c translate the FMI API onto these functions; the
 * generated "model.h" / "model.c" of each FMU supply the variable table, the ModelData
 * struct and four hooks (defaults, initialize, evaluate, do_step).
 *
 * Everything an FMU state snapshot has to cover lives in InstanceState, which holds no
 * pointers: get/set/serialize FMU state are plain copies of it.
 */
#ifndef PVFC_FMU_H
#define PVFC_FMU_H

#include <stddef.h>
#include "model.h"

/* Same numbering as fmi2Status and fmi3Status (OK .. Fatal). */
typedef enum { PF_OK = 0, PF_WARNING = 1, PF_DISCARD = 2, PF_ERROR = 3, PF_FATAL = 4 } PfStatus;

typedef enum { VT_REAL, VT_INTEGER, VT_BOOLEAN } VarType;
typedef enum { CA_INDEPENDENT, CA_PARAMETER, CA_INPUT, CA_OUTPUT } Causality;
typedef enum { VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS } Variability;

/* One scalar FMU variable; its value lives at `offset` in ModelData (double for VT_REAL, int else). */
typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    Variability variability;
    size_t offset;
    int has_range;     /* integers: values outside [min, max] are refused */
    double min, max;
} VariableInfo;

/* Modes as bits, so a call can name the set of modes it is allowed in. */
typedef enum {
    MODE_INSTANTIATED = 1, MODE_INIT = 2, MODE_STEP = 4, MODE_TERMINATED = 8, MODE_ERROR = 16
} Mode;
#define MODE_ANY (MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_TERMINATED | MODE_ERROR)

/* Log categories, in the order of <LogCategories> in modelDescription.xml. */
typedef enum { LOG_EVENTS = 0, LOG_STATUS_WARNING = 1, LOG_STATUS_ERROR = 2, LOG_N_CATEGORIES = 3 } LogCategory;
extern const char *const pf_log_category_names[LOG_N_CATEGORIES];

/* The part of an instance that an FMU state snapshot saves and restores. */
typedef struct {
    unsigned int mode;
    double time;
    int dirty;          /* outputs must be recomputed before the next read */
    int initialized;    /* exitInitializationMode has run (since the last reset) */
    ModelData data;
} InstanceState;

struct ModelInstance;
/* Hands a formatted message to the importer's callback (set by the FMI 2 / FMI 3 layer). */
typedef void (*PfForward)(struct ModelInstance *inst, PfStatus status, const char *category,
                          const char *message);

typedef struct ModelInstance {
    char name[128];
    PfForward forward;
    void *env;                     /* FMI 2 callback functions or FMI 3 instance environment */
    void (*log_fn)(void);          /* FMI 3 logMessage callback (cast back before the call) */
    int logging_on;
    int log_categories[LOG_N_CATEGORIES];
    InstanceState s;
} ModelInstance;

/* ---- supplied by the generated model.c ------------------------------------------------ */
extern const VariableInfo model_variables[N_VARIABLES];  /* index == value reference */
void model_defaults(ModelData *d);
/* Start values -> internal state (flywheel, plant state); runs at exitInitializationMode and
 * for reads during initialization mode, so it must only depend on inputs and parameters. */
void model_initialize(ModelInstance *inst);
/* Outputs from inputs, parameters and state; must not change the state. */
void model_evaluate(ModelInstance *inst);
/* Advance over one communication step h > 0 with the inputs held. */
PfStatus model_do_step(ModelInstance *inst, double h);
/* A variable was just set (broadcasts per-cable limits, for instance). */
void model_after_set(ModelInstance *inst, const VariableInfo *v);

/* ---- shared implementation (pvfc_fmu.c) ----------------------------------------------- */
void pf_log(ModelInstance *inst, PfStatus status, LogCategory cat, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
void pf_init_instance(ModelInstance *inst, const char *name, int logging_on);
void pf_set_debug_logging(ModelInstance *inst, const char *fn, int logging_on, size_t n,
                          const char *const categories[], PfStatus *status);
PfStatus pf_check_mode(ModelInstance *inst, const char *fn, unsigned int allowed);

PfStatus pf_get_real(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n, double values[]);
PfStatus pf_get_int(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                    int values[]);
PfStatus pf_set_real(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n,
                     const double values[]);
PfStatus pf_set_int(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                    const int values[]);
PfStatus pf_refuse_type(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n);

PfStatus pf_enter_init(ModelInstance *inst, const char *fn, double start_time);
PfStatus pf_exit_init(ModelInstance *inst, const char *fn);
PfStatus pf_do_step(ModelInstance *inst, const char *fn, double t, double h);
PfStatus pf_terminate(ModelInstance *inst, const char *fn);
void pf_reset(ModelInstance *inst);

/* Serialized state: a header (magic, size, token) followed by InstanceState. */
size_t pf_serialized_size(void);
void pf_serialize(const InstanceState *st, unsigned char *buf);
PfStatus pf_check_state(ModelInstance *inst, const char *fn, const InstanceState *st);
PfStatus pf_deserialize(ModelInstance *inst, const char *fn, const unsigned char *buf, size_t size,
                        InstanceState *out);

#endif /* PVFC_FMU_H */
