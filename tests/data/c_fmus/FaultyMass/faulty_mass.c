/* The point mass of Mass/, with a fault on command: from fault_at on, doStep
 * fails (fault=1), segfaults (2), hangs (3), aborts (4) or exits the process (5).
 * The fault catalogue's tests swap it in wherever a crashing or hanging peer is wanted. */
#define N_REAL 7
#define N_INTEGER 1
#define MODEL_GUID "{flexlambda-test-faulty-mass}"
#include <signal.h>
#include <unistd.h>
#include "fmu_common.h"

enum { M, X0, V0, F, X, V, FAULT_AT };
enum { FAULT };

static void model_initialize(ModelState *s) {
    s->r[M] = 1.0; s->r[X0] = 0.0; s->r[V0] = 0.0; s->r[F] = 0.0; s->r[FAULT_AT] = -1.0;
    s->r[X] = 0.0; s->r[V] = 0.0;
    s->i[FAULT] = 0;
}

static void model_outputs(ModelState *s) {
    if (s->initialization_mode) { s->r[X] = s->r[X0]; s->r[V] = s->r[V0]; }
}

static fmi2Status model_step(Instance *c, double h) {
    ModelState *s = &c->s;
    if (s->i[FAULT] != 0 && s->r[FAULT_AT] >= 0 && s->time + h > s->r[FAULT_AT] + 1e-12) {
        switch (s->i[FAULT]) {
        case 1: log_error(c, "fault_at reached"); return fmi2Error;
        case 2: raise(SIGSEGV); break;
        case 3: for (;;) usleep(1000); break;   /* a signal only interrupts one sleep */
        case 4: abort(); break;
        case 5: _exit(3); break;
        }
    }
    double a = s->r[F] / s->r[M];
    s->r[X] += s->r[V] * h + 0.5 * a * h * h;
    s->r[V] += a * h;
    return fmi2OK;
}
