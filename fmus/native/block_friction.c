/* The LuGreFriction block: the LuGre friction of both drives (fmus/c/LuGreFriction/sources/lugre.c).
   After a step the outputs are the mean force on each cart over it; before the first step,
   the instantaneous force for the velocities set then (as fmus/LuGreFriction.py). */
#include "block_variables.h"
#include "lugre.h"

typedef struct {
    LuGreParameters p;
    struct { double z[2]; } state; /* the bristles */
} Friction;

BLOCK_PLAIN_DATA(Friction)

int block_setup(BlockContext *c, double start_time) {
    Friction *f = c->data;
    const double *v = c->value;
    const char *problem;
    (void)start_time;
    f->p.sigma0 = v[VR_sigma0];
    f->p.sigma1 = v[VR_sigma1];
    f->p.sigma2 = v[VR_sigma2];
    f->p.Fc = v[VR_Fc];
    f->p.Fs = v[VR_Fs];
    f->p.vs = v[VR_vs];
    f->p.enabled = v[VR_enabled] != 0.0;
    problem = lugre_check(&f->p);
    if (problem) return block_fail(c, "LuGre friction: %s", problem);
    f->state.z[0] = f->state.z[1] = 0.0; /* bristles at rest */
    return 0;
}

int block_start_outputs(BlockContext *c) {
    Friction *f = c->data;
    c->value[VR_F_fric1] = -lugre_force(f->state.z[0], c->value[VR_v1], &f->p);
    c->value[VR_F_fric2] = -lugre_force(f->state.z[1], c->value[VR_v2], &f->p);
    return 0;
}

int block_step(BlockContext *c, double t, double h) {
    Friction *f = c->data;
    double mean;
    (void)t;
    lugre_step(f->state.z[0], c->value[VR_v1], h, &f->p, &mean, &f->state.z[0]);
    c->value[VR_F_fric1] = -mean;
    lugre_step(f->state.z[1], c->value[VR_v2], h, &f->p, &mean, &f->state.z[1]);
    c->value[VR_F_fric2] = -mean;
    return 0;
}
