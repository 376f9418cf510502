/* The LuGre friction of the drives: fmus/c/LuGreFriction/sources/lugre.c's update, for every drive in one
 * call (model/friction.py's LuGre.step and the monolithic reference's coupled span call it). */
#ifndef FRICTION_DRIVES_H
#define FRICTION_DRIVES_H

#include <stddef.h>

#include "lugre.h"

#define LR_DRIVES_MAX 4

typedef struct lr_lugre_drives {
    int n;                         /* drives, at most LR_DRIVES_MAX */
    double h;                      /* the step [s] */
    LuGreParameters p[LR_DRIVES_MAX];
    double z[LR_DRIVES_MAX];       /* the bristle states [m], advanced in place */
    double v[LR_DRIVES_MAX];       /* the velocities held over the step [m/s] */
    double force[LR_DRIVES_MAX];   /* out: -(the mean friction force over the step), the force on each cart [N] */
} lr_lugre_drives;

/* Each drive over the step d->h with its velocity d->v held (one argument: a call from Python stays cheap). */
void lr_lugre_drives_step(lr_lugre_drives *d);

/* sizeof(lr_lugre_drives), for the Python mirror (model/block_structs.py). */
size_t lr_lugre_drives_size(void);

#endif
