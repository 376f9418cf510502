/*
 * The law of lq-kf (control/lq_kf.py; the design in control/tracking_design.py,
 * docs/control.md §10): at sample k, with the filter's state x and disturbance w
 * and the force applied over the last sample u_last,
 *
 *     u = sat(u_ff + K [x - x_ff; u_last - u_ff_last; w - w_ff]),   sat: each drive within [-u_max, u_max],
 *
 * K (2 x (nx + 2 + nw), row-major), x_ff (nx), w_ff (nw) and u_ff (2) the rows of sample k
 * of the design's tables, u_ff_last the row of sample k - 1.  A pure function on
 * flat arrays; the sums in the order numpy's K @ xi takes (matvec.h).  Returns 0,
 * or -1 for sizes it cannot hold.
 */
#include "robot_blocks.h"
#include "matvec.h"

#define LQ_NMAX 64

int lr_tracking_law(int nx, int nw, const double *K, const double *x_ff, const double *u_ff,
                    const double *u_ff_last, const double *w_ff, const double *x, const double *u_last,
                    const double *w, double u_max, double *u) {
    if (nx < 1 || nw < 0 || nx + 2 + nw > LQ_NMAX) return -1;
    double xi[LQ_NMAX], du[2];
    for (int i = 0; i < nx; ++i) xi[i] = x[i] - x_ff[i];
    for (int i = 0; i < 2; ++i) xi[nx + i] = u_last[i] - u_ff_last[i];
    for (int i = 0; i < nw; ++i) xi[nx + 2 + i] = w[i] - w_ff[i];
    lr_matvec(K, 2, nx + 2 + nw, xi, du);
    for (int i = 0; i < 2; ++i) {
        const double v = u_ff[i] + du[i];
        u[i] = v > u_max ? u_max : (v < -u_max ? -u_max : v);
    }
    return 0;
}
