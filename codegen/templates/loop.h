/* Closed-loop driver for ${P}: the control law at a fixed sample time with
 * zero-order hold, and the true plant integrated by RK4 substeps in between.
 * All memory is the caller's or on the stack; there is no heap and no static
 * mutable state. */
#ifndef ${GUARD}
#define ${GUARD}

#include "${P}.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ${PU}_MODEL_HASH "${HASH}"
#define ${PU}_N ${N}          /* joints */
#define ${PU}_M ${M}          /* constraints */
#define ${PU}_NX ${NX}        /* plant state [q; dq; theta; dtheta] */
#define ${PU}_NXC ${NXC}      /* force-controller state */
#define ${PU}_NP ${NP}        /* robot parameters (plant and model alike) */
#define ${PU}_NCTRL ${NCTRL}  /* p_ctrl: gains, eps, rho, P1, force controller */
#define ${PU}_NSIM ${NSIM}    /* p_sim: substep h, Baumgarte a and b */
#define ${PU}_NMEAS ${NMEAS}  /* measurement [q; dq; theta; dtheta; lambda] */
#define ${PU}_NREF ${NREF}    /* reference [qd; dqd; ddqd; lambda_d] */
#define ${PU}_NDIAG ${NDIAG}  /* controller diagnostics */
#define ${PU}_NLOG ${NLOG}    /* one log row: meas, tau, diag, true phi */

/* Status bits returned by ${P}_simulate. */
#define ${PU}_OK 0
#define ${PU}_EVAL_FAILED 1       /* a generated function returned non-zero */
#define ${PU}_NONFINITE_TAU 2     /* the controller produced inf or NaN */
#define ${PU}_NONFINITE_STATE 4   /* the plant state went inf or NaN */

/* The model hash this library was generated for (checked by the runtime). */
const char *${P}_model_hash(void);

/* Run n_steps control samples from (x0, xc0).
 * ref holds n_steps rows of NREF, log receives n_steps rows of NLOG (row-major).
 * On return x_out, xc_out hold the final states and *n_done the number of
 * complete log rows. Stops at the first non-zero status. */
int ${P}_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done);

#ifdef __cplusplus
}
#endif

#endif
