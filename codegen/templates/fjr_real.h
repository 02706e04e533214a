/* Precision of all generated code, chosen by one macro: define FJR_FLOAT for a
 * single-precision build (float arithmetic and float libm only), leave it
 * undefined for double. Generated math calls go through FJR_MATH and literals
 * through FJR_R so that neither promotes to double. */
#ifndef FJR_REAL_H
#define FJR_REAL_H

#include <math.h>

#ifdef FJR_FLOAT
#define casadi_real float
#define FJR_MATH(fn) fn##f
#else
#define casadi_real double
#define FJR_MATH(fn) fn
#endif

#define FJR_R(x) ((casadi_real)(x))
/* CasADi's infinity in the build's precision: its own default, INFINITY, is a float. */
#define casadi_inf FJR_R(INFINITY)

/* C99's fmin and fmax, NaN rule and all (a NaN argument gives the other one), inline: libm's
 * are calls, four of them per control step for the torque clip. */
static inline casadi_real fjr_fmin(casadi_real x, casadi_real y) { return (x < y || y != y) ? x : y; }
static inline casadi_real fjr_fmax(casadi_real x, casadi_real y) { return (x > y || y != y) ? x : y; }

#endif
