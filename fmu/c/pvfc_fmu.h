/*
 * pvfc FMU core: the FMI-version-independent part of every pvfc FMU.
 *
 * Hand-written and shared by all robots (in the style of the Modelica Reference-FMUs):
 * fmi2Functions.c and fmi3Functions.c translate the FMI API onto these functions; the
 * generated "model.h" / "model.c" of each FMU supply the variable table, the ModelData
 * struct and the hooks (defaults, initialize, evaluate, do_step, after_set, check_state).
 *
 * Everything an FMU state snapshot has to cover lives in InstanceState, which holds no
 * pointers: get/set/serialize FMU state are plain copies of it.
 *
 * Symbols: every function and table below is internal to the FMU binary (hidden visibility where the
 * compiler has it) and carries the FMU's own prefix (PF_SYM, defined by model.h from the model
 * identifier), so that two pvfc FMUs live side by side in one process, even when one is loaded with
 * RTLD_GLOBAL, and their sources link into one program (the fmi3* entry points then with
 * FMI3_FUNCTION_PREFIX, as the FMI standard provides). Only the fmi2* / fmi3* functions are exported.
 */
#ifndef PVFC_FMU_H
#define PVFC_FMU_H

#include <stddef.h>
#include "model.h"

#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#define PF_INTERNAL __attribute__((visibility("hidden")))
#else
#define PF_INTERNAL
#endif

/* the FMU's own names for the shared symbols (PF_SYM pastes the prefix; its argument is not expanded) */
#define pf_log_category_names PF_SYM(pf_log_category_names)
#define model_variables PF_SYM(model_variables)
#define model_defaults PF_SYM(model_defaults)
#define model_initialize PF_SYM(model_initialize)
#define model_evaluate PF_SYM(model_evaluate)
#define model_do_step PF_SYM(model_do_step)
#define model_after_set PF_SYM(model_after_set)
#define model_check_state PF_SYM(model_check_state)
#define model_state_restored PF_SYM(model_state_restored)
#define pf_log PF_SYM(pf_log)
#define pf_init_instance PF_SYM(pf_init_instance)
#define pf_set_debug_logging PF_SYM(pf_set_debug_logging)
#define pf_check_mode PF_SYM(pf_check_mode)
#define pf_get_real PF_SYM(pf_get_real)
#define pf_get_int PF_SYM(pf_get_int)
#define pf_set_real PF_SYM(pf_set_real)
#define pf_set_int PF_SYM(pf_set_int)
#define pf_refuse_type PF_SYM(pf_refuse_type)
#define pf_enter_init PF_SYM(pf_enter_init)
#define pf_exit_init PF_SYM(pf_exit_init)
#define pf_do_step PF_SYM(pf_do_step)
#define pf_terminate PF_SYM(pf_terminate)
#define pf_reset PF_SYM(pf_reset)
#define pf_serialized_size PF_SYM(pf_serialized_size)
#define pf_serialize PF_SYM(pf_serialize)
#define pf_check_state PF_SYM(pf_check_state)
#define pf_restore_state PF_SYM(pf_restore_state)
#define pf_deserialize PF_SYM(pf_deserialize)

/* Same numbering as fmi2Status and fmi3Status (OK .. Fatal). */
typedef enum { PF_OK = 0, PF_WARNING = 1, PF_DISCARD = 2, PF_ERROR = 3, PF_FATAL = 4 } PfStatus;

/* VT_ENUMERATION: an int in ModelData; FMI 2 reads and writes it with the Integer functions, FMI 3 with
 * the Int64 ones. */
typedef enum { VT_REAL, VT_INTEGER, VT_BOOLEAN, VT_ENUMERATION } VarType;
typedef enum { CA_INDEPENDENT, CA_PARAMETER, CA_INPUT, CA_OUTPUT } Causality;
typedef enum { VA_FIXED, VA_TUNABLE, VA_DISCRETE, VA_CONTINUOUS } Variability;

/* One scalar FMU variable; its value lives at `offset` in ModelData (double for VT_REAL, int else). */
typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    Variability variability;
    size_t offset;
    int has_range;     /* values outside [min, max] (the modelDescription's) are refused */
    double min, max;
} VariableInfo;

/* Modes as bits, so a call can name the set of modes it is allowed in. */
typedef enum {
    MODE_INSTANTIATED = 1, MODE_INIT = 2, MODE_STEP = 4, MODE_TERMINATED = 8, MODE_ERROR = 16
} Mode;
#define MODE_ANY (MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_TERMINATED | MODE_ERROR)

/* Log categories, in the order of <LogCategories> in modelDescription.xml. */
typedef enum { LOG_EVENTS = 0, LOG_STATUS_WARNING = 1, LOG_STATUS_ERROR = 2, LOG_N_CATEGORIES = 3 } LogCategory;
PF_INTERNAL extern const char *const pf_log_category_names[LOG_N_CATEGORIES];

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
    int enum_as_integer;           /* FMI 2: Enumeration variables through the Integer functions */
    InstanceState s;
} ModelInstance;

/* ---- supplied by the generated model.c ------------------------------------------------ */
PF_INTERNAL extern const VariableInfo model_variables[N_VARIABLES];  /* index == value reference */
PF_INTERNAL void model_defaults(ModelData *d);
/* Start values -> internal state (flywheel, plant state); runs at exitInitializationMode (fn: its name;
 * a failure is then logged as an error) and for reads during initialization mode (fn NULL), so it must
 * only depend on inputs and parameters. PF_ERROR: the model cannot start from these values. */
PF_INTERNAL PfStatus model_initialize(struct ModelInstance *inst, const char *fn);
/* Outputs from inputs, parameters and state; must not change the state. */
PF_INTERNAL void model_evaluate(struct ModelInstance *inst);
/* Advance over one communication step h > 0 with the inputs held. */
PF_INTERNAL PfStatus model_do_step(struct ModelInstance *inst, double h);
/* A variable was just set (broadcasts per-cable limits, for instance). */
PF_INTERNAL void model_after_set(struct ModelInstance *inst, const VariableInfo *v);
/* A restored ModelData must be one this model can reach in this mode (MODE_*; initialized: exitInitializationMode
 * has run): PF_ERROR, with a message naming the field, if not. */
PF_INTERNAL PfStatus model_check_state(struct ModelInstance *inst, const char *fn, const ModelData *d,
                                       unsigned int mode, int initialized);
/* A checked state was just made the instance's (fmi2SetFMUstate, fmi3SetFMUState): rebuild what the model
 * caches from it rather than trust the bytes (the controller's parameter checks). */
PF_INTERNAL void model_state_restored(struct ModelInstance *inst);

/* ---- shared implementation (pvfc_fmu.c) ----------------------------------------------- */
PF_INTERNAL void pf_log(ModelInstance *inst, PfStatus status, LogCategory cat, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
PF_INTERNAL void pf_init_instance(ModelInstance *inst, const char *name, int logging_on);
PF_INTERNAL void pf_set_debug_logging(ModelInstance *inst, const char *fn, int logging_on, size_t n,
                                      const char *const categories[], PfStatus *status);
PF_INTERNAL PfStatus pf_check_mode(ModelInstance *inst, const char *fn, unsigned int allowed);

/* Getters and setters: `type` is the FMI type the call asks for (FMI 2 Integer: VT_INTEGER, which also
 * reaches Enumeration variables when inst->enum_as_integer; FMI 3 Int64: VT_ENUMERATION). */
PF_INTERNAL PfStatus pf_get_real(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n,
                                 double values[]);
PF_INTERNAL PfStatus pf_get_int(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                                int values[]);
PF_INTERNAL PfStatus pf_set_real(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n,
                                 const double values[]);
PF_INTERNAL PfStatus pf_set_int(ModelInstance *inst, const char *fn, VarType type, const unsigned int vr[], size_t n,
                                const int values[]);
PF_INTERNAL PfStatus pf_refuse_type(ModelInstance *inst, const char *fn, const unsigned int vr[], size_t n);

PF_INTERNAL PfStatus pf_enter_init(ModelInstance *inst, const char *fn, double start_time);
PF_INTERNAL PfStatus pf_exit_init(ModelInstance *inst, const char *fn);
PF_INTERNAL PfStatus pf_do_step(ModelInstance *inst, const char *fn, double t, double h);
PF_INTERNAL PfStatus pf_terminate(ModelInstance *inst, const char *fn);
PF_INTERNAL void pf_reset(ModelInstance *inst);

/* Serialized state: a header (magic, token, size), InstanceState, and a checksum over both. */
PF_INTERNAL size_t pf_serialized_size(void);
PF_INTERNAL void pf_serialize(const InstanceState *st, unsigned char *buf);
PF_INTERNAL PfStatus pf_check_state(ModelInstance *inst, const char *fn, const InstanceState *st);
/* Make a checked state the instance's: its outputs are recomputed from it at the next read, never served from
 * the bytes, and what the model caches is rebuilt (model_state_restored). */
PF_INTERNAL void pf_restore_state(ModelInstance *inst, const InstanceState *st);
PF_INTERNAL PfStatus pf_deserialize(ModelInstance *inst, const char *fn, const unsigned char *buf, size_t size,
                                    InstanceState *out);

#endif /* PVFC_FMU_H */
