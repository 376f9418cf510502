#include <math.h>

#include "lugre.h"

const char *lugre_check(const LuGreParameters *p) {
    if (!(isfinite(p->sigma0) && isfinite(p->sigma1) && isfinite(p->sigma2) &&
          isfinite(p->Fc) && isfinite(p->Fs) && isfinite(p->vs)))
        return "a parameter is not a finite number";
    if (!(p->sigma0 > 0 && p->Fc > 0 && p->Fs >= p->Fc && p->vs > 0))
        return "the parameters need sigma0 > 0, 0 < Fc <= Fs and vs > 0";
    if (p->sigma1 < 0 || p->sigma2 < 0)
        return "the damping sigma1, sigma2 must not be negative";
    return 0;
}

double lugre_stribeck(double v, const LuGreParameters *p) {
    double r = v / p->vs;
    return p->Fc + (p->Fs - p->Fc) * exp(-r * r);
}

double lugre_force(double z, double v, const LuGreParameters *p) {
    double zdot;
    if (!p->enabled) return 0.0;
    zdot = v - p->sigma0 * fabs(v) / lugre_stribeck(v, p) * z;
    return p->sigma0 * z + p->sigma1 * zdot + p->sigma2 * v;
}

/* The ODE is linear in z for v held: z(t) = z_ss + (z0 - z_ss)*exp(-a*t) with
   a = sigma0*|v|/g, z_ss = v/a = sign(v)*g/sigma0. With phi = 1 - exp(-a*h)
   (expm1 keeps it accurate for tiny a*h), the mean of z over the step is
   z_ss + (z0 - z_ss)*phi/(a*h) and the mean of zdot is (z1 - z0)/h. */
void lugre_step(double z, double v, double h, const LuGreParameters *p,
                double *mean_force, double *z_end) {
    double g, ah, z_ss, phi, dz, z_mean;
    if (!p->enabled) {
        *mean_force = 0.0;
        *z_end = z;
        return;
    }
    if (v == 0.0) {
        *mean_force = p->sigma0 * z;
        *z_end = z;
        return;
    }
    g = lugre_stribeck(v, p);
    ah = p->sigma0 * fabs(v) / g * h;
    z_ss = copysign(g / p->sigma0, v);
    phi = -expm1(-ah);
    dz = (z_ss - z) * phi;
    z_mean = z_ss + (z - z_ss) * (phi / ah);
    *mean_force = p->sigma0 * z_mean + p->sigma1 * dz / h + p->sigma2 * v;
    *z_end = z + dz;
}
