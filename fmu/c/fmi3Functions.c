/*
 * FMI 3.0 Co-Simulation API of a pvfc FMU, on top of the shared core (pvfc_fmu.c).
 * Hand-written and robot-independent; compiled against the FMI 3 headers of the importer
 * (fmpy ships them). Model Exchange, Scheduled Execution, event mode and clocks are not
 * provided: those entry points answer with an error and a logged message.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "pvfc_fmu.h"

#define INST ((ModelInstance *)instance)
#define REQUIRE_INSTANCE() do { if (!instance) return fmi3Error; } while (0)
#define MAX_BATCH 1024  /* Boolean batches are converted through a stack buffer of this size */

static void forward3(ModelInstance *inst, PfStatus status, const char *category, const char *message) {
    fmi3LogMessageCallback cb = (fmi3LogMessageCallback)inst->log_fn;  /* function-to-function cast */
    if (cb) cb((fmi3InstanceEnvironment)inst->env, (fmi3Status)status, category, message);
}

static fmi3Status unsupported(fmi3Instance instance, const char *fn) {
    REQUIRE_INSTANCE();
    pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "%s: not supported by this Co-Simulation FMU", fn);
    return fmi3Error;
}

static fmi3Status null_values(fmi3Instance instance, const char *fn) {
    REQUIRE_INSTANCE();
    pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "%s: NULL value reference or values array", fn);
    return fmi3Error;
}

static fmi3Status check_counts(fmi3Instance instance, const char *fn, size_t nvr, size_t nValues) {
    if (nvr == nValues) return fmi3OK;
    pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "%s: %lu value references but %lu values (all variables are scalars)",
           fn, (unsigned long)nvr, (unsigned long)nValues);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    PfStatus status;
    REQUIRE_INSTANCE();
    pf_set_debug_logging(INST, "fmi3SetDebugLogging", loggingOn, nCategories, categories, &status);
    return (fmi3Status)status;
}

static void early_log(fmi3LogMessageCallback cb, fmi3InstanceEnvironment env, const char *message) {
    if (cb) cb(env, fmi3Error, "logStatusError", message);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    early_log(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: this FMU supports Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    ModelInstance *inst;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (!instanceName || instanceName[0] == '\0') {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: missing instance name");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        early_log(logMessage, instanceEnvironment,
                  "fmi3InstantiateCoSimulation: instantiation token does not match this FMU (" INSTANTIATION_TOKEN ")");
        return NULL;
    }
    if (eventModeUsed) {
        early_log(logMessage, instanceEnvironment,
                  "fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode is false)");
        return NULL;
    }
    inst = (ModelInstance *)calloc(1, sizeof(ModelInstance));
    if (!inst) return NULL;
    pf_init_instance(inst, instanceName, loggingOn);
    inst->env = instanceEnvironment;
    inst->log_fn = (void (*)(void))logMessage;
    inst->forward = forward3;
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    early_log(logMessage, instanceEnvironment,
              "fmi3InstantiateScheduledExecution: this FMU supports Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_enter_init(INST, "fmi3EnterInitializationMode", startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_exit_init(INST, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterEventMode (hasEventMode is false)");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_terminate(INST, "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    REQUIRE_INSTANCE();
    pf_reset(INST);
    return fmi3OK;
}

/* ---- getters and setters ------------------------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3GetFloat64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)pf_get_real(INST, "fmi3GetFloat64", valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3SetFloat64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)pf_set_real(INST, "fmi3SetFloat64", valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3GetInt32", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)pf_get_int(INST, "fmi3GetInt32", VT_INTEGER, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3SetInt32", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    return (fmi3Status)pf_set_int(INST, "fmi3SetInt32", VT_INTEGER, valueReferences, nValueReferences, values);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    int buf[MAX_BATCH];
    size_t i;
    PfStatus status;
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3GetBoolean", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    if (nValueReferences > MAX_BATCH) return unsupported(instance, "fmi3GetBoolean (more than 1024 values)");
    /* values is only written below, after pf_get_int filled the local buffer: check it here */
    if (nValueReferences > 0 && (!values || !valueReferences)) return null_values(instance, "fmi3GetBoolean");
    status = pf_get_int(INST, "fmi3GetBoolean", VT_BOOLEAN, valueReferences, nValueReferences, buf);
    if (status == PF_OK) {
        for (i = 0; i < nValueReferences; ++i) values[i] = buf[i] != 0;
    }
    return (fmi3Status)status;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    int buf[MAX_BATCH];
    size_t i;
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3SetBoolean", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    if (nValueReferences > MAX_BATCH) return unsupported(instance, "fmi3SetBoolean (more than 1024 values)");
    if (nValueReferences > 0 && (!values || !valueReferences)) return null_values(instance, "fmi3SetBoolean");
    for (i = 0; i < nValueReferences; ++i) buf[i] = values[i] ? 1 : 0;
    return (fmi3Status)pf_set_int(INST, "fmi3SetBoolean", VT_BOOLEAN, valueReferences, nValueReferences, buf);
}

/* Int64: the Enumeration variables (ints in ModelData), through a stack buffer like Boolean. */
fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int64 values[], size_t nValues) {
    int buf[MAX_BATCH];
    size_t i;
    PfStatus status;
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3GetInt64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    if (nValueReferences > MAX_BATCH) return unsupported(instance, "fmi3GetInt64 (more than 1024 values)");
    if (nValueReferences > 0 && (!values || !valueReferences)) return null_values(instance, "fmi3GetInt64");
    status = pf_get_int(INST, "fmi3GetInt64", VT_ENUMERATION, valueReferences, nValueReferences, buf);
    if (status == PF_OK) {
        for (i = 0; i < nValueReferences; ++i) values[i] = buf[i];
    }
    return (fmi3Status)status;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int64 values[], size_t nValues) {
    int buf[MAX_BATCH];
    size_t i;
    REQUIRE_INSTANCE();
    if (check_counts(instance, "fmi3SetInt64", nValueReferences, nValues) != fmi3OK) return fmi3Error;
    if (nValueReferences > MAX_BATCH) return unsupported(instance, "fmi3SetInt64 (more than 1024 values)");
    if (nValueReferences > 0 && (!values || !valueReferences)) return null_values(instance, "fmi3SetInt64");
    for (i = 0; i < nValueReferences; ++i) {
        /* every enumeration here has small values: anything beyond int is out of range anyway */
        buf[i] = values[i] > 1000000 ? 1000000 : (values[i] < -1000000 ? -1000000 : (int)values[i]);
    }
    return (fmi3Status)pf_set_int(INST, "fmi3SetInt64", VT_ENUMERATION, valueReferences, nValueReferences, buf);
}

/* Types this FMU has no variables of: any non-empty request names the variable and its real type. */
#define REFUSE_GET(fname, T)                                                                            \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],                 \
                     size_t nValueReferences, T values[], size_t nValues) {                             \
        (void)values; (void)nValues;                                                                    \
        REQUIRE_INSTANCE();                                                                             \
        return (fmi3Status)pf_refuse_type(INST, #fname, valueReferences, nValueReferences);             \
    }
#define REFUSE_SET(fname, T)                                                                            \
    fmi3Status fname(fmi3Instance instance, const fmi3ValueReference valueReferences[],                 \
                     size_t nValueReferences, const T values[], size_t nValues) {                       \
        (void)values; (void)nValues;                                                                    \
        REQUIRE_INSTANCE();                                                                             \
        return (fmi3Status)pf_refuse_type(INST, #fname, valueReferences, nValueReferences);             \
    }

REFUSE_GET(fmi3GetFloat32, fmi3Float32)
REFUSE_GET(fmi3GetInt8, fmi3Int8)
REFUSE_GET(fmi3GetUInt8, fmi3UInt8)
REFUSE_GET(fmi3GetInt16, fmi3Int16)
REFUSE_GET(fmi3GetUInt16, fmi3UInt16)
REFUSE_GET(fmi3GetUInt32, fmi3UInt32)
REFUSE_GET(fmi3GetUInt64, fmi3UInt64)
REFUSE_GET(fmi3GetString, fmi3String)
REFUSE_SET(fmi3SetFloat32, fmi3Float32)
REFUSE_SET(fmi3SetInt8, fmi3Int8)
REFUSE_SET(fmi3SetUInt8, fmi3UInt8)
REFUSE_SET(fmi3SetInt16, fmi3Int16)
REFUSE_SET(fmi3SetUInt16, fmi3UInt16)
REFUSE_SET(fmi3SetUInt32, fmi3UInt32)
REFUSE_SET(fmi3SetUInt64, fmi3UInt64)
REFUSE_SET(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_refuse_type(INST, "fmi3GetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_refuse_type(INST, "fmi3SetBinary", valueReferences, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)values;
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_refuse_type(INST, "fmi3GetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)values;
    REQUIRE_INSTANCE();
    return (fmi3Status)pf_refuse_type(INST, "fmi3SetClock", valueReferences, nValueReferences);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies (see ModelStructure)");
}

/* ---- FMU state ------------------------------------------------------------------------------ */

/* *FMUState (allocated when NULL) := st. Static, so that fmi3DeserializeFMUState never calls another FMU's
 * fmi3GetFMUState when several are loaded into one process. */
static fmi3Status store_state(ModelInstance *inst, const char *fn, const InstanceState *st, fmi3FMUState *FMUState) {
    InstanceState *snap = (InstanceState *)*FMUState;
    if (!snap) snap = (InstanceState *)calloc(1, sizeof *snap);
    if (!snap) {
        pf_log(inst, PF_ERROR, LOG_STATUS_ERROR, "%s: out of memory", fn);
        return fmi3Error;
    }
    *snap = *st;
    *FMUState = snap;
    return fmi3OK;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    REQUIRE_INSTANCE();
    if (!FMUState) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3GetFMUState: FMUState is NULL");
        return fmi3Error;
    }
    return store_state(INST, "fmi3GetFMUState", &INST->s, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    REQUIRE_INSTANCE();
    if (!FMUState) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3SetFMUState: FMUState is NULL");
        return fmi3Error;
    }
    if (pf_check_state(INST, "fmi3SetFMUState", (const InstanceState *)FMUState) != PF_OK) return fmi3Error;
    pf_restore_state(INST, (const InstanceState *)FMUState);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    REQUIRE_INSTANCE();
    if (!FMUState) return fmi3OK;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    REQUIRE_INSTANCE();
    if (!size) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3SerializedFMUStateSize: size is NULL");
        return fmi3Error;
    }
    *size = pf_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    REQUIRE_INSTANCE();
    if (!FMUState || !serializedState || size < pf_serialized_size()) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3SerializeFMUState: need a state and %lu bytes, got %lu",
               (unsigned long)pf_serialized_size(), (unsigned long)size);
        return fmi3Error;
    }
    pf_serialize((const InstanceState *)FMUState, serializedState);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    InstanceState tmp;
    REQUIRE_INSTANCE();
    if (!FMUState) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3DeserializeFMUState: FMUState is NULL");
        return fmi3Error;
    }
    if (pf_deserialize(INST, "fmi3DeserializeFMUState", serializedState, size, &tmp) != PF_OK) return fmi3Error;
    return store_state(INST, "fmi3DeserializeFMUState", &tmp, FMUState);
}

/* ---- not provided ----------------------------------------------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterConfigurationMode (no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3ExitConfigurationMode (no structural parameters)");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal (no clocks)");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction (no clocks)");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal (no clocks)");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction (no clocks)");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal (no clocks)");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction (no clocks)");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal (no clocks)");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction (no clocks)");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return unsupported(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates (hasEventMode is false)");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return unsupported(instance, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    REQUIRE_INSTANCE();
    if (!nEventIndicators) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3GetNumberOfEventIndicators: nEventIndicators is NULL");
        return fmi3Error;
    }
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    REQUIRE_INSTANCE();
    if (!nContinuousStates) {
        pf_log(INST, PF_ERROR, LOG_STATUS_ERROR, "fmi3GetNumberOfContinuousStates: nContinuousStates is NULL");
        return fmi3Error;
    }
    *nContinuousStates = 0;
    return fmi3OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return unsupported(instance, "fmi3EnterStepMode (no event mode: exitInitializationMode enters step mode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder is 0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_INSTANCE();
    status = (fmi3Status)pf_do_step(INST, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = INST->s.time;
    return status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition (not Scheduled Execution)");
}
