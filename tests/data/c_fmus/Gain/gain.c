/* y = k * u + b: direct feedthrough, no state. */
#define N_REAL 4
#define N_INTEGER 0
#define MODEL_GUID "{flexlambda-test-gain}"
#include "fmu_common.h"

enum { K, B, U, Y };

static void model_initialize(ModelState *s) {
    s->r[K] = 1.0; s->r[B] = 0.0; s->r[U] = 0.0; s->r[Y] = 0.0;
}

static void model_outputs(ModelState *s) { s->r[Y] = s->r[K] * s->r[U] + s->r[B]; }

static fmi2Status model_step(Instance *c, double h) { return fmi2OK; }
