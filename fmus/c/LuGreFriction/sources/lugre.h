/* LuGre friction (Olsson et al. 1998) of one drive. The one statement of its update: the robot kernel
   compiles this file too (src/flexlambda/robot/model/kernel/friction_drives.c), and
   flexlambda.robot.model.friction is its Python face.

     zdot = v - sigma0*|v|/g(v)*z,  g(v) = Fc + (Fs - Fc)*exp(-(v/vs)^2),
     F    = sigma0*z + sigma1*zdot + sigma2*v   (the force on the cart is -F). */
#ifndef LUGRE_H
#define LUGRE_H

typedef struct {
    double sigma0;  /* bristle stiffness [N/m] */
    double sigma1;  /* bristle damping [N.s/m] */
    double sigma2;  /* viscous friction [N.s/m] */
    double Fc;      /* Coulomb force [N] */
    double Fs;      /* stiction force [N] */
    double vs;      /* Stribeck velocity [m/s] */
    int enabled;    /* 0: no friction at all */
} LuGreParameters;

/* NULL if the parameters are usable, else why not. */
const char *lugre_check(const LuGreParameters *p);

/* g(v) [N] */
double lugre_stribeck(double v, const LuGreParameters *p);

/* The instantaneous force F(z, v) [N]. */
double lugre_force(double z, double v, const LuGreParameters *p);

/* One step h > 0 with v held, exact for any h: the mean of F over the step
   and the bristle state at its end. */
void lugre_step(double z, double v, double h, const LuGreParameters *p,
                double *mean_force, double *z_end);

#endif
