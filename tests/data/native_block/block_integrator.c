/* A toy block for the native builder's tests: y = x, x' = k u (exactly, u held over a step);
   `mode` "reset" starts x at x0, "keep" at 0; `on` false freezes x; `count` counts the steps. */
#include <string.h>

#include "block_variables.h"

typedef struct {
    double k;
    int on;
    struct { double x; double steps; } state;
} Integrator;

BLOCK_PLAIN_DATA(Integrator)

int block_setup(BlockContext *c, double start_time) {
    Integrator *g = c->data;
    const char *mode = c->text[block_variables[VR_mode].slot];
    (void)start_time;
    if (strcmp(mode, "reset") != 0 && strcmp(mode, "keep") != 0)
        return block_fail(c, "mode must be reset or keep, not '%s'", mode);
    g->k = c->value[VR_k];
    g->on = c->value[VR_on] != 0.0;
    g->state.x = strcmp(mode, "reset") == 0 ? c->value[VR_x0] : 0.0;
    return 0;
}

int block_start_outputs(BlockContext *c) {
    Integrator *g = c->data;
    c->value[VR_y] = g->state.x + c->value[VR_u] * 0.0;
    c->value[VR_count] = g->state.steps;
    return 0;
}

int block_step(BlockContext *c, double t, double h) {
    Integrator *g = c->data;
    (void)t;
    if (g->on) g->state.x += g->k * c->value[VR_u] * h;
    g->state.steps += 1.0;
    c->value[VR_y] = g->state.x;
    c->value[VR_count] = g->state.steps;
    return 0;
}
