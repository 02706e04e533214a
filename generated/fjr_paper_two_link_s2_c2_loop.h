/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.
 * Closed-loop driver, from codegen/templates/loop.h.
 * Generator: codegen (this repository), CasADi 3.7.2
 * Inputs: robot=paper_two_link sigma=[2] (1-based) n_xc=2
 * Model hash: 517aaf1a334e18c0
 * SX operations: controller 237, plant_step 554, plant_output 122, constraint 20, static_theta 59, joint_diagonals 12
 */
/* Closed-loop driver for fjr_paper_two_link_s2_c2: the control law at a fixed sample time with
 * zero-order hold, and the true plant integrated by RK4 substeps in between.
 * All memory is the caller's or on the stack; there is no heap and no static
 * mutable state. */
#ifndef FJR_PAPER_TWO_LINK_S2_C2_LOOP_H
#define FJR_PAPER_TWO_LINK_S2_C2_LOOP_H

#include "fjr_paper_two_link_s2_c2.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FJR_PAPER_TWO_LINK_S2_C2_MODEL_HASH "517aaf1a334e18c0"
#define FJR_PAPER_TWO_LINK_S2_C2_N 2          /* joints */
#define FJR_PAPER_TWO_LINK_S2_C2_M 1          /* constraints */
#define FJR_PAPER_TWO_LINK_S2_C2_NX 8        /* plant state [q; dq; theta; dtheta] */
#define FJR_PAPER_TWO_LINK_S2_C2_NXC 2      /* force-controller state */
#define FJR_PAPER_TWO_LINK_S2_C2_NP 18        /* robot parameters (plant and model alike) */
#define FJR_PAPER_TWO_LINK_S2_C2_NCTRL 36  /* p_ctrl: gains, eps, rho, P1, force controller */
#define FJR_PAPER_TWO_LINK_S2_C2_NSIM 3    /* p_sim: substep h, Baumgarte a and b */
#define FJR_PAPER_TWO_LINK_S2_C2_NMEAS 9  /* measurement [q; dq; theta; dtheta; lambda] */
#define FJR_PAPER_TWO_LINK_S2_C2_NREF 4    /* reference [qd; dqd; ddqd; lambda_d] */
#define FJR_PAPER_TWO_LINK_S2_C2_NDIAG 8  /* controller diagnostics */
#define FJR_PAPER_TWO_LINK_S2_C2_NLOG 20    /* one log row: meas, tau, diag, true phi */

/* Status bits returned by fjr_paper_two_link_s2_c2_simulate. */
#define FJR_PAPER_TWO_LINK_S2_C2_OK 0
#define FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED 1       /* a generated function returned non-zero */
#define FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_TAU 2     /* the controller produced inf or NaN */
#define FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_STATE 4   /* the plant state went inf or NaN */

/* The model hash this library was generated for (checked by the runtime). */
const char *fjr_paper_two_link_s2_c2_model_hash(void);

/* Run n_steps control samples from (x0, xc0).
 * ref holds n_steps rows of NREF, log receives n_steps rows of NLOG (row-major).
 * On return x_out, xc_out hold the final states and *n_done the number of
 * complete log rows. Stops at the first non-zero status. */
int fjr_paper_two_link_s2_c2_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done);

#ifdef __cplusplus
}
#endif

#endif
