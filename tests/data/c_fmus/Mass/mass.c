/* A point mass on a line, driven by a force held over each step (exact integration). */
#define N_REAL 7
#define N_INTEGER 0
#define MODEL_GUID "{flexlambda-test-mass}"
#include "fmu_common.h"

enum { M, X0, V0, F, X, V, FAIL_AT };

static void model_initialize(ModelState *s) {
    s->r[M] = 1.0; s->r[X0] = 0.0; s->r[V0] = 0.0; s->r[F] = 0.0; s->r[FAIL_AT] = -1.0;
    s->r[X] = 0.0; s->r[V] = 0.0;
}

static void model_outputs(ModelState *s) {
    if (s->initialization_mode) { s->r[X] = s->r[X0]; s->r[V] = s->r[V0]; }
}

static fmi2Status model_step(Instance *c, double h) {
    ModelState *s = &c->s;
    if (s->r[FAIL_AT] >= 0 && s->time + h > s->r[FAIL_AT] + 1e-12) {
        log_error(c, "fail_at reached");
        return fmi2Error;
    }
    double a = s->r[F] / s->r[M];
    s->r[X] += s->r[V] * h + 0.5 * a * h * h;
    s->r[V] += a * h;
    return fmi2OK;
}
