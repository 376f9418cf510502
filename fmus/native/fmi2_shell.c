/* FMI 2.0 co-simulation over shell_core.c: each call checks its arguments and hands over. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "shell_core.h"

typedef struct {
    ShellInstance *core;
    fmi2CallbackFunctions cb;
} Fmi2Instance;

#define CORE(c) (((Fmi2Instance *)(c))->core)
#define STATUS(x) ((x) == 0 ? fmi2OK : fmi2Error)

static void log2(void *host, const char *instance, int error, const char *message) {
    const fmi2CallbackFunctions *cb = host;
    if (cb->logger)
        cb->logger(cb->componentEnvironment, instance, error ? fmi2Error : fmi2OK,
                   error ? "logStatusError" : "logAll", "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    (void)n;
    (void)categories;
    CORE(c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *c;
    const char *problem = NULL;
    (void)visible;
    if (!functions) return NULL;
    if (fmuType != fmi2CoSimulation) problem = "only co-simulation is supported";
    else if (!fmuGUID || strcmp(fmuGUID, BLOCK_GUID) != 0) problem = "the GUID is not this FMU's";
    if (problem) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: %s", problem);
        return NULL;
    }
    c = calloc(1, sizeof *c); /* the C library's allocator: FMI 2.0.4 deprecates the host's */
    if (!c) return NULL;
    c->cb = *functions;
    c->core = shell_new(instanceName, fmuResourceLocation, log2, &c->cb, loggingOn);
    if (!c->core) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    shell_free(CORE(c));
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (CORE(c)->phase != SHELL_INSTANTIATED)
        return STATUS(shell_fail(CORE(c), "fmi2SetupExperiment", "not after instantiation"));
    CORE(c)->start_time = CORE(c)->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return STATUS(shell_enter_initialization(CORE(c), "fmi2EnterInitializationMode", CORE(c)->start_time));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return STATUS(shell_exit_initialization(CORE(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CORE(c)->phase = SHELL_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    shell_reset(CORE(c));
    return fmi2OK;
}

/* ---- values -------------------------------------------------------------------- */

#define GETTER(NAME, CTYPE, TYPE, CONVERT)                                                         \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CTYPE value[]) {   \
        size_t k;                                                                                  \
        double v;                                                                                  \
        for (k = 0; k < nvr; k++) {                                                                \
            if (shell_get(CORE(c), #NAME, vr[k], TYPE, &v) != 0) return fmi2Error;                 \
            value[k] = CONVERT;                                                                    \
        }                                                                                          \
        return fmi2OK;                                                                             \
    }
#define SETTER(NAME, CTYPE, TYPE)                                                                   \
    fmi2Status NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const CTYPE value[]) { \
        size_t k;                                                                                  \
        for (k = 0; k < nvr; k++)                                                                  \
            if (shell_set(CORE(c), #NAME, vr[k], TYPE, (double)value[k]) != 0) return fmi2Error;   \
        return fmi2OK;                                                                             \
    }

GETTER(fmi2GetReal, fmi2Real, BLOCK_REAL, v)
GETTER(fmi2GetInteger, fmi2Integer, BLOCK_INTEGER, (fmi2Integer)v)
GETTER(fmi2GetBoolean, fmi2Boolean, BLOCK_BOOLEAN, v != 0.0 ? fmi2True : fmi2False)
SETTER(fmi2SetReal, fmi2Real, BLOCK_REAL)
SETTER(fmi2SetInteger, fmi2Integer, BLOCK_INTEGER)
SETTER(fmi2SetBoolean, fmi2Boolean, BLOCK_BOOLEAN)

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    size_t k;
    for (k = 0; k < nvr; k++)
        if (shell_get_text(CORE(c), "fmi2GetString", vr[k], &value[k]) != 0) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    size_t k;
    for (k = 0; k < nvr; k++)
        if (shell_set_text(CORE(c), "fmi2SetString", vr[k], value[k]) != 0) return fmi2Error;
    return fmi2OK;
}

/* ---- FMU states ------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return STATUS(shell_snapshot_get(CORE(c), "fmi2GetFMUstate", state));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    return STATUS(shell_snapshot_restore(CORE(c), "fmi2SetFMUstate", state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state) {
        shell_snapshot_free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    *size = shell_serialized_size(CORE(c));
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return STATUS(shell_serialize(CORE(c), "fmi2SerializeFMUstate", state, (unsigned char *)bytes, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    return STATUS(shell_deserialize(CORE(c), "fmi2DeSerializeFMUstate", (const unsigned char *)bytes, size, state));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk, const fmi2Real dk[],
                                        fmi2Real du[]) {
    (void)u, (void)nu, (void)k, (void)nk, (void)dk, (void)du;
    return STATUS(shell_fail(CORE(c), "fmi2GetDirectionalDerivative", "not provided"));
}

/* ---- co-simulation ------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    return nvr ? STATUS(shell_fail(CORE(c), "fmi2SetRealInputDerivatives", "inputs are held over a step"))
               : fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    return nvr ? STATUS(shell_fail(CORE(c), "fmi2GetRealOutputDerivatives", "not provided")) : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return STATUS(shell_do_step(CORE(c), "fmi2DoStep", t, h));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return STATUS(shell_fail(CORE(c), "fmi2CancelStep", "steps run synchronously"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return STATUS(shell_fail(CORE(c), "fmi2GetStatus", "steps run synchronously"));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime)
        return STATUS(shell_fail(CORE(c), "fmi2GetRealStatus", "only fmi2LastSuccessfulTime"));
    *value = CORE(c)->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return STATUS(shell_fail(CORE(c), "fmi2GetIntegerStatus", "no integer status"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s != fmi2Terminated) return STATUS(shell_fail(CORE(c), "fmi2GetBooleanStatus", "only fmi2Terminated"));
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return STATUS(shell_fail(CORE(c), "fmi2GetStringStatus", "no string status"));
}
