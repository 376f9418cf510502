/* A point mass on a line, driven by a force held over each step: integrated exactly, or
 * with explicit Euler when the enumeration parameter integration is 2.
 * fail_at >= 0: the step that would pass it returns fmi3Error;
 * terminate_at >= 0: the step that reaches it asks the importer to terminate. */
#define N_FLOAT64 9
#define N_INT64 1
#define INSTANTIATION_TOKEN "{flexlambda-test-mass-fmi3}"

enum { TIME, M, X0, V0, F, X, V, FAIL_AT, TERMINATE_AT };
enum { INTEGRATION };                  /* Int64 parameters (vr N_FLOAT64 + index) */
enum { EXACT = 1, EXPLICIT_EULER = 2 };  /* values of the enumeration Integration */
static const char CAUSALITY[N_FLOAT64] = {'t', 'p', 'p', 'p', 'i', 'o', 'o', 'p', 'p'};

#include "fmu3_common.h"

static void model_initialize(ModelState *s) {
    memset(s->r, 0, sizeof(s->r));
    s->r[M] = 1.0;
    s->r[FAIL_AT] = -1.0;
    s->r[TERMINATE_AT] = -1.0;
    s->i64[INTEGRATION] = EXACT;
}

static void model_outputs(ModelState *s, int initializing) {
    if (initializing) { s->r[X] = s->r[X0]; s->r[V] = s->r[V0]; }
}

static fmi3Status model_step(Instance *c, double h, fmi3Boolean *terminate) {
    ModelState *s = &c->s;
    if (s->r[FAIL_AT] >= 0 && s->time + h > s->r[FAIL_AT] + 1e-12)
        return fail(c, "fail_at reached");
    double a = s->r[F] / s->r[M];
    switch (s->i64[INTEGRATION]) {
    case EXACT:
        s->r[X] += s->r[V] * h + 0.5 * a * h * h;
        break;
    case EXPLICIT_EULER:
        s->r[X] += s->r[V] * h;
        break;
    default:
        return fail(c, "integration = %lld is not an item of Integration", (long long)s->i64[INTEGRATION]);
    }
    s->r[V] += a * h;
    if (s->r[TERMINATE_AT] >= 0 && s->time + h >= s->r[TERMINATE_AT] - 1e-12) *terminate = fmi3True;
    return fmi3OK;
}
