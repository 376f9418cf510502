/*
 * The correction of nlc-kf's filter (control/nlc_kf.py; the design in
 * control/disturbance_model.py, docs/control.md §8): with the prediction z^- in z,
 *
 *     z = z^- + K (y - C x^-),   x^- = z^-[0:nx],
 *
 * in place. A pure function on flat arrays: filter = [nz, ny, nx, C (ny x nx), K (nz x ny)],
 * row-major. Returns 0, or -1 for sizes it cannot hold.
 */
#define KF_NZMAX 64
#define KF_NYMAX 16

int lr_kf_correct(const double *filter, const double *y, double *z) {
    const int nz = (int)filter[0], ny = (int)filter[1], nx = (int)filter[2];
    if (nz > KF_NZMAX || ny > KF_NYMAX || nx < 1 || nx > nz || ny < 1) return -1;
    const double *C = filter + 3, *K = C + ny * nx;
    double innov[KF_NYMAX];
    for (int r = 0; r < ny; ++r) {
        double s = y[r];
        for (int c = 0; c < nx; ++c) s -= C[r * nx + c] * z[c];
        innov[r] = s;
    }
    for (int r = 0; r < nz; ++r) {
        double s = 0.0;
        for (int c = 0; c < ny; ++c) s += K[r * ny + c] * innov[c];
        z[r] += s;
    }
    return 0;
}
