#include "friction_drives.h"

void lr_lugre_drives_step(lr_lugre_drives *d) {
    for (int j = 0; j < d->n; ++j) {
        double mean, z_end;
        lugre_step(d->z[j], d->v[j], d->h, &d->p[j], &mean, &z_end);
        d->z[j] = z_end;
        d->force[j] = -mean;
    }
}

size_t lr_lugre_drives_size(void) { return sizeof(lr_lugre_drives); }
