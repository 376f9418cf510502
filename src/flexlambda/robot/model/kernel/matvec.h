/*
 * y = A x in the summation order numpy's A @ x takes with OpenBLAS on x86-64
 * (dgemv: blocks of four in four FMA lanes, reduced (l0 + l2) + (l1 + l3),
 * then a fused tail; a single row as a plain sum).  The estimator and the
 * sensors use it so that they give their numpy statements' numbers to the bit
 * (the sensors mode's encoder rounding turns a last-bit difference into a
 * different reading).  Plain C99: fma() is libm's.
 */
#ifndef LR_MATVEC_H
#define LR_MATVEC_H

#include <math.h>

static inline double lr_dot(const double *a, const double *x, int n) {
    const int n4 = n & -4;
    double l0 = 0.0, l1 = 0.0, l2 = 0.0, l3 = 0.0;
    for (int j = 0; j < n4; j += 4) {
        l0 = fma(a[j], x[j], l0);
        l1 = fma(a[j + 1], x[j + 1], l1);
        l2 = fma(a[j + 2], x[j + 2], l2);
        l3 = fma(a[j + 3], x[j + 3], l3);
    }
    const double s = (l0 + l2) + (l1 + l3), *b = a + n4, *y = x + n4;
    switch (n - n4) {
    case 1: return fma(b[0], y[0], s);
    case 2: return s + fma(b[0], y[0], b[1] * y[1]);
    case 3: return s + fma(b[2], y[2], fma(b[0], y[0], b[1] * y[1]));
    default: return s;
    }
}

/* y (m) = A (m x n, row-major) x */
static inline void lr_matvec(const double *A, int m, int n, const double *x, double *y) {
    if (m == 1) {
        double s = 0.0;
        for (int j = 0; j < n; ++j) s += A[j] * x[j];
        y[0] = s;
        return;
    }
    for (int i = 0; i < m; ++i) y[i] = lr_dot(A + i * n, x, n);
}

/* out (n) = a + w (b - a), element by element: a schedule's blend of two gains */
static inline void lr_blend(const double *a, const double *b, double w, int n, double *out) {
    for (int i = 0; i < n; ++i) out[i] = a[i] + w * (b[i] - a[i]);
}

#endif
