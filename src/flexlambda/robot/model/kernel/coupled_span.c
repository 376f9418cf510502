/* The plant with its drives' LuGre friction and the EE load over a span of substeps, the drive force
 * held: what the monolithic reference (study/reference.py) does between two of its samples or records.
 * Each substep is the reference's Python step, call for call (model/coupled.py states it), so the
 * span gives its numbers to the bit, at a tenth of its cost per substep. */
#include "friction_drives.h"
#include "robot_blocks.h"

/* `count` substeps of dt from substep index i0 (substep i starts at t = i dt):
 *   the friction's step on the carts' velocities (qd[0..1]) -> F_fric (friction != NULL: its two drives,
 *   their bristles advanced in it),
 *   the load's mean over the substep -> fee (load != NULL, else 0),
 *   the plant's step with the cart forces u + F_fric and fee held (nsub Runge-Kutta substeps), time += dt,
 *   the plant's outputs q, qd, ree, strain.
 * F_fric keeps its value when friction is NULL. Returns 0; k + 1 if the plant's step k of the span failed
 * (time is that step's start); -(k + 1) if its outputs did. */
int lr_coupled_span(const double *p, double *x, double *q, double *qd, double *ree, double *strain,
                    lr_lugre_drives *friction, const lr_load_settings *load, const double *u,
                    long i0, int count, double dt, int nsub, double *F_fric, double *fee, double *time) {
    for (int k = 0; k < count; ++k) {
        const double t = (double)(i0 + k) * dt;
        if (friction) {
            friction->v[0] = qd[0];
            friction->v[1] = qd[1];
            friction->h = dt;
            lr_lugre_drives_step(friction);
            F_fric[0] = friction->force[0];
            F_fric[1] = friction->force[1];
        }
        if (load) {
            lr_load_mean(load, t, dt, fee);
        } else {
            fee[0] = fee[1] = 0.0;
        }
        const double F[2] = {u[0] + F_fric[0], u[1] + F_fric[1]};
        if (lr_plant_step(p, x, F, fee, dt, nsub)) return k + 1;
        *time += dt;
        if (lr_plant_outputs(p, x, q, qd, ree, strain)) return -(k + 1);
    }
    return 0;
}
