/* Controller and plant API for ${P}.
 *
 * Call ${P}_init once, then ${P}_step once per control period. All memory is
 * the caller's (the structs below) or on the stack; there is no heap, no static
 * mutable state and no I/O, so several controllers can run side by side.
 *
 * Memory: each call keeps its work arrays on the stack, at most ${PU}_SZ_W
 * casadi_real plus the packed inputs; `make firmware-arm` reports the measured
 * stack per function (gcc -fstack-usage). */
#ifndef ${GUARD}
#define ${GUARD}

#include <stddef.h>

#include "fjr_real.h"
#include "${P}.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ${PU}_MODEL_HASH "${HASH}"
#define ${PU}_N ${N}          /* joints */
#define ${PU}_M ${M}          /* constraints */
#define ${PU}_NA ${NA}        /* position-controlled joints, n - m */
#define ${PU}_NX ${NX}        /* plant state [q; dq; theta; dtheta] */
#define ${PU}_NXC ${NXC}      /* force-controller state */
#define ${PU}_NP ${NP}        /* robot parameters (plant and model alike) */
#define ${PU}_NCTRL ${NCTRL}  /* p_ctrl: gains, eps, rho, P1, force controller, guards, tau limits */
#define ${PU}_NSIM ${NSIM}    /* p_sim: plant substep h, Baumgarte a and b */
#define ${PU}_NMEAS ${NMEAS}  /* measurement [q; dq; theta; dtheta; lambda] */
#define ${PU}_NREF ${NREF}    /* reference [qd; dqd; ddqd; lambda_d] */
#define ${PU}_NDIAG ${NDIAG}  /* diagnostics [theta_d; rho; beta; e5; e6] */
#define ${PU}_NLOG ${NLOG}    /* one simulation log row: meas, tau, diag, true phi */
#define ${PU}_SZ_W ${SZ_W}    /* largest work array of any generated function */
#define ${PU}_DIAG_THETA_D 0   /* offset of theta_d (n) in diag */
#define ${PU}_DIAG_RHO ${N}    /* offset of rho (3) in diag */

/* Status bits returned by ${P}_step (and ${P}_simulate). */
#define ${PU}_OK 0
#define ${PU}_NONFINITE_INPUT 1       /* fatal: a measurement, reference or state is inf/NaN */
#define ${PU}_NONFINITE_OUTPUT 2      /* fatal: the law produced inf/NaN */
#define ${PU}_J_SIGMA_SINGULAR 4      /* fatal: |det J_sigma(model)| below its threshold (Assumption 2) */
#define ${PU}_D_SINGULAR 8            /* fatal: |det D(model)| below its threshold (Assumption 3) */
#define ${PU}_CONSTRAINT_RESIDUAL 16  /* fatal: |phi_model(q)| above its threshold */
#define ${PU}_TAU_SATURATED 32        /* warning: a torque was clipped to its limit */
#define ${PU}_EVAL_FAILED 64          /* fatal: a generated function returned an error */
#define ${PU}_NONFINITE_STATE 128     /* fatal, simulation only: the plant state went inf/NaN */
#define ${PU}_PLANT_J_SIGMA_SINGULAR 256  /* fatal, simulation only: the true J_sigma (Assumption 2) */
#define ${PU}_PLANT_D_SINGULAR 512        /* fatal, simulation only: the true D (Assumption 3) */
#define ${PU}_FATAL (0x3FF & ~${PU}_TAU_SATURATED)
#define ${PU}_GUARD_OFFSET ${GUARD_OFFSET}  /* p_ctrl offset of (det_J_sigma_min, det_D_min, phi_max) */

typedef struct {
  casadi_real p_model[${PU}_NP];    /* the controller's robot parameters */
  casadi_real p_ctrl[${PU}_NCTRL];  /* layout in ${P}.json; tau_max = INFINITY for no limit */
} ${P}_params;

typedef struct {
  casadi_real q[${PU}_N], dq[${PU}_N], theta[${PU}_N], dtheta[${PU}_N], lambda[${PU}_M];
} ${P}_measurement;

typedef struct {
  casadi_real qd[${PU}_NA], dqd[${PU}_NA], ddqd[${PU}_NA], lambda_d[${PU}_M];
} ${P}_reference;

typedef struct {
  casadi_real xc[${PU}_NXC > 0 ? ${PU}_NXC : 1];  /* force-controller state */
} ${P}_state;

typedef struct {
  casadi_real p_plant[${PU}_NP];  /* the true robot's parameters */
  casadi_real p_sim[${PU}_NSIM];
} ${P}_plant_params;

typedef struct {
  casadi_real q[${PU}_N], dq[${PU}_N], theta[${PU}_N], dtheta[${PU}_N];
} ${P}_plant_state;

/* The model hash this code was generated for (checked by the runtime). */
const char *${P}_model_hash(void);

/* Digest of the sources the library was built from ("unstamped" outside the Makefile). */
const char *${P}_source_digest(void);

/* Zero the force-controller state. */
void ${P}_init(${P}_state *state);

/* One control sample. Writes tau (n) and, if diag is not NULL, the diagnostics
 * (NDIAG). Returns status bits; on any fatal bit tau is zero, diag is untouched
 * and the state is not advanced. */
int ${P}_step(const ${P}_params *params, const ${P}_measurement *meas,
              const ${P}_reference *ref, ${P}_state *state, casadi_real *tau,
              casadi_real *diag);

/* What the plant's sensors report at a state: the measurement, the true phi (m)
 * and, if guard is not NULL, the true (|det J_sigma|, |det D|). */
int ${P}_plant_measure(const ${P}_plant_params *pp, const ${P}_plant_state *x,
                       ${P}_measurement *meas, casadi_real *phi, casadi_real *guard);

/* One RK4 substep of the true plant with tau held. */
int ${P}_plant_step(const ${P}_plant_params *pp, const casadi_real *tau, ${P}_plant_state *x);

/* Simulation: n_steps samples from (x0, xc0), substeps RK4 steps per sample.
 * ref holds n_steps rows of NREF, log receives n_steps rows of NLOG. Stops at
 * the first fatal status; *n_done counts complete rows, and the stopping
 * sample's row is logged with its (safe) output. */
int ${P}_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done, int *status_log);

#ifdef __cplusplus
}
#endif

#endif
