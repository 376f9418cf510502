/* A linear spring-damper between two bodies: stateless, direct feedthrough.
 * F1 = -k (x1 - x2 - l0) - d (v1 - v2), F2 = -F1 */
#define N_FLOAT64 10
#define INSTANTIATION_TOKEN "{flexlambda-test-spring-damper-fmi3}"

enum { TIME, K, D, L0, X1, V1, X2, V2, F1, F2 };
static const char CAUSALITY[N_FLOAT64] = {'t', 'p', 'p', 'p', 'i', 'i', 'i', 'i', 'o', 'o'};

#include "fmu3_common.h"

static void model_initialize(ModelState *s) {
    memset(s->r, 0, sizeof(s->r));
    s->r[K] = 1.0;
}

static void model_outputs(ModelState *s, int initializing) {
    double f = -s->r[K] * (s->r[X1] - s->r[X2] - s->r[L0]) - s->r[D] * (s->r[V1] - s->r[V2]);
    s->r[F1] = f;
    s->r[F2] = -f;
}

static fmi3Status model_step(Instance *c, double h, fmi3Boolean *terminate) { return fmi3OK; }
