/* FMI 2.0 co-simulation interface of the LuGre friction of two drives.

   Inputs v1, v2 are held over each communication step. After a step the
   outputs F_fric1, F_fric2 are the mean force on each cart over that step
   (the impulse-consistent value for a master that holds it over a step);
   they depend on the velocities of the step just taken, not on a velocity
   set afterwards. Before the first step they are the instantaneous force for
   the current inputs. This is the convention of flexlambda.robot.model.friction. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "lugre.h"

#define MODEL_GUID "{f84f829d-73c7-4fc9-9f44-1dde5ee94562}"

/* Value references (equal to the variables' indices in modelDescription.xml). */
enum {
    VR_V1 = 1, VR_V2, VR_F1, VR_F2,
    VR_SIGMA0, VR_SIGMA1, VR_SIGMA2, VR_FC, VR_FS, VR_VS,
    VR_ENABLED, VR_Z1, VR_Z2
};

typedef enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED } Phase;

/* Everything that a rollback must restore. Plain data: copied and serialized as is. */
typedef struct {
    double v[2];      /* inputs, held over the next step */
    double z[2];      /* bristle states */
    double force[2];  /* force on each cart, the mean over the last step */
    double time;
    int stepped;      /* 0 until the first step: then the output is instantaneous */
    LuGreParameters p;
} State;

typedef struct {
    State s;
    Phase phase;
    int logging;
    char name[128];
    fmi2CallbackFunctions cb;
} Instance;

#define SERIAL_MAGIC 0x4C754772u /* "LuGr" */

static void logf_(Instance *c, fmi2Status status, const char *category, const char *format, ...) {
    char message[512];
    va_list args;
    if (!c->cb.logger || (!c->logging && status < fmi2Error)) return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", message);
}

static fmi2Status fail(Instance *c, const char *function, const char *reason) {
    logf_(c, fmi2Error, "logStatusError", "%s: %s", function, reason);
    return fmi2Error;
}

static void set_start_values(State *s) {
    memset(s, 0, sizeof *s);
    s->p.sigma0 = 1e5;
    s->p.sigma1 = 300.0;
    s->p.sigma2 = 15.0;
    s->p.Fc = 8.0;
    s->p.Fs = 12.0;
    s->p.vs = 0.01;
    s->p.enabled = 1;
}

static double output_force(const State *s, int i) {
    return s->stepped ? s->force[i] : -lugre_force(s->z[i], s->v[i], &s->p);
}

/* --- common functions ---------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    ((Instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    if (fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: %s", fmuType != fmi2CoSimulation
                                  ? "only co-simulation is supported" : "wrong GUID");
        return NULL;
    }
    c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    c->logging = loggingOn;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "LuGreFriction");
    set_start_values(&c->s);
    c->phase = INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst) inst->cb.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (inst->phase != INSTANTIATED) return fail(inst, "fmi2SetupExperiment", "not after instantiation");
    inst->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst->phase != INSTANTIATED) return fail(inst, "fmi2EnterInitializationMode", "not after instantiation");
    inst->phase = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    const char *problem;
    if (inst->phase != INITIALIZATION) return fail(inst, "fmi2ExitInitializationMode", "not in initialization mode");
    problem = lugre_check(&inst->s.p);
    if (problem) {
        inst->phase = FAILED;
        return fail(inst, "fmi2ExitInitializationMode", problem);
    }
    inst->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Instance *)c)->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    set_start_values(&inst->s);
    inst->phase = INSTANTIATED;
    return fmi2OK;
}

/* --- values ---------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    const State *s = &inst->s;
    size_t k;
    for (k = 0; k < nvr; k++) {
        switch (vr[k]) {
        case VR_V1: value[k] = s->v[0]; break;
        case VR_V2: value[k] = s->v[1]; break;
        case VR_F1: value[k] = output_force(s, 0); break;
        case VR_F2: value[k] = output_force(s, 1); break;
        case VR_SIGMA0: value[k] = s->p.sigma0; break;
        case VR_SIGMA1: value[k] = s->p.sigma1; break;
        case VR_SIGMA2: value[k] = s->p.sigma2; break;
        case VR_FC: value[k] = s->p.Fc; break;
        case VR_FS: value[k] = s->p.Fs; break;
        case VR_VS: value[k] = s->p.vs; break;
        case VR_Z1: value[k] = s->z[0]; break;
        case VR_Z2: value[k] = s->z[1]; break;
        default: return fail(inst, "fmi2GetReal", "unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    State *s = &inst->s;
    int configurable = inst->phase == INSTANTIATED || inst->phase == INITIALIZATION;
    size_t k;
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= VR_SIGMA0 && vr[k] <= VR_VS && !configurable)
            return fail(inst, "fmi2SetReal", "parameters are fixed after initialization");
        switch (vr[k]) {
        case VR_V1: s->v[0] = value[k]; break;
        case VR_V2: s->v[1] = value[k]; break;
        case VR_SIGMA0: s->p.sigma0 = value[k]; break;
        case VR_SIGMA1: s->p.sigma1 = value[k]; break;
        case VR_SIGMA2: s->p.sigma2 = value[k]; break;
        case VR_FC: s->p.Fc = value[k]; break;
        case VR_FS: s->p.Fs = value[k]; break;
        case VR_VS: s->p.vs = value[k]; break;
        default: return fail(inst, "fmi2SetReal", "not an input or parameter");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    for (k = 0; k < nvr; k++) {
        if (vr[k] != VR_ENABLED) return fail(inst, "fmi2GetBoolean", "unknown value reference");
        value[k] = inst->s.p.enabled ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    size_t k;
    for (k = 0; k < nvr; k++) {
        if (vr[k] != VR_ENABLED) return fail(inst, "fmi2SetBoolean", "unknown value reference");
        if (inst->phase != INSTANTIATED && inst->phase != INITIALIZATION)
            return fail(inst, "fmi2SetBoolean", "parameters are fixed after initialization");
        inst->s.p.enabled = value[k] != fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail((Instance *)c, "fmi2GetInteger", "no Integer variables") : fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail((Instance *)c, "fmi2SetInteger", "no Integer variables") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail((Instance *)c, "fmi2GetString", "no String variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr ? fail((Instance *)c, "fmi2SetString", "no String variables") : fmi2OK;
}

/* --- state (rollback) -------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!*FMUstate) {
        *FMUstate = inst->cb.allocateMemory(1, sizeof(State));
        if (!*FMUstate) return fail(inst, "fmi2GetFMUstate", "out of memory");
    }
    memcpy(*FMUstate, &inst->s, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (!FMUstate) return fail(inst, "fmi2SetFMUstate", "no state given");
    memcpy(&inst->s, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (FMUstate && *FMUstate) {
        inst->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)c;
    (void)FMUstate;
    *size = sizeof(unsigned) + sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *inst = (Instance *)c;
    unsigned magic = SERIAL_MAGIC;
    if (!FMUstate || size != sizeof magic + sizeof(State))
        return fail(inst, "fmi2SerializeFMUstate", "no state or wrong buffer size");
    memcpy(serializedState, &magic, sizeof magic);
    memcpy(serializedState + sizeof magic, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    unsigned magic;
    if (size != sizeof magic + sizeof(State))
        return fail(inst, "fmi2DeSerializeFMUstate", "not a state of this FMU (wrong size)");
    memcpy(&magic, serializedState, sizeof magic);
    if (magic != SERIAL_MAGIC) return fail(inst, "fmi2DeSerializeFMUstate", "not a state of this FMU");
    if (!*FMUstate) {
        *FMUstate = inst->cb.allocateMemory(1, sizeof(State));
        if (!*FMUstate) return fail(inst, "fmi2DeSerializeFMUstate", "out of memory");
    }
    memcpy(*FMUstate, serializedState + sizeof magic, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fail((Instance *)c, "fmi2GetDirectionalDerivative", "not provided");
}

/* --- co-simulation ------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    return nvr ? fail((Instance *)c, "fmi2SetRealInputDerivatives", "inputs are held (canInterpolateInputs=false)")
               : fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)order;
    (void)value;
    return nvr ? fail((Instance *)c, "fmi2GetRealOutputDerivatives", "not provided (maxOutputDerivativeOrder=0)")
               : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    State *s = &inst->s;
    double mean;
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst->phase != STEPPING) return fail(inst, "fmi2DoStep", "not after initialization");
    if (!(communicationStepSize > 0.0)) return fail(inst, "fmi2DoStep", "the step size must be positive");
    for (i = 0; i < 2; i++) {
        lugre_step(s->z[i], s->v[i], communicationStepSize, &s->p, &mean, &s->z[i]);
        s->force[i] = -mean;
    }
    s->time = currentCommunicationPoint + communicationStepSize;
    s->stepped = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail((Instance *)c, "fmi2CancelStep", "steps run synchronously");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetStatus", "steps run synchronously");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (s != fmi2LastSuccessfulTime) return fail(inst, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime");
    *value = inst->s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetIntegerStatus", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    if (s != fmi2Terminated) return fail(inst, "fmi2GetBooleanStatus", "only fmi2Terminated");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return fail((Instance *)c, "fmi2GetStringStatus", "no string status");
}
