/* A linear spring-damper between two bodies: stateless, direct feedthrough. */
#define N_REAL 9
#define N_INTEGER 0
#define MODEL_GUID "{flexlambda-test-spring-damper}"
#include "fmu_common.h"

enum { K, D, X1, V1, X2, V2, F1, F2, L0 };

static void model_initialize(ModelState *s) {
    memset(s->r, 0, sizeof(s->r));
    s->r[K] = 1.0;
}

static void model_outputs(ModelState *s) {
    double f = -s->r[K] * (s->r[X1] - s->r[X2] - s->r[L0]) - s->r[D] * (s->r[V1] - s->r[V2]);
    s->r[F1] = f;
    s->r[F2] = -f;
}

static fmi2Status model_step(Instance *c, double h) { return fmi2OK; }
