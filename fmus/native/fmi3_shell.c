/* FMI 3.0 co-simulation over shell_core.c: each call checks its arguments and hands over.
   Only co-simulation without event mode; every other interface type's function refuses. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "shell_core.h"

typedef struct {
    ShellInstance *core;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Fmi3Instance;

#define CORE(c) (((Fmi3Instance *)(c))->core)
#define STATUS(x) ((x) == 0 ? fmi3OK : fmi3Error)
#define REFUSE(c, name) STATUS(shell_fail(CORE(c), name, "not provided by this FMU (co-simulation only)"))

static void log3(void *host, const char *instance, int error, const char *message) {
    const Fmi3Instance *c = host;
    (void)instance;
    if (c->log) c->log(c->environment, error ? fmi3Error : fmi3OK, error ? "logStatusError" : "logAll", message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t n, const fmi3String categories[]) {
    (void)n, (void)categories;
    CORE(c)->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Fmi3Instance *c;
    const char *problem = NULL;
    (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables, (void)intermediateUpdate;
    if (!instantiationToken || strcmp(instantiationToken, BLOCK_GUID) != 0)
        problem = "the instantiation token is not this FMU's";
    else if (eventModeUsed) problem = "event mode is not supported (the FMU has no clocks or events)";
    else if (nRequiredIntermediateVariables) problem = "no intermediate variables";
    if (problem) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", problem);
        return NULL;
    }
    c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->environment = instanceEnvironment;
    c->log = logMessage;
    c->core = shell_new(instanceName, resourcePath, log3, c, loggingOn);
    if (!c->core) {
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "only co-simulation is supported");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "only co-simulation is supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (!c) return;
    shell_free(CORE(c));
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    return STATUS(shell_enter_initialization(CORE(c), "fmi3EnterInitializationMode", startTime));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    return STATUS(shell_exit_initialization(CORE(c), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { return REFUSE(c, "fmi3EnterEventMode"); }

fmi3Status fmi3Terminate(fmi3Instance c) {
    CORE(c)->phase = SHELL_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    shell_reset(CORE(c));
    return fmi3OK;
}

/* ---- values ---------------------------------------------------------------------- */

#define GETTER(NAME, CTYPE, TYPE, CONVERT)                                                              \
    fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CTYPE values[], size_t n) { \
        size_t k;                                                                                       \
        double v;                                                                                       \
        if (n != nvr) return STATUS(shell_fail(CORE(c), #NAME, "one value per variable (no arrays)"));  \
        for (k = 0; k < nvr; k++) {                                                                     \
            if (shell_get(CORE(c), #NAME, vr[k], TYPE, &v) != 0) return fmi3Error;                      \
            values[k] = CONVERT;                                                                        \
        }                                                                                               \
        return fmi3OK;                                                                                  \
    }
#define SETTER(NAME, CTYPE, TYPE)                                                                         \
    fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CTYPE values[], size_t n) { \
        size_t k;                                                                                          \
        if (n != nvr) return STATUS(shell_fail(CORE(c), #NAME, "one value per variable (no arrays)"));     \
        for (k = 0; k < nvr; k++)                                                                          \
            if (shell_set(CORE(c), #NAME, vr[k], TYPE, (double)values[k]) != 0) return fmi3Error;          \
        return fmi3OK;                                                                                     \
    }
/* a type this FMU has no variable of */
#define NO_GETTER(NAME, CTYPE)                                                                              \
    fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CTYPE values[], size_t n) {  \
        (void)vr, (void)values, (void)n;                                                                    \
        return nvr ? STATUS(shell_fail(CORE(c), #NAME, "this FMU has no variable of that type")) : fmi3OK;  \
    }
#define NO_SETTER(NAME, CTYPE)                                                                                    \
    fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CTYPE values[], size_t n) { \
        (void)vr, (void)values, (void)n;                                                                          \
        return nvr ? STATUS(shell_fail(CORE(c), #NAME, "this FMU has no variable of that type")) : fmi3OK;        \
    }

GETTER(fmi3GetFloat64, fmi3Float64, BLOCK_REAL, v)
GETTER(fmi3GetInt32, fmi3Int32, BLOCK_INTEGER, (fmi3Int32)v)
GETTER(fmi3GetBoolean, fmi3Boolean, BLOCK_BOOLEAN, v != 0.0)
SETTER(fmi3SetFloat64, fmi3Float64, BLOCK_REAL)
SETTER(fmi3SetInt32, fmi3Int32, BLOCK_INTEGER)
SETTER(fmi3SetBoolean, fmi3Boolean, BLOCK_BOOLEAN)
NO_GETTER(fmi3GetFloat32, fmi3Float32)
NO_GETTER(fmi3GetInt8, fmi3Int8)
NO_GETTER(fmi3GetUInt8, fmi3UInt8)
NO_GETTER(fmi3GetInt16, fmi3Int16)
NO_GETTER(fmi3GetUInt16, fmi3UInt16)
NO_GETTER(fmi3GetUInt32, fmi3UInt32)
NO_GETTER(fmi3GetInt64, fmi3Int64)
NO_GETTER(fmi3GetUInt64, fmi3UInt64)
NO_SETTER(fmi3SetFloat32, fmi3Float32)
NO_SETTER(fmi3SetInt8, fmi3Int8)
NO_SETTER(fmi3SetUInt8, fmi3UInt8)
NO_SETTER(fmi3SetInt16, fmi3Int16)
NO_SETTER(fmi3SetUInt16, fmi3UInt16)
NO_SETTER(fmi3SetUInt32, fmi3UInt32)
NO_SETTER(fmi3SetInt64, fmi3Int64)
NO_SETTER(fmi3SetUInt64, fmi3UInt64)

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[], size_t n) {
    size_t k;
    if (n != nvr) return STATUS(shell_fail(CORE(c), "fmi3GetString", "one value per variable (no arrays)"));
    for (k = 0; k < nvr; k++)
        if (shell_get_text(CORE(c), "fmi3GetString", vr[k], &values[k]) != 0) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t n) {
    size_t k;
    if (n != nvr) return STATUS(shell_fail(CORE(c), "fmi3SetString", "one value per variable (no arrays)"));
    for (k = 0; k < nvr; k++)
        if (shell_set_text(CORE(c), "fmi3SetString", vr[k], values[k]) != 0) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary values[], size_t n) {
    (void)vr, (void)sizes, (void)values, (void)n;
    return nvr ? STATUS(shell_fail(CORE(c), "fmi3GetBinary", "this FMU has no Binary variable")) : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary values[], size_t n) {
    (void)vr, (void)sizes, (void)values, (void)n;
    return nvr ? STATUS(shell_fail(CORE(c), "fmi3SetBinary", "this FMU has no Binary variable")) : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return REFUSE(c, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return REFUSE(c, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
    (void)vr, (void)n;
    return REFUSE(c, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t e1[],
                                       fmi3ValueReference independents[], size_t e2[], fmi3DependencyKind kinds[],
                                       size_t n) {
    (void)dependent, (void)e1, (void)independents, (void)e2, (void)kinds, (void)n;
    return REFUSE(c, "fmi3GetVariableDependencies");
}

/* ---- FMU states ---------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    return STATUS(shell_snapshot_get(CORE(c), "fmi3GetFMUState", state));
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    return STATUS(shell_snapshot_restore(CORE(c), "fmi3SetFMUState", state));
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    (void)c;
    if (state) {
        shell_snapshot_free(*state);
        *state = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    (void)state;
    *size = shell_serialized_size(CORE(c));
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    return STATUS(shell_serialize(CORE(c), "fmi3SerializeFMUState", state, (unsigned char *)bytes, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    return STATUS(shell_deserialize(CORE(c), "fmi3DeserializeFMUState", (const unsigned char *)bytes, size, state));
}

/* ---- what co-simulation without events does not use --------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 sensitivity[], size_t nsens) {
    (void)u, (void)nu, (void)k, (void)nk, (void)seed, (void)ns, (void)sensitivity, (void)nsens;
    return REFUSE(c, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sensitivity[], size_t nsens) {
    (void)u, (void)nu, (void)k, (void)nk, (void)seed, (void)ns, (void)sensitivity, (void)nsens;
    return REFUSE(c, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return REFUSE(c, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return REFUSE(c, "fmi3ExitConfigurationMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 iv[],
                                  fmi3IntervalQualifier q[]) {
    (void)vr, (void)nvr, (void)iv, (void)q;
    return REFUSE(c, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 cn[],
                                   fmi3UInt64 res[], fmi3IntervalQualifier q[]) {
    (void)vr, (void)nvr, (void)cn, (void)res, (void)q;
    return REFUSE(c, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 s[]) {
    (void)vr, (void)nvr, (void)s;
    return REFUSE(c, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 cn[],
                                fmi3UInt64 res[]) {
    (void)vr, (void)nvr, (void)cn, (void)res;
    return REFUSE(c, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 iv[]) {
    (void)vr, (void)nvr, (void)iv;
    return REFUSE(c, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 cn[],
                                   const fmi3UInt64 res[]) {
    (void)vr, (void)nvr, (void)cn, (void)res;
    return REFUSE(c, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 s[]) {
    (void)vr, (void)nvr, (void)s;
    return REFUSE(c, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 cn[],
                                const fmi3UInt64 res[]) {
    (void)vr, (void)nvr, (void)cn, (void)res;
    return REFUSE(c, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return REFUSE(c, "fmi3EvaluateDiscreteStates"); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *d, fmi3Boolean *e,
                                    fmi3Boolean *f, fmi3Float64 *g) {
    (void)a, (void)b, (void)d, (void)e, (void)f, (void)g;
    return REFUSE(c, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return REFUSE(c, "fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean a, fmi3Boolean *b, fmi3Boolean *d) {
    (void)a, (void)b, (void)d;
    return REFUSE(c, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) {
    (void)t;
    return REFUSE(c, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    (void)x, (void)n;
    return REFUSE(c, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
    (void)dx, (void)n;
    return REFUSE(c, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 e[], size_t n) {
    (void)e, (void)n;
    return REFUSE(c, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)x, (void)n;
    return REFUSE(c, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)x, (void)n;
    return REFUSE(c, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)c;
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)c;
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return CORE(c)->phase == SHELL_STEPPING ? fmi3OK
                                            : STATUS(shell_fail(CORE(c), "fmi3EnterStepMode", "not after initialization"));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 o[],
                                    fmi3Float64 v[], size_t n) {
    (void)vr, (void)o, (void)v, (void)n;
    return nvr ? STATUS(shell_fail(CORE(c), "fmi3GetOutputDerivatives", "not provided")) : fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    int result;
    (void)noSetFMUStatePriorToCurrentPoint;
    result = shell_do_step(CORE(c), "fmi3DoStep", t, h);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = CORE(c)->time;
    return STATUS(result);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t) {
    (void)clock, (void)t;
    return REFUSE(c, "fmi3ActivateModelPartition");
}
