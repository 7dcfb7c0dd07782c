/*
 * FMI 2.0 Co-Simulation API of a pvfc FMU, on top of the shared core (pvfc_fmu.c).
 * Hand-written and robot-independent; compiled against the FMI 2 headers of the importer
 * (fmpy ships them). Model Exchange entry points exist only to answer with an error.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "pvfc_fmu.h"

#define INST ((ModelInstance *)c)
#define REQUIRE_INSTANCE() do { if (!c) return fmi2Error; } while (0)

/* The importer's callbacks are copied into the instance: FMI 2 leaves their lifetime open and some
 * importers pass a temporary struct. */
typedef struct {
    ModelInstance inst;  /* first, so the fmi2Component is both */
    fmi2CallbackFunctions cb;
} Instance2;

/* Memory comes from the importer only when it supplies both callbacks, else from calloc/free. */
static int importer_memory(const fmi2CallbackFunctions *f) { return f->allocateMemory && f->freeMemory; }

static void *alloc2(const fmi2CallbackFunctions *f, size_t size) {
    return importer_memory(f) ? f->allocateMemory(1, size) : calloc(1, size);
}

static void free2(const fmi2CallbackFunctions *f, void *p) {
    if (importer_memory(f)) f->freeMemory(p);
    else free(p);
}

static void forward2(ModelInstance *inst, PfStatus status, const char *category, const char *message) {
    const fmi2CallbackFunctions *f = (const fmi2CallbackFunctions *)inst->env;
    /* The FMI 2 logger is printf-like: pass the text as an argument, never as the format. */
    if (f && f->logger) f->logger(f->componentEnvironment, inst->name, (fmi2Status)status, category, "%s", message);
}

static fmi2Status unsupported(fmi2Component c, const char *fn) {
    REQUIRE_INSTANCE();
    pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "%s: not supported by this Co-Simulation FMU", fn);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    PfStatus status;
    REQUIRE_INSTANCE();
    pf_set_debug_logging(INST, "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories, categories, &status);
    return (fmi2Status)status;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance2 *wrapper;
    ModelInstance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions) return NULL;
    if (!instanceName || instanceName[0] == '\0') {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError", "%s",
                              "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "%s",
                              "fmi2Instantiate: this FMU supports Co-Simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: GUID %s does not match this FMU (%s)",
                              fmuGUID ? fmuGUID : "(null)", INSTANTIATION_TOKEN);
        return NULL;
    }
    wrapper = (Instance2 *)alloc2(functions, sizeof *wrapper);
    if (!wrapper) return NULL;
    wrapper->cb = *functions;
    inst = &wrapper->inst;
    pf_init_instance(inst, instanceName, loggingOn != fmi2False);
    inst->enum_as_integer = 1;  /* FMI 2 reads and writes Enumeration variables as Integer */
    inst->env = &wrapper->cb;
    inst->forward = forward2;
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    fmi2CallbackFunctions cb;
    if (!c) return;
    cb = ((Instance2 *)c)->cb;  /* copied out: it lives inside the block being freed */
    free2(&cb, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance;
    REQUIRE_INSTANCE();
    if (pf_check_mode(INST, "fmi2SetupExperiment", MODE_INSTANTIATED) != PF_OK) return fmi2Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi2SetupExperiment: start time %g (stop time %g) must be "
               "finite, with the stop time not before it", startTime, stopTimeDefined ? stopTime : startTime);
        return fmi2Error;
    }
    INST->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_enter_init(INST, "fmi2EnterInitializationMode", INST->s.time);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_exit_init(INST, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_terminate(INST, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    REQUIRE_INSTANCE();
    pf_reset(INST);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_get_real(INST, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_get_int(INST, "fmi2GetInteger", VT_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_get_int(INST, "fmi2GetBoolean", VT_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_refuse_type(INST, "fmi2GetString", vr, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_set_real(INST, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_set_int(INST, "fmi2SetInteger", VT_INTEGER, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_set_int(INST, "fmi2SetBoolean", VT_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_refuse_type(INST, "fmi2SetString", vr, nvr);
}

/* ---- FMU state ------------------------------------------------------------------------- */

/* *FMUstate (allocated when NULL) := st. Static, so that fmi2DeSerializeFMUstate never calls another FMU's
 * fmi2GetFMUstate when several are loaded into one process. */
static fmi2Status store_state(ModelInstance *inst, const char *fn, const InstanceState *st, fmi2FMUstate *FMUstate) {
    InstanceState *snap = (InstanceState *)*FMUstate;
    if (!snap) {
        snap = (InstanceState *)alloc2((const fmi2CallbackFunctions *)inst->env, sizeof *snap);
        if (!snap) {
            pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: out of memory", fn);
            return fmi2Error;
        }
    }
    *snap = *st;
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    REQUIRE_INSTANCE();
    if (!FMUstate) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    return store_state(INST, "fmi2GetFMUstate", &INST->s, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    REQUIRE_INSTANCE();
    if (!FMUstate) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi2SetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (pf_check_state(INST, "fmi2SetFMUstate", (const InstanceState *)FMUstate) != PF_OK) return fmi2Error;
    pf_restore_state(INST, (const InstanceState *)FMUstate);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    const fmi2CallbackFunctions *f;
    REQUIRE_INSTANCE();
    if (!FMUstate || !*FMUstate) return fmi2OK;
    f = (const fmi2CallbackFunctions *)INST->env;
    free2(f, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    REQUIRE_INSTANCE();
    if (!size) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi2SerializedFMUstateSize: size is NULL");
        return fmi2Error;
    }
    *size = pf_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    REQUIRE_INSTANCE();
    if (!FMUstate || !serializedState || size < pf_serialized_size()) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi2SerializeFMUstate: need a state and %lu bytes, got %lu",
               (unsigned long)pf_serialized_size(), (unsigned long)size);
        return fmi2Error;
    }
    pf_serialize((const InstanceState *)FMUstate, (unsigned char *)serializedState);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    InstanceState tmp;
    REQUIRE_INSTANCE();
    if (!FMUstate) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi2DeSerializeFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (pf_deserialize(INST, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size, &tmp) !=
        PF_OK)
        return fmi2Error;
    return store_state(INST, "fmi2DeSerializeFMUstate", &tmp, FMUstate);  /* allocates (or reuses) the target */
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange: not provided --------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    (void)fmi2eventInfo;
    return unsupported(c, "fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return unsupported(c, "fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)time;
    return unsupported(c, "fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    return unsupported(c, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)derivatives; (void)nx;
    return unsupported(c, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators; (void)ni;
    return unsupported(c, "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)x; (void)nx;
    return unsupported(c, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)x_nominal; (void)nx;
    return unsupported(c, "fmi2GetNominalsOfContinuousStates");
}

/* ---- Co-Simulation ---------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_INSTANCE();
    return (fmi2Status)pf_do_step(INST, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep (doStep is synchronous)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    REQUIRE_INSTANCE();
    pf_log(INST, PF_WARNING, LOG_STATUS_WARNING, "fmi2GetStatus: doStep is synchronous, no status to report");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    REQUIRE_INSTANCE();
    if (s == fmi2LastSuccessfulTime && value) {
        *value = INST->s.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    REQUIRE_INSTANCE();
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    REQUIRE_INSTANCE();
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    REQUIRE_INSTANCE();
    return fmi2Discard;
}
