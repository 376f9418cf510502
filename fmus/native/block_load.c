/* The EndEffectorLoad block: the EE force of eq. (19)-(20) (the kernel's loads.c). After a step the
   outputs are its mean over the step; before the first one, the force at the start time. */
#include "block_variables.h"
#include "robot_blocks.h"

typedef struct {
    lr_load_settings p;
    struct { double time; } state;
} Load;

BLOCK_PLAIN_DATA(Load)

int block_setup(BlockContext *c, double start_time) {
    Load *l = c->data;
    const double *v = c->value;
    l->p.A_sin = v[VR_A_sin];
    l->p.omega = v[VR_omega];
    l->p.A_step = v[VR_A_step];
    l->p.t_on = v[VR_t_on];
    l->p.t_off = v[VR_t_off];
    l->p.t_m = v[VR_t_m];
    l->p.dir_x = v[VR_dir_x];
    l->p.dir_y = v[VR_dir_y];
    l->p.enabled = v[VR_enabled] != 0.0;
    if (l->p.t_off < l->p.t_on)
        return block_fail(c, "EE force: step window ends before it starts (t_on=%g, t_off=%g)", l->p.t_on, l->p.t_off);
    l->state.time = start_time;
    return 0;
}

int block_start_outputs(BlockContext *c) {
    Load *l = c->data;
    double f[2];
    lr_load_force(&l->p, l->state.time, f);
    c->value[VR_f_ee_x] = f[0];
    c->value[VR_f_ee_y] = f[1];
    return 0;
}

int block_step(BlockContext *c, double t, double h) {
    Load *l = c->data;
    double f[2];
    if (lr_load_mean(&l->p, t, h, f) != 0) return block_fail(c, "EE force: a negative step");
    c->value[VR_f_ee_x] = f[0];
    c->value[VR_f_ee_y] = f[1];
    l->state.time = t + h;
    return 0;
}
