/* A minimal FMI 3.0 co-simulation runtime shared by the FMI 3.0 test FMUs.
 *
 * A model defines N_FLOAT64, INSTANTIATION_TOKEN, the causality of every
 * Float64 value reference (CAUSALITY[]) and the three hooks model_initialize,
 * model_outputs and model_step, then includes this file. Value reference 0 is
 * the independent variable time; vr k > 0 is r[k]. A model may define N_INT64
 * fixed Int64 parameters (enumerations are Int64 in FMI 3.0): vr N_FLOAT64 + k
 * is i64[k].
 *
 * The runtime is strict where a lenient FMU would hide a master's mistake: it
 * refuses calls the FMI 3.0 state machine does not allow (setting an output,
 * a fixed parameter after initialization, doStep outside Step Mode, anything
 * but getters and clean-up after an error), a doStep whose
 * currentCommunicationPoint is not the FMU's time, and a rollback to before a
 * point the importer promised (noSetFMUStatePriorToCurrentPoint) not to go
 * back to. Each refusal is an fmi3Error with a logged reason.
 *
 * All values live in one struct, so getting/setting the FMU state is a copy.
 * Every function of fmi3Functions.h is defined (fmpy loads them all); those
 * a co-simulation FMU without events, clocks or derivatives does not offer
 * return fmi3Error.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

typedef enum { INDEPENDENT = 't', PARAMETER = 'p', INPUT = 'i', OUTPUT = 'o' } Causality;

typedef enum { INSTANTIATED, INITIALIZATION_MODE, STEP_MODE, TERMINATED, FAILED } Mode;

#ifndef N_INT64
#define N_INT64 0
#endif

typedef struct {
    double r[N_FLOAT64];
    fmi3Int64 i64[N_INT64 > 0 ? N_INT64 : 1];
    double time;
} ModelState;

typedef struct {
    ModelState s;
    Mode mode;
    double no_rollback_before;  /* the latest currentCommunicationPoint given with noSetFMUStatePriorToCurrentPoint */
    char *name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
    fmi3Boolean logging_on;  /* FMI 3.0: with loggingOn false, logMessage is never called, not even for errors */
} Instance;

static void model_initialize(ModelState *s);                                  /* start values */
static void model_outputs(ModelState *s, int initializing);                   /* outputs from states/inputs */
static fmi3Status model_step(Instance *c, double h, fmi3Boolean *terminate);  /* advance the states by h */

/* The tolerance on times that are sums of steps (no libm: the binary links nothing but libc). */
static double time_tolerance(double t) { return 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0); }

static const char *MODE_NAMES[] = {"Instantiated", "Initialization Mode", "Step Mode", "Terminated", "failed"};

static fmi3Status fail(Instance *c, const char *format, ...) {
    char message[256];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    if (c->log && c->logging_on) c->log(c->environment, fmi3Error, "logStatusError", message);
    c->mode = FAILED;
    return fmi3Error;
}

/* Refuses a call outside the modes given as a bit set of (1 << mode). */
#define REQUIRE_MODE(c, allowed, call) \
    do { if (!(((allowed) >> (c)->mode) & 1)) \
        return fail((c), "%s is not allowed in %s", (call), MODE_NAMES[(c)->mode]); } while (0)
#define M(mode) (1u << (mode))

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    ((Instance *)c)->logging_on = on;  /* one category: logStatusError */
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    return NULL;  /* co-simulation only */
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        if (log && logging) log(environment, fmi3Error, "logStatusError", "wrong instantiation token");
        return NULL;
    }
    if (eventModeUsed) {  /* hasEventMode is false */
        if (log && logging) log(environment, fmi3Error, "logStatusError", "this FMU has no Event Mode");
        return NULL;
    }
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    size_t length = strlen(name ? name : "") + 1;
    c->name = (char *)malloc(length);
    memcpy(c->name, name ? name : "", length);
    c->environment = environment;
    c->log = log;
    c->logging_on = logging;
    c->mode = INSTANTIATED;
    c->no_rollback_before = -INFINITY;
    model_initialize(&c->s);
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging,
                                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    free(((Instance *)instance)->name);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INSTANTIATED), "fmi3EnterInitializationMode");
    c->s.time = startTime;
    c->mode = INITIALIZATION_MODE;
    model_outputs(&c->s, 1);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INITIALIZATION_MODE), "fmi3ExitInitializationMode");
    model_outputs(&c->s, 1);
    c->mode = STEP_MODE;  /* co-simulation without Event Mode */
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return fail((Instance *)instance, "fmi3EnterEventMode: this FMU has no Event Mode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INITIALIZATION_MODE) | M(STEP_MODE) | M(FAILED), "fmi3Terminate");
    c->mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    model_initialize(&c->s);
    c->s.time = 0;
    c->mode = INSTANTIATED;
    c->no_rollback_before = -INFINITY;
    return fmi3OK;
}

/* -- Float64: the only type these FMUs have ------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INITIALIZATION_MODE) | M(STEP_MODE) | M(TERMINATED) | M(FAILED), "fmi3GetFloat64");
    if (nValues != nvr) return fail(c, "fmi3GetFloat64: %zu values for %zu scalar variables", nValues, nvr);
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] >= N_FLOAT64) return fail(c, "fmi3GetFloat64: unknown value reference %u", vr[k]);
        values[k] = vr[k] == 0 ? c->s.time : c->s.r[vr[k]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INSTANTIATED) | M(INITIALIZATION_MODE) | M(STEP_MODE), "fmi3SetFloat64");
    if (nValues != nvr) return fail(c, "fmi3SetFloat64: %zu values for %zu scalar variables", nValues, nvr);
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] >= N_FLOAT64) return fail(c, "fmi3SetFloat64: unknown value reference %u", vr[k]);
        switch (CAUSALITY[vr[k]]) {
        case INDEPENDENT:
        case OUTPUT:
            return fail(c, "fmi3SetFloat64: value reference %u is not settable (%s)", vr[k],
                        CAUSALITY[vr[k]] == OUTPUT ? "an output" : "the independent variable");
        case PARAMETER:  /* variability fixed */
            if (c->mode == STEP_MODE)
                return fail(c, "fmi3SetFloat64: fixed parameter %u set in Step Mode", vr[k]);
            break;
        default:
            break;
        }
        c->s.r[vr[k]] = values[k];
    }
    if (c->mode != INSTANTIATED) model_outputs(&c->s, c->mode == INITIALIZATION_MODE);
    return fmi3OK;
}

/* -- Int64: fixed parameters (enumerations) ---------------------------------------- */

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INITIALIZATION_MODE) | M(STEP_MODE) | M(TERMINATED) | M(FAILED), "fmi3GetInt64");
    if (nValues != nvr) return fail(c, "fmi3GetInt64: %zu values for %zu scalar variables", nValues, nvr);
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < N_FLOAT64 || vr[k] >= N_FLOAT64 + N_INT64)
            return fail(c, "fmi3GetInt64: value reference %u is not an Int64 variable", vr[k]);
        values[k] = c->s.i64[vr[k] - N_FLOAT64];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INSTANTIATED) | M(INITIALIZATION_MODE), "fmi3SetInt64");  /* fixed parameters only */
    if (nValues != nvr) return fail(c, "fmi3SetInt64: %zu values for %zu scalar variables", nValues, nvr);
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < N_FLOAT64 || vr[k] >= N_FLOAT64 + N_INT64)
            return fail(c, "fmi3SetInt64: value reference %u is not an Int64 variable", vr[k]);
        c->s.i64[vr[k] - N_FLOAT64] = values[k];
    }
    return fmi3OK;
}

/* -- the types these FMUs do not have: any value reference is unknown --------------- */

static fmi3Status no_variables(fmi3Instance instance, const char *call, size_t nvr) {
    return nvr == 0 ? fmi3OK : fail((Instance *)instance, "%s: this FMU has no such variables", call);
}

#define NO_GETTER(TYPE) \
    fmi3Status fmi3Get##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             fmi3##TYPE values[], size_t nValues) { return no_variables(c, "fmi3Get" #TYPE, nvr); }
#define NO_SETTER(TYPE) \
    fmi3Status fmi3Set##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             const fmi3##TYPE values[], size_t nValues) { return no_variables(c, "fmi3Set" #TYPE, nvr); }
#define NO_VARIABLES(TYPE) NO_GETTER(TYPE) NO_SETTER(TYPE)

NO_VARIABLES(Float32)
NO_VARIABLES(Int8)
NO_VARIABLES(UInt8)
NO_VARIABLES(Int16)
NO_VARIABLES(UInt16)
NO_VARIABLES(Int32)
NO_VARIABLES(UInt32)
NO_VARIABLES(UInt64)
NO_VARIABLES(Boolean)
NO_VARIABLES(String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) { return no_variables(c, "fmi3GetBinary", nvr); }
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) { return no_variables(c, "fmi3SetBinary", nvr); }
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    return no_variables(c, "fmi3GetClock", nvr);
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    return no_variables(c, "fmi3SetClock", nvr);
}

/* -- dependencies are in the modelDescription only ------------------------------------ */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
    return fail((Instance *)c, "fmi3GetNumberOfVariableDependencies is not provided");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndices[],
                                       fmi3ValueReference independents[], size_t independentIndices[],
                                       fmi3DependencyKind kinds[], size_t n) {
    return fail((Instance *)c, "fmi3GetVariableDependencies is not provided");
}

/* -- FMU state -------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INSTANTIATED) | M(INITIALIZATION_MODE) | M(STEP_MODE) | M(TERMINATED), "fmi3GetFMUState");
    if (!*state) *state = malloc(sizeof(ModelState));
    memcpy(*state, &c->s, sizeof(ModelState));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    Instance *c = (Instance *)instance;
    REQUIRE_MODE(c, M(INSTANTIATED) | M(INITIALIZATION_MODE) | M(STEP_MODE) | M(TERMINATED), "fmi3SetFMUState");
    if (!state) return fail(c, "fmi3SetFMUState: no state");
    double t = ((ModelState *)state)->time;
    if (t < c->no_rollback_before - time_tolerance(t))
        return fail(c, "fmi3SetFMUState: rollback to t=%g after noSetFMUStatePriorToCurrentPoint at t=%g",
                    t, c->no_rollback_before);
    memcpy(&c->s, state, sizeof(ModelState));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    if (state) { free(*state); *state = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    *size = sizeof(ModelState);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    if (size < sizeof(ModelState)) return fail((Instance *)instance, "fmi3SerializeFMUState: buffer too small");
    memcpy(bytes, state, sizeof(ModelState));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    if (size != sizeof(ModelState))
        return fail((Instance *)instance, "fmi3DeserializeFMUState: %zu bytes, expected %zu", size, sizeof(ModelState));
    if (!*state) *state = malloc(sizeof(ModelState));
    memcpy(*state, bytes, sizeof(ModelState));
    return fmi3OK;
}

/* -- not offered by these FMUs: derivatives, configuration, clocks, events, Model Exchange -- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return fail((Instance *)c, "fmi3GetDirectionalDerivative is not provided");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    return fail((Instance *)c, "fmi3GetAdjointDerivative is not provided");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return fail((Instance *)c, "no Configuration Mode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return fail((Instance *)c, "no Configuration Mode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    return no_variables(c, "fmi3GetIntervalDecimal", nvr);
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    return no_variables(c, "fmi3GetIntervalFraction", nvr);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    return no_variables(c, "fmi3GetShiftDecimal", nvr);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    return no_variables(c, "fmi3GetShiftFraction", nvr);
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    return no_variables(c, "fmi3SetIntervalDecimal", nvr);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    return no_variables(c, "fmi3SetIntervalFraction", nvr);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    return no_variables(c, "fmi3SetShiftDecimal", nvr);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    return no_variables(c, "fmi3SetShiftFraction", nvr);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return fail((Instance *)c, "no Event Mode"); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsChanged,
                                    fmi3Boolean *valuesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    return fail((Instance *)c, "no Event Mode");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return fail((Instance *)c, "not a Model Exchange FMU"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    return fail((Instance *)c, "not a Model Exchange FMU");
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) { return fail((Instance *)c, "not a Model Exchange FMU"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    return fail((Instance *)c, "not a Model Exchange FMU");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
    return fail((Instance *)c, "not a Model Exchange FMU");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
    return fail((Instance *)c, "not a Model Exchange FMU");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    return fail((Instance *)c, "not a Model Exchange FMU");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t n) {
    return fail((Instance *)c, "not a Model Exchange FMU");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { *n = 0; return fmi3OK; }

fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fail((Instance *)c, "no Event Mode to leave"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    return fail((Instance *)c, "fmi3GetOutputDerivatives: maxOutputDerivativeOrder is 0");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 activationTime) {
    return fail((Instance *)c, "not a Scheduled Execution FMU");
}

/* -- the step --------------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *c = (Instance *)instance;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->s.time;
    REQUIRE_MODE(c, M(STEP_MODE), "fmi3DoStep");
    if (fabs(t - c->s.time) > time_tolerance(t))
        return fail(c, "fmi3DoStep: currentCommunicationPoint %.17g is not the FMU's time %.17g", t, c->s.time);
    if (!(h > 0)) return fail(c, "fmi3DoStep: communicationStepSize %g is not positive", h);
    if (noSetFMUStatePriorToCurrentPoint) c->no_rollback_before = t;
    fmi3Status status = model_step(c, h, terminateSimulation);
    if (status > fmi3Warning) {
        c->mode = FAILED;
        return status;
    }
    c->s.time = t + h;
    *lastSuccessfulTime = c->s.time;
    model_outputs(&c->s, 0);
    return status;
}
