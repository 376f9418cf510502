/*
 * Compiled kernel of the flexible lambda robot model.
 *
 * Coordinates q = [s1, s2, alpha1, alpha2, qe_1..qe_n] (nq = 4 + n).
 * The long link is a floating-frame flexible body in the chord frame
 * (origin at the cart-1 joint, x-axis through the mid joint); the short link
 * is a rigid rod; both carts move along x.  The equations are written in
 * closed form from the link's shape integrals (see docs/model.md for the
 * derivation), so one evaluation costs well under a microsecond.
 *
 * This is a plain C library without the Python C-API: it is loaded with
 * ctypes, and the same shared object travels inside the FMUs.
 *
 * Parameter vector p (layout mirrored in model/native.py):
 *   p[0] n           p[1] m_cart1   p[2] m_cart2   p[3] L1 (EE on the link)
 *   p[4] a (mid joint on the link)  p[5] L2        p[6] m2 (short link)
 *   p[7] J2 (short link about its cart joint)      p[8] g_y
 *   p[9] mL (long link mass)        p[10] c0       p[11] I0
 *   then, NMAX entries each: S1, S2, phi_tip, strain_gauge; then NMAX*NMAX
 *   each: Mee, Kee, Dee.
 */
#include <math.h>
#include <string.h>

#include "robot_blocks.h"

#define NMAX LR_NMAX
#define PI 3.14159265358979323846
#define NQMAX (4 + NMAX)
#define OFF_S1 16
#define OFF_S2 (OFF_S1 + NMAX)
#define OFF_PHI (OFF_S2 + NMAX)
#define OFF_GAUGE (OFF_PHI + NMAX)
#define OFF_MEE (OFF_GAUGE + NMAX)
#define OFF_KEE (OFF_MEE + NMAX * NMAX)
#define OFF_DEE (OFF_KEE + NMAX * NMAX)
#define NPARAM (OFF_DEE + NMAX * NMAX)

int lr_nparam(void) { return NPARAM; }
int lr_nmax(void) { return NMAX; }

/* ---- small dense linear algebra ------------------------------------- */

/* In-place Cholesky of the SPD matrix A (n x n, row-major); 0 on success.
 * The diagonal holds the reciprocals 1 / L_jj: the solves then multiply,
 * and a division costs as much as the rest of a small solve. */
static int chol(double *A, int n) {
    for (int j = 0; j < n; ++j) {
        double d = A[j * n + j];
        for (int k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
        if (d <= 0.0) return -1;
        const double inv = 1.0 / sqrt(d);
        A[j * n + j] = inv;
        for (int i = j + 1; i < n; ++i) {
            double s = A[i * n + j];
            for (int k = 0; k < j; ++k) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s * inv;
        }
    }
    return 0;
}

/* Solve L L^T x = b in place (L from chol). */
static void chol_solve(const double *L, int n, double *b) {
    for (int i = 0; i < n; ++i) {
        double s = b[i];
        for (int k = 0; k < i; ++k) s -= L[i * n + k] * b[k];
        b[i] = s * L[i * n + i];
    }
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (int k = i + 1; k < n; ++k) s -= L[k * n + i] * b[k];
        b[i] = s * L[i * n + i];
    }
}

/* The multipliers of M x = b + C^T lambda, C x = g (C: 2 x n, g NULL for 0),
 * given L, the Cholesky factor of M (chol): on entry x0 holds b, on return
 * M^-1 b; X = M^-1 C^T (its two columns); lambda = (C X)^-1 (g - C x0).
 * Returns -2 when C M^-1 C^T is singular. */
static int multipliers(const double *L, const double *C, int n, const double *g, double *x0,
                       double X[2][NQMAX], double lambda[2]) {
    chol_solve(L, n, x0);
    for (int k = 0; k < 2; ++k) {
        memcpy(X[k], C + k * n, sizeof(double) * n);
        chol_solve(L, n, X[k]);
    }
    double W[4], r[2];
    for (int i = 0; i < 2; ++i) {
        r[i] = g ? g[i] : 0.0;
        for (int j = 0; j < n; ++j) r[i] -= C[i * n + j] * x0[j];
        for (int k = 0; k < 2; ++k) {
            double s = 0.0;
            for (int j = 0; j < n; ++j) s += C[i * n + j] * X[k][j];
            W[i * 2 + k] = s;
        }
    }
    const double det = W[0] * W[3] - W[1] * W[2];
    if (fabs(det) < 1e-300) return -2;
    lambda[0] = (W[3] * r[0] - W[1] * r[1]) / det;
    lambda[1] = (W[0] * r[1] - W[2] * r[0]) / det;
    return 0;
}

/* Solve the dense system A x = b (n x n, row-major) by Gaussian elimination
 * with partial pivoting; A and b are overwritten, x returned in b. */
static int gauss_solve(double *A, double *b, int n) {
    for (int c = 0; c < n; ++c) {
        int piv = c;
        double best = fabs(A[c * n + c]);
        for (int r = c + 1; r < n; ++r)
            if (fabs(A[r * n + c]) > best) { best = fabs(A[r * n + c]); piv = r; }
        if (best < 1e-300) return -1;
        if (piv != c) {
            for (int k = 0; k < n; ++k) { double t = A[c * n + k]; A[c * n + k] = A[piv * n + k]; A[piv * n + k] = t; }
            double t = b[c]; b[c] = b[piv]; b[piv] = t;
        }
        for (int r = c + 1; r < n; ++r) {
            double f = A[r * n + c] / A[c * n + c];
            if (f == 0.0) continue;
            for (int k = c; k < n; ++k) A[r * n + k] -= f * A[c * n + k];
            b[r] -= f * b[c];
        }
    }
    for (int r = n - 1; r >= 0; --r) {
        double s = b[r];
        for (int k = r + 1; k < n; ++k) s -= A[r * n + k] * b[k];
        b[r] = s / A[r * n + r];
    }
    return 0;
}

/* ---- kinematics ------------------------------------------------------ */

/* Loop closure: alpha1, alpha2 from s1, s2 on the branch below the rails
 * (mid joint at y < 0).  Returns -1 where the triangle cannot close. */
int lr_assemble(const double *p, double s1, double s2, double *alpha) {
    const double a = p[4], L2 = p[5];
    const double d = s1 - s2;
    if (fabs(d) < 1e-300) return -1;
    double ca = (L2 * L2 - a * a - d * d) / (2.0 * a * d);
    if (ca < -1.0 || ca > 1.0) return -1;
    double sa = -sqrt(1.0 - ca * ca);
    alpha[0] = atan2(sa, ca);
    alpha[1] = atan2(a * sa, d + a * ca);
    return 0;
}

/* c(q), its Jacobian C (2 x nq) and gamma = -dC/dt qd (acceleration level). */
int lr_constraint(const double *p, const double *q, const double *qd, double *c, double *C, double *gamma) {
    const int n = (int)p[0], nq = 4 + n;
    const double a = p[4], L2 = p[5];
    const double c1 = cos(q[2]), s1 = sin(q[2]), c2 = cos(q[3]), s2 = sin(q[3]);
    if (c) {
        c[0] = q[0] + a * c1 - q[1] - L2 * c2;
        c[1] = a * s1 - L2 * s2;
    }
    if (C) {
        memset(C, 0, sizeof(double) * 2 * nq);
        C[0] = 1.0; C[1] = -1.0; C[2] = -a * s1; C[3] = L2 * s2;
        C[nq + 2] = a * c1; C[nq + 3] = -L2 * c2;
    }
    if (gamma && qd) {
        const double w1 = qd[2] * qd[2], w2 = qd[3] * qd[3];
        gamma[0] = a * c1 * w1 - L2 * c2 * w2;
        gamma[1] = a * s1 * w1 - L2 * s2 * w2;
    }
    return 0;
}

/* EE position r (2), Jacobian J (2 x nq) and the velocity-product term
 * Jd_qd = dJ/dt qd (2), any of them may be NULL. */
int lr_ee(const double *p, const double *q, const double *qd, double *r, double *J, double *Jd_qd) {
    const int n = (int)p[0], nq = 4 + n;
    const double L1 = p[3];
    const double *phi = p + OFF_PHI;
    const double ca = cos(q[2]), sa = sin(q[2]);
    double w = 0.0, wd = 0.0;
    for (int i = 0; i < n; ++i) {
        w += phi[i] * q[4 + i];
        if (qd) wd += phi[i] * qd[4 + i];
    }
    if (r) {
        r[0] = q[0] + L1 * ca - w * sa;
        r[1] = L1 * sa + w * ca;
    }
    if (J) {
        memset(J, 0, sizeof(double) * 2 * nq);
        J[0] = 1.0;
        J[2] = -L1 * sa - w * ca;
        J[nq + 2] = L1 * ca - w * sa;
        for (int i = 0; i < n; ++i) {
            J[4 + i] = -sa * phi[i];
            J[nq + 4 + i] = ca * phi[i];
        }
    }
    if (Jd_qd && qd) {
        const double ad = qd[2];
        /* d/dt of J qd: -ad^2 * A [L1, w] - 2 ad * A e_x wd */
        Jd_qd[0] = -ad * ad * (L1 * ca - w * sa) - 2.0 * ad * ca * wd;
        Jd_qd[1] = -ad * ad * (L1 * sa + w * ca) - 2.0 * ad * sa * wd;
    }
    return 0;
}

/* Surface strain at the gauge. */
double lr_strain(const double *p, const double *q) {
    const int n = (int)p[0];
    double eps = 0.0;
    for (int i = 0; i < n; ++i) eps += p[OFF_GAUGE + i] * q[4 + i];
    return eps;
}

/* ---- dynamics -------------------------------------------------------- */

/* Mass matrix M (nq x nq) and f' = applied + elastic - quadratic velocity
 * forces (eq. 1 without B u and C^T lambda). */
int lr_mass_force(const double *p, const double *q, const double *qd, double *M, double *fp) {
    const int n = (int)p[0], nq = 4 + n;
    const double mc1 = p[1], mc2 = p[2], L2 = p[5], m2 = p[6], J2 = p[7], gy = p[8];
    const double mL = p[9], c0 = p[10], I0 = p[11];
    const double *S1 = p + OFF_S1, *S2 = p + OFF_S2;
    const double *Mee = p + OFF_MEE, *Kee = p + OFF_KEE, *Dee = p + OFF_DEE;
    const double ca = cos(q[2]), sa = sin(q[2]), c2 = cos(q[3]), s2 = sin(q[3]);
    const double *qe = q + 4, *qed = qd + 4;
    double S1q = 0.0, S1qd = 0.0, Mq[NMAX], qMq = 0.0, qMqd = 0.0;
    for (int i = 0; i < n; ++i) {
        S1q += S1[i] * qe[i];
        S1qd += S1[i] * qed[i];
        double s = 0.0;
        for (int j = 0; j < n; ++j) s += Mee[i * NMAX + j] * qe[j];
        Mq[i] = s;
        qMq += qe[i] * s;
        qMqd += qed[i] * s;
    }
    if (M) {
        memset(M, 0, sizeof(double) * nq * nq);
        M[0] = mc1 + mL;
        M[2] = M[2 * nq] = -(c0 * sa + S1q * ca);
        M[nq + 1] = mc2 + m2;
        M[nq + 3] = M[3 * nq + 1] = -0.5 * m2 * L2 * s2;
        M[2 * nq + 2] = I0 + qMq;
        M[3 * nq + 3] = J2;
        for (int i = 0; i < n; ++i) {
            M[4 + i] = M[(4 + i) * nq] = -sa * S1[i];
            M[2 * nq + 4 + i] = M[(4 + i) * nq + 2] = S2[i];
            for (int j = 0; j < n; ++j) M[(4 + i) * nq + 4 + j] = Mee[i * NMAX + j];
        }
    }
    if (fp) {
        const double ad = qd[2], a2d = qd[3];
        /* quadratic velocity terms k = int J^T (dJ/dt qd) dm, moved to the right */
        fp[0] = ad * ad * (c0 * ca - S1q * sa) + 2.0 * ad * ca * S1qd;
        fp[1] = 0.5 * m2 * L2 * c2 * a2d * a2d;
        fp[2] = -2.0 * ad * qMqd;
        fp[3] = 0.0;
        for (int i = 0; i < n; ++i) {
            double el = 0.0;
            for (int j = 0; j < n; ++j) el -= Kee[i * NMAX + j] * qe[j] + Dee[i * NMAX + j] * qed[j];
            fp[4 + i] = ad * ad * Mq[i] + el;
        }
        if (gy != 0.0) { /* in-plane gravity [0, g_y] */
            fp[2] += gy * (c0 * ca - S1q * sa);
            fp[3] += gy * 0.5 * m2 * L2 * c2;
            for (int i = 0; i < n; ++i) fp[4 + i] += gy * ca * S1[i];
        }
    }
    return 0;
}

/* The paper's eq. (3)-(4): with lambda = lambda_q + lambda_u u eliminated,
 * M qdd = f + B_u u.  Outputs M (nq x nq), f (nq), Bu (nq x 2), and if not
 * NULL lam_q (2) and lam_u (2 x 2). */
int lr_reduced(const double *p, const double *q, const double *qd, double *M, double *f, double *Bu,
               double *lam_q, double *lam_u) {
    const int n = (int)p[0], nq = 4 + n;
    double Mloc[NQMAX * NQMAX], L[NQMAX * NQMAX], fp[NQMAX], C[2 * NQMAX], gamma[2];
    lr_mass_force(p, q, qd, Mloc, fp);
    lr_constraint(p, q, qd, NULL, C, gamma);
    memcpy(L, Mloc, sizeof(double) * nq * nq);
    if (chol(L, nq)) return -1;
    /* M^-1 [f', C^T]; C M^-1 B needs no solve of its own: B = [e_1, e_2] and M is
     * symmetric, so (C M^-1 B)_rk = (M^-1 C^T)_kr */
    double Mf[NQMAX], MCt[2][NQMAX];
    memcpy(Mf, fp, sizeof(double) * nq);
    chol_solve(L, nq, Mf);
    for (int k = 0; k < 2; ++k) {
        memcpy(MCt[k], C + k * nq, sizeof(double) * nq);
        chol_solve(L, nq, MCt[k]);
    }
    /* W = C M^-1 C^T (2 x 2) */
    double W[4];
    for (int r = 0; r < 2; ++r)
        for (int k = 0; k < 2; ++k) {
            double s = 0.0;
            for (int i = 0; i < nq; ++i) s += C[r * nq + i] * MCt[k][i];
            W[r * 2 + k] = s;
        }
    const double det = W[0] * W[3] - W[1] * W[2];
    if (fabs(det) < 1e-300) return -2;
    const double Wi[4] = {W[3] / det, -W[1] / det, -W[2] / det, W[0] / det};
    double rq[2], lq[2], lu[4];
    for (int r = 0; r < 2; ++r) {
        double s = gamma[r];
        for (int i = 0; i < nq; ++i) s -= C[r * nq + i] * Mf[i];
        rq[r] = s;
    }
    lq[0] = Wi[0] * rq[0] + Wi[1] * rq[1];
    lq[1] = Wi[2] * rq[0] + Wi[3] * rq[1];
    for (int k = 0; k < 2; ++k) { /* column k of lambda_u = -W^-1 C M^-1 B e_k */
        const double cb0 = MCt[0][k], cb1 = MCt[1][k];
        lu[0 * 2 + k] = -(Wi[0] * cb0 + Wi[1] * cb1);
        lu[1 * 2 + k] = -(Wi[2] * cb0 + Wi[3] * cb1);
    }
    if (M) memcpy(M, Mloc, sizeof(double) * nq * nq);
    if (f)
        for (int i = 0; i < nq; ++i) f[i] = fp[i] + C[i] * lq[0] + C[nq + i] * lq[1];
    if (Bu)
        for (int i = 0; i < nq; ++i)
            for (int k = 0; k < 2; ++k)
                Bu[i * 2 + k] = (i == k ? 1.0 : 0.0) + C[i] * lu[k] + C[nq + i] * lu[2 + k];
    if (lam_q) { lam_q[0] = lq[0]; lam_q[1] = lq[1]; }
    if (lam_u) memcpy(lam_u, lu, sizeof(double) * 4);
    return 0;
}

/* Accelerations under applied generalized forces Q (nq) besides f':
 * solves M qdd = f' + Q + C^T lambda, C qdd = gamma.  lambda may be NULL. */
int lr_accel(const double *p, const double *q, const double *qd, const double *Q, double *qdd, double *lambda) {
    const int n = (int)p[0], nq = 4 + n;
    double M[NQMAX * NQMAX], fp[NQMAX], C[2 * NQMAX], gamma[2];
    lr_mass_force(p, q, qd, M, fp);
    lr_constraint(p, q, qd, NULL, C, gamma);
    if (chol(M, nq)) return -1;
    double a0[NQMAX], X[2][NQMAX], l[2];
    for (int i = 0; i < nq; ++i) a0[i] = fp[i] + (Q ? Q[i] : 0.0);
    if (multipliers(M, C, nq, gamma, a0, X, l)) return -2;
    for (int i = 0; i < nq; ++i) qdd[i] = a0[i] + X[0][i] * l[0] + X[1][i] * l[1];
    if (lambda) { lambda[0] = l[0]; lambda[1] = l[1]; }
    return 0;
}

/* ---- the plant in independent coordinates ---------------------------- */
/*
 * The plant integrates the independent coordinates x = [s1, s2, qe, s1d, s2d,
 * qed] (dimension 2 * (2 + n)); alpha1, alpha2 and their rates follow from the
 * loop closure in closed form, so the constraint holds to round-off at every
 * step (coordinate partitioning instead of stabilization).
 */

/* Full q, qd from the independent state. */
int lr_expand(const double *p, const double *x, double *q, double *qd) {
    const int n = (int)p[0], m = 2 + n;
    const double a = p[4], L2 = p[5];
    q[0] = x[0]; q[1] = x[1];
    if (lr_assemble(p, x[0], x[1], q + 2)) return -1;
    for (int i = 0; i < n; ++i) q[4 + i] = x[2 + i];
    if (qd) {
        const double *v = x + m;
        /* C qd = 0 for the angle rates: [-a s1, L2 s2; a c1, -L2 c2] [a1d a2d] = [s2d - s1d, 0] */
        const double A11 = -a * sin(q[2]), A12 = L2 * sin(q[3]), A21 = a * cos(q[2]), A22 = -L2 * cos(q[3]);
        const double det = A11 * A22 - A12 * A21;
        if (fabs(det) < 1e-300) return -2;
        const double r0 = v[1] - v[0];
        qd[0] = v[0]; qd[1] = v[1];
        qd[2] = A22 * r0 / det;
        qd[3] = -A21 * r0 / det;
        for (int i = 0; i < n; ++i) qd[4 + i] = v[2 + i];
    }
    return 0;
}

/* dx/dt of the independent state under cart forces F (2: drive + friction)
 * and an EE force fee (2). */
int lr_plant_rhs(const double *p, const double *x, const double *F, const double *fee, double *dx) {
    const int n = (int)p[0], m = 2 + n, nq = 4 + n;
    double q[NQMAX], qd[NQMAX], Q[NQMAX], J[2 * NQMAX], qdd[NQMAX];
    if (lr_expand(p, x, q, qd)) return -1;
    memset(Q, 0, sizeof(double) * nq);
    Q[0] = F[0]; Q[1] = F[1];
    if (fee && (fee[0] != 0.0 || fee[1] != 0.0)) {
        lr_ee(p, q, NULL, NULL, J, NULL);
        for (int i = 0; i < nq; ++i) Q[i] += J[i] * fee[0] + J[nq + i] * fee[1];
    }
    if (lr_accel(p, q, qd, Q, qdd, NULL)) return -2;
    for (int i = 0; i < m; ++i) dx[i] = x[m + i];
    dx[m] = qdd[0]; dx[m + 1] = qdd[1];
    for (int i = 0; i < n; ++i) dx[m + 2 + i] = qdd[4 + i];
    return 0;
}

/* Advance x over h with nsub classical Runge-Kutta substeps, the inputs held.
 * Returns 0, or a negative code where the mechanism cannot assemble. */
int lr_plant_step(const double *p, double *x, const double *F, const double *fee, double h, int nsub) {
    const int n = (int)p[0], dim = 2 * (2 + n);
    double k1[2 * NQMAX], k2[2 * NQMAX], k3[2 * NQMAX], k4[2 * NQMAX], xt[2 * NQMAX];
    const double dt = h / nsub;
    for (int s = 0; s < nsub; ++s) {
        int err = lr_plant_rhs(p, x, F, fee, k1);
        for (int i = 0; i < dim; ++i) xt[i] = x[i] + 0.5 * dt * k1[i];
        err |= lr_plant_rhs(p, xt, F, fee, k2);
        for (int i = 0; i < dim; ++i) xt[i] = x[i] + 0.5 * dt * k2[i];
        err |= lr_plant_rhs(p, xt, F, fee, k3);
        for (int i = 0; i < dim; ++i) xt[i] = x[i] + dt * k3[i];
        err |= lr_plant_rhs(p, xt, F, fee, k4);
        if (err) return -1;
        for (int i = 0; i < dim; ++i) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    return 0;
}

/* Outputs of the plant for the independent state x: q (nq), qd (nq),
 * r_ee (2), strain (1), in one call. */
int lr_plant_outputs(const double *p, const double *x, double *q, double *qd, double *ree, double *strain) {
    if (lr_expand(p, x, q, qd)) return -1;
    lr_ee(p, q, NULL, ree, NULL, NULL);
    *strain = lr_strain(p, q);
    return 0;
}

/* ---- output inversion (servo-constraints) ----------------------------- */
/*
 * Given the elastic state (qe, qed) and the desired EE position, velocity and
 * acceleration (yd, yd_d, yd_dd), find the configuration q, qd consistent with
 * c = 0 and r_ee(q) = yd, then solve the square system
 *     M qdd - B u - C^T lambda = f',   C qdd = gamma,   J qdd = yd_dd - Jd qd
 * for qdd, u, lambda, with an optional applied generalized force Qext (nq,
 * NULL for none) added to f'.  Returns 0, or negative where the output is
 * unreachable.
 */
int lr_servo(const double *p, const double *qe, const double *qed, const double *yd, const double *yd_d,
             const double *yd_dd, const double *Qext, double *q, double *qd, double *qdd, double *u) {
    const int n = (int)p[0], nq = 4 + n, N = nq + 4;
    const double L1 = p[3], a = p[4], L2 = p[5];
    const double *phi = p + OFF_PHI;
    double w = 0.0;
    for (int i = 0; i < n; ++i) { w += phi[i] * qe[i]; q[4 + i] = qe[i]; qd[4 + i] = qed[i]; }
    /* EE = [s1,0] + A(alpha1)[L1, w]: its y-coordinate fixes alpha1 + beta. */
    const double rho = sqrt(L1 * L1 + w * w), beta = atan2(w, L1);
    const double sy = yd[1] / rho;
    if (sy < -1.0 || sy > 1.0) return -1;
    /* branch: the EE below the rails, link pointing to -x (cos(alpha1+beta) < 0);
     * the angle in (-pi, 0) as lr_assemble's atan2 gives it */
    const double th = -PI - asin(sy);
    q[2] = th - beta;
    q[0] = yd[0] - rho * cos(th);
    /* cart 2 from the triangle: mid joint at s1 + a e(alpha1) at distance L2 from (s2, 0) */
    const double my = a * sin(q[2]);
    const double ratio = my / L2;
    if (ratio < -1.0 || ratio > 1.0) return -2;
    const double mx = q[0] + a * cos(q[2]);
    const double dx = sqrt(L2 * L2 - my * my); /* cart 2 at mid.x - dx: the s1 > s2 branch */
    q[1] = mx - dx;
    q[3] = atan2(my, dx);
    /* velocities: C qd = 0, J qd = yd_d with qed given -> 4 equations for s1d, s2d, a1d, a2d */
    double C[2 * NQMAX], J[2 * NQMAX], A[16], b[4];
    lr_constraint(p, q, NULL, NULL, C, NULL);
    lr_ee(p, q, NULL, NULL, J, NULL);
    for (int r = 0; r < 2; ++r) {
        double sc = 0.0, sj = 0.0;
        for (int i = 0; i < n; ++i) { sc += C[r * nq + 4 + i] * qed[i]; sj += J[r * nq + 4 + i] * qed[i]; }
        for (int k = 0; k < 4; ++k) { A[r * 4 + k] = C[r * nq + k]; A[(2 + r) * 4 + k] = J[r * nq + k]; }
        b[r] = -sc;
        b[2 + r] = yd_d[r] - sj;
    }
    if (gauss_solve(A, b, 4)) return -3;
    for (int k = 0; k < 4; ++k) qd[k] = b[k];
    /* accelerations and inputs */
    double M[NQMAX * NQMAX], fp[NQMAX], gamma[2], Jd[2];
    double K[(NQMAX + 4) * (NQMAX + 4)], rhs[NQMAX + 4];
    lr_mass_force(p, q, qd, M, fp);
    lr_constraint(p, q, qd, NULL, C, gamma);
    lr_ee(p, q, qd, NULL, J, Jd);
    memset(K, 0, sizeof(double) * N * N);
    /* unknowns: [qdd (nq), u (2), lambda (2)] */
    for (int i = 0; i < nq; ++i) {
        for (int j = 0; j < nq; ++j) K[i * N + j] = M[i * nq + j];
        if (i < 2) K[i * N + nq + i] = -1.0;
        K[i * N + nq + 2] = -C[i];
        K[i * N + nq + 3] = -C[nq + i];
        rhs[i] = fp[i] + (Qext ? Qext[i] : 0.0);
    }
    for (int r = 0; r < 2; ++r) {
        for (int j = 0; j < nq; ++j) {
            K[(nq + r) * N + j] = C[r * nq + j];
            K[(nq + 2 + r) * N + j] = J[r * nq + j];
        }
        rhs[nq + r] = gamma[r];
        rhs[nq + 2 + r] = yd_dd[r] - Jd[r];
    }
    if (gauss_solve(K, rhs, N)) return -4;
    for (int i = 0; i < nq; ++i) qdd[i] = rhs[i];
    u[0] = rhs[nq];
    u[1] = rhs[nq + 1];
    return 0;
}

/* lr_servo over N points stored row by row; returns 0 or -(1 + index) of the
 * first point that is out of reach. */
int lr_servo_batch(const double *p, int N, const double *qe, const double *qed, const double *yd,
                   const double *yd_d, const double *yd_dd, double *q, double *qd, double *qdd, double *u) {
    const int n = (int)p[0], nq = 4 + n;
    for (int k = 0; k < N; ++k) {
        if (lr_servo(p, qe + k * n, qed + k * n, yd + 2 * k, yd_d + 2 * k, yd_dd + 2 * k, NULL, q + k * nq,
                     qd + k * nq, qdd + k * nq, u + 2 * k))
            return -(1 + k);
    }
    return 0;
}

/* The EE (2 per point, into r) of the rigid mechanism (qe = 0) with the carts at s1[k], s2[k], k < N:
 * lr_assemble, then lr_ee's position. -(1 + k) if the mechanism cannot close at point k. */
int lr_rigid_ee_batch(const double *p, int N, const double *s1, const double *s2, double *r) {
    double q[NQMAX] = {0.0}, qd[NQMAX] = {0.0}, J[2 * NQMAX], Jd_qd[2];
    for (int k = 0; k < N; ++k) {
        q[0] = s1[k];
        q[1] = s2[k];
        if (lr_assemble(p, s1[k], s2[k], q + 2)) return -(1 + k);
        lr_ee(p, q, qd, r + 2 * k, J, Jd_qd);
    }
    return 0;
}

/* x = B_u^+ r = (B_u^T B_u)^-1 B_u^T r (2), B_u nq x 2 row-major: the drives' share of a generalized
 * force r (nq); -2 where B_u has no full column rank. */
static int drives_share(const double *Bu, int nq, const double *r, double *x) {
    double BtB[4] = {0.0, 0.0, 0.0, 0.0}, Btr[2] = {0.0, 0.0};
    for (int i = 0; i < nq; ++i) {
        const double b0 = Bu[i * 2], b1 = Bu[i * 2 + 1];
        BtB[0] += b0 * b0; BtB[1] += b0 * b1; BtB[3] += b1 * b1;
        Btr[0] += b0 * r[i]; Btr[1] += b1 * r[i];
    }
    BtB[2] = BtB[1];
    const double det = BtB[0] * BtB[3] - BtB[1] * BtB[2];
    if (fabs(det) < 1e-300) return -2;
    x[0] = (BtB[3] * Btr[0] - BtB[1] * Btr[1]) / det;
    x[1] = (BtB[0] * Btr[1] - BtB[2] * Btr[0]) / det;
    return 0;
}

int lr_angle_rows(const double *C, int nq, double *Ta) {
    const int m = nq - 2;
    const double a = C[2], b = C[3], c = C[nq + 2], d = C[nq + 3], det = a * d - b * c;
    for (int j = 0; j < m; ++j) {
        const int col = j < 2 ? j : j + 2; /* p's coordinate j in q */
        Ta[j] = (b * C[nq + col] - d * C[col]) / det;
        Ta[m + j] = (c * C[col] - a * C[nq + col]) / det;
    }
    return fabs(det) < 1e-300 ? -1 : 0;
}

/* B F + J^T f at q: the generalized force of the cart forces F (2) and the EE force f (2). */
static void applied_force(const double *p, const double *q, const double *F, const double *f, double *Q) {
    const int nq = 4 + (int)p[0];
    double J[2 * NQMAX];
    lr_ee(p, q, NULL, NULL, J, NULL);
    for (int i = 0; i < nq; ++i) Q[i] = J[i] * f[0] + J[nq + i] * f[1];
    Q[0] += F[0];
    Q[1] += F[1];
}

/* The study's true disturbance (study/estimates.py) at N recorded configurations
 * q (N x nq): the cart forces F and EE forces f (N x 2 each) as the generalized
 * force on the independent coordinates p = [s1, s2, qe], Q_p = T^T (B F + J^T f)
 * (N x (2 + n)), T = dq/dp the map with C T = 0: T's rows of the angles are
 * -C_alpha^-1 C_p, those of p the identity. */
int lr_true_disturbance_batch(const double *p, int N, const double *q, const double *F, const double *f,
                              double *Qp) {
    const int n = (int)p[0], nq = 4 + n, m = 2 + n;
    double C[2 * NQMAX], Q[NQMAX], Ta[2 * NQMAX];
    for (int k = 0; k < N; ++k) {
        const double *qk = q + (size_t)k * nq;
        lr_constraint(p, qk, NULL, NULL, C, NULL);
        applied_force(p, qk, F + 2 * k, f + 2 * k, Q);
        if (lr_angle_rows(C, nq, Ta)) return -(1 + k);
        for (int j = 0; j < m; ++j) {
            const int col = j < 2 ? j : j + 2; /* p's coordinate in q */
            Qp[(size_t)k * m + j] = Q[col] + Ta[j] * Q[2] + Ta[m + j] * Q[3];
        }
    }
    return 0;
}

/* What eq. (10) sees of the cart forces F and the EE forces f (N x 2 each) at N
 * states x = [q, qd] (N x 2 nq), projected on the drives as eq. (12) does:
 * d = M (q''(with them) - q''(without)), d_a = (B_u^T B_u)^-1 B_u^T d (N x 2;
 * study/reference.py's Lyapunov probe). */
int lr_actuated_disturbance_batch(const double *p, int N, const double *x, const double *F, const double *f,
                                  double *d_a) {
    const int nq = 4 + (int)p[0];
    double M[NQMAX * NQMAX], Bu[2 * NQMAX], Q[NQMAX], with_[NQMAX], without[NQMAX];
    for (int k = 0; k < N; ++k) {
        const double *q = x + (size_t)k * 2 * nq, *qd = q + nq;
        if (lr_reduced(p, q, qd, M, NULL, Bu, NULL, NULL)) return -(1 + k);
        applied_force(p, q, F + 2 * k, f + 2 * k, Q);
        if (lr_accel(p, q, qd, Q, with_, NULL) || lr_accel(p, q, qd, NULL, without, NULL)) return -(1 + k);
        double dq[NQMAX], d[NQMAX];
        for (int i = 0; i < nq; ++i) dq[i] = with_[i] - without[i];
        for (int i = 0; i < nq; ++i) {
            double s = 0.0;
            for (int j = 0; j < nq; ++j) s += M[i * nq + j] * dq[j];
            d[i] = s;
        }
        if (drives_share(Bu, nq, d, d_a + 2 * k)) return -(1 + k);
    }
    return 0;
}

/* ---- control laws ------------------------------------------------------ */
/*
 * The sampled controllers evaluate these once per sample; in numpy the same
 * few dozen operations on 6-vectors cost a microsecond each.
 */

/* The paper's eq. (5), the nonlinear controller, at x = [q, qd] (2 nq):
 *     u = B_u^+ (M (qdd_d - K_P e - K_D e') - f - d),   e = q - q_d,
 * M, f, B_u of eq. (4) at (q, qd), B_u^+ = (B_u^T B_u)^-1 B_u^T the left
 * inverse (B_u has full column rank).  ref = [q_d, qd_d, qdd_d] (3 nq);
 * gains = [K_P, K_D] (2 nq x nq, row-major).  Q (nq, NULL for none) is a
 * known applied generalized force (an observer's estimate); d is what it
 * adds to eq. (4): Q and the constraint force it causes.  Output out (8): u
 * (2), then what the paper's observer (eq. 15) needs at this sample: the
 * actuated block M[:2, :2] (4, row-major) and e'_a = qd[:2] - qd_d[:2] (2). */
int lr_nlc_law(const double *p, const double *x, const double *ref, const double *gains, const double *Q,
               double *out) {
    const int n = (int)p[0], nq = 4 + n;
    const double *q = x, *qd = x + nq, *q_d = ref, *qd_d = ref + nq, *qdd_d = ref + 2 * nq;
    const double *KP = gains, *KD = gains + nq * nq;
    double M[NQMAX * NQMAX], f[NQMAX], Bu[2 * NQMAX];
    if (lr_reduced(p, q, qd, M, f, Bu, NULL, NULL)) return -1;
    double e[NQMAX], ed[NQMAX], a[NQMAX], rhs[NQMAX];
    for (int i = 0; i < nq; ++i) { e[i] = q[i] - q_d[i]; ed[i] = qd[i] - qd_d[i]; }
    for (int i = 0; i < nq; ++i) { /* a = qdd_d - K_P e - K_D e' */
        double s = qdd_d[i];
        for (int j = 0; j < nq; ++j) s -= KP[i * nq + j] * e[j] + KD[i * nq + j] * ed[j];
        a[i] = s;
    }
    for (int i = 0; i < nq; ++i) {
        double s = 0.0;
        for (int j = 0; j < nq; ++j) s += M[i * nq + j] * a[j];
        rhs[i] = s - f[i];
    }
    if (Q) { /* d = Q + C^T lambda, lambda = -(C M^-1 C^T)^-1 C M^-1 Q */
        double L[NQMAX * NQMAX], C[2 * NQMAX], MQ[NQMAX], MCt[2][NQMAX], l[2];
        lr_constraint(p, q, NULL, NULL, C, NULL);
        memcpy(L, M, sizeof(double) * nq * nq);
        if (chol(L, nq)) return -1;
        memcpy(MQ, Q, sizeof(double) * nq);
        if (multipliers(L, C, nq, NULL, MQ, MCt, l)) return -2;
        for (int i = 0; i < nq; ++i) rhs[i] -= Q[i] + C[i] * l[0] + C[nq + i] * l[1];
    }
    if (drives_share(Bu, nq, rhs, out)) return -2;
    out[2] = M[0]; out[3] = M[1]; out[4] = M[nq]; out[5] = M[nq + 1];
    out[6] = ed[0]; out[7] = ed[1];
    return 0;
}

/* Drive forces u (2) that give the rigid mechanism (qe = 0, qe' = 0) at
 * (q, qd) the cart accelerations s_acc (2): the rigid rows of eq. (1) with the
 * constraint at acceleration level, for [alpha'' (2), u (2), lambda (2)]. */
static int rigid_drive_forces(const double *p, const double *q, const double *qd, const double *s_acc,
                              double *u) {
    const int n = (int)p[0], nq = 4 + n;
    double qr[NQMAX], qdr[NQMAX], M[NQMAX * NQMAX], fp[NQMAX], C[2 * NQMAX], gamma[2];
    memset(qr, 0, sizeof(double) * nq);
    memset(qdr, 0, sizeof(double) * nq);
    memcpy(qr, q, sizeof(double) * 4);
    memcpy(qdr, qd, sizeof(double) * 4);
    lr_mass_force(p, qr, qdr, M, fp);
    lr_constraint(p, qr, qdr, NULL, C, gamma);
    double K[36], rhs[6];
    memset(K, 0, sizeof K);
    for (int i = 0; i < 4; ++i) {
        K[i * 6 + 0] = M[i * nq + 2];
        K[i * 6 + 1] = M[i * nq + 3];
        K[i * 6 + 4] = -C[i];
        K[i * 6 + 5] = -C[nq + i];
        rhs[i] = fp[i] - M[i * nq] * s_acc[0] - M[i * nq + 1] * s_acc[1];
    }
    K[0 * 6 + 2] = K[1 * 6 + 3] = -1.0;
    for (int r = 0; r < 2; ++r) {
        K[(4 + r) * 6 + 0] = C[r * nq + 2];
        K[(4 + r) * 6 + 1] = C[r * nq + 3];
        rhs[4 + r] = gamma[r] - C[r * nq] * s_acc[0] - C[r * nq + 1] * s_acc[1];
    }
    if (gauss_solve(K, rhs, 6)) return -1;
    u[0] = rhs[2];
    u[1] = rhs[3];
    return 0;
}

/* The ``fl`` controller, computed torque on the carts with the rigid model, at
 * x = [q, qd]: the drive forces that give the rigid mechanism the cart
 * accelerations s'' = s''_d - kp (s - s_d) - kd (s' - s'_d).
 * ref = [q_d, qd_d, qdd_d] (3 nq) of the rigid feedforward; output u (2). */
int lr_fl_law(const double *p, const double *x, const double *ref, double kp, double kd, double *u) {
    const int nq = 4 + (int)p[0];
    const double *q = x, *qd = x + nq, *q_d = ref, *qd_d = ref + nq, *qdd_d = ref + 2 * nq;
    double s_acc[2];
    for (int i = 0; i < 2; ++i) s_acc[i] = qdd_d[i] - kp * (q[i] - q_d[i]) - kd * (qd[i] - qd_d[i]);
    return rigid_drive_forces(p, q, qd, s_acc, u);
}

/* ``nlc-dob`` at one sample, the paper's eq. (13)-(15): u = eq. (5) - d_hat,
 * then d_hat advanced over the sample that starts, d_hat += h H^-1 M_a^-T P e'_a.
 * observer = [h H^-1 (4), P (4), d_hat (2)], row-major, d_hat updated in place.
 * Output out (4): u (2) and the d_hat it subtracted (2). */
int lr_nlc_dob_law(const double *p, const double *x, const double *ref, const double *gains, double *observer,
                   double *out) {
    double law[8];
    const int err = lr_nlc_law(p, x, ref, gains, NULL, law);
    if (err) return err;
    const double *G = observer, *P = observer + 4;
    double *d = observer + 8;
    out[0] = law[0] - d[0];
    out[1] = law[1] - d[1];
    out[2] = d[0];
    out[3] = d[1];
    const double m11 = law[2], m12 = law[3], m21 = law[4], m22 = law[5], e1 = law[6], e2 = law[7];
    const double v1 = P[0] * e1 + P[1] * e2, v2 = P[2] * e1 + P[3] * e2;
    /* w = M_a^-T v by Cramer's rule, M_a^T = [[m11, m21], [m12, m22]] */
    const double det = m11 * m22 - m21 * m12;
    if (fabs(det) < 1e-300) return -2;
    const double w1 = (m22 * v1 - m21 * v2) / det, w2 = (m11 * v2 - m12 * v1) / det;
    d[0] += G[0] * w1 + G[1] * w2;
    d[1] += G[2] * w1 + G[3] * w2;
    return 0;
}

/* ---- nlc-mdob: the momentum observer and the load-carrying reference ---- */
/*
 * The observer's state, one array: observer = [h, L, u (2), x0 (2 nq), a0 (m),
 * d_hat (m), Q (nq)], m = 2 + n the independent coordinates p = [s1, s2, qe]:
 * u the drive force held since the last commit, x0 = [q, qd] and a0 = p''
 * (the model's, with d_hat applied) at that sample, the estimate d_hat and Q
 * its full-coordinate force (d_hat on s and qe, zero on the angles).
 * control/observers.py states the update in numpy.
 */
#define OBS_U 2
#define OBS_X0 4

/* p'' at x = [q, qd] under the estimate and the drive force u: a (m). */
static int momentum_acceleration(const double *p, const double *x, const double *Q, const double *u, double *a) {
    const int n = (int)p[0], nq = 4 + n;
    double Qu[NQMAX], qdd[NQMAX];
    memcpy(Qu, Q, sizeof(double) * nq);
    Qu[0] += u[0];
    Qu[1] += u[1];
    if (lr_accel(p, x, x + nq, Qu, qdd, NULL)) return -1;
    a[0] = qdd[0]; a[1] = qdd[1];
    for (int i = 0; i < n; ++i) a[2 + i] = qdd[4 + i];
    return 0;
}

/* Correct d_hat with the measurement x = [q, qd]: the velocity the model
 * predicts over the sample (trapezoidal, a0 and p'' at x under the held u) is
 * compared with the measured one, and the momentum mismatch M_r (p' - pred),
 * M_r = T^T M T, T = dq/dp, moves d_hat by L / h of it. */
int lr_momentum_correct(const double *p, const double *x, double *observer) {
    const int n = (int)p[0], nq = 4 + n, m = 2 + n;
    const double h = observer[0], L = observer[1], *u = observer + OBS_U;
    const double *x0 = observer + OBS_X0, *a0 = x0 + 2 * nq;
    double *d = observer + OBS_X0 + 2 * nq + m, *Q = d + m;
    const double *qd = x + nq, *qd0 = x0 + nq;
    int sel[NQMAX]; /* independent -> full coordinate */
    sel[0] = 0; sel[1] = 1;
    for (int i = 0; i < n; ++i) sel[2 + i] = 4 + i;
    double a1[NQMAX], mis[NQMAX];
    if (momentum_acceleration(p, x, Q, u, a1)) return -1;
    for (int j = 0; j < m; ++j) mis[j] = qd[sel[j]] - (qd0[sel[j]] + 0.5 * h * (a0[j] + a1[j]));
    /* T's angle rows (C T = 0; its other rows the identity) */
    double M[NQMAX * NQMAX], C[2 * NQMAX], T[2 * NQMAX];
    lr_mass_force(p, x, qd, M, NULL);
    lr_constraint(p, x, NULL, NULL, C, NULL);
    if (lr_angle_rows(C, nq, T)) return -2;
    const double *Ta[2] = {T, T + m};
    double w[NQMAX], Mw[NQMAX];
    for (int j = 0; j < m; ++j) w[sel[j]] = mis[j];
    for (int r = 0; r < 2; ++r) {
        double s = 0.0;
        for (int j = 0; j < m; ++j) s += Ta[r][j] * mis[j];
        w[2 + r] = s;
    }
    for (int i = 0; i < nq; ++i) {
        double s = 0.0;
        for (int k = 0; k < nq; ++k) s += M[i * nq + k] * w[k];
        Mw[i] = s;
    }
    for (int j = 0; j < m; ++j) {
        const double r = Mw[sel[j]] + Ta[0][j] * Mw[2] + Ta[1][j] * Mw[3];
        d[j] = d[j] + L * r / h;
        Q[sel[j]] = d[j];
    }
    return 0;
}

/* Remember x = [q, qd] and a0 = p'' there under the drive force u now applied
 * (observer[2:4], set by the caller). */
int lr_momentum_commit(const double *p, const double *x, double *observer) {
    const int n = (int)p[0], nq = 4 + n, m = 2 + n;
    double *x0 = observer + OBS_X0, *a0 = x0 + 2 * nq;
    const double *Q = a0 + 2 * m;
    memcpy(x0, x, sizeof(double) * 2 * nq);
    return momentum_acceleration(p, x, Q, observer + OBS_U, a0);
}

/* The desired state of nlc-mdob for the filtered load: d_load (m) first moves
 * by the fraction gain of d_hat - d_load; then ref = [q_d, qd_d, qdd_d] (3 nq)
 * is re-solved so that the link, deflected by the modal part of the load,
 * keeps the EE on the path: qe = qe_d + Kee^-1 d_load[2:], the rigid
 * configuration from the servo inversion (lr_servo) with the load applied
 * towards path = [pos, vel, acc] (6), qe'' kept. With no modal load the row is
 * ref unchanged.  load = [gain, Kee^-1 (n x n), d_load (m)]; out (3 nq) must
 * not overlap ref. */
int lr_load_reference(const double *p, const double *ref, const double *path, double *load, const double *d_hat,
                      double *out) {
    const int n = (int)p[0], nq = 4 + n, m = 2 + n;
    const double gain = load[0], *Kinv = load + 1;
    double *dl = load + 1 + n * n;
    for (int j = 0; j < m; ++j) dl[j] = dl[j] + gain * (d_hat[j] - dl[j]);
    memcpy(out, ref, sizeof(double) * 3 * nq);
    int modal = 0;
    for (int i = 0; i < n; ++i) modal |= dl[2 + i] != 0.0;
    if (!modal) return 0;
    double qe[NMAX], Q[NQMAX], u[2];
    for (int i = 0; i < n; ++i) {
        double s = 0.0;
        for (int j = 0; j < n; ++j) s += Kinv[i * n + j] * dl[2 + j];
        qe[i] = ref[4 + i] + s;
    }
    Q[0] = dl[0]; Q[1] = dl[1]; Q[2] = Q[3] = 0.0;
    for (int i = 0; i < n; ++i) Q[4 + i] = dl[2 + i];
    const int err = lr_servo(p, qe, ref + nq + 4, path, path + 2, path + 4, Q, out, out + nq, out + 2 * nq, u);
    if (err) return err;
    for (int i = 0; i < n; ++i) out[2 * nq + 4 + i] = ref[2 * nq + 4 + i];
    return 0;
}
