/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.
 * Controller API, from codegen/templates/api.h.
 * Generator: codegen (this repository), CasADi 3.7.2
 * Inputs: robot=planar sigma=[3] (1-based) n_xc=2
 * Model hash: d36e83a45e323538
 * SX operations: controller 1588, controller_steady 1028, plant_rk4 2405, plant_output 626, sample 4012, sample_steady 3453, constraint 53, static_theta 397, joint_diagonals 18
 */
/* Controller and plant API for fjr_planar3_line_s3_c2.
 *
 * Call fjr_planar3_line_s3_c2_init once, then fjr_planar3_line_s3_c2_step once per control period. All memory is
 * the caller's (the structs below) or on the stack; there is no heap, no static
 * mutable state and no I/O, so several controllers can run side by side.
 *
 * Memory: each call keeps its work arrays on the stack, at most FJR_PLANAR3_LINE_S3_C2_SZ_W
 * casadi_real plus the packed inputs; `make firmware-arm` reports the measured
 * stack per function (gcc -fstack-usage). */
#ifndef FJR_PLANAR3_LINE_S3_C2_API_H
#define FJR_PLANAR3_LINE_S3_C2_API_H

#include <stddef.h>

#include "fjr_real.h"
#include "fjr_planar3_line_s3_c2.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FJR_PLANAR3_LINE_S3_C2_MODEL_HASH "d36e83a45e323538"
#define FJR_PLANAR3_LINE_S3_C2_N 3          /* joints */
#define FJR_PLANAR3_LINE_S3_C2_M 1          /* constraints */
#define FJR_PLANAR3_LINE_S3_C2_NA 2        /* position-controlled joints, n - m */
#define FJR_PLANAR3_LINE_S3_C2_NX 12        /* plant state [q; dq; theta; dtheta] */
#define FJR_PLANAR3_LINE_S3_C2_NXC 2      /* force-controller state */
#define FJR_PLANAR3_LINE_S3_C2_NXK 33      /* whole controller state (layout "state" in fjr_planar3_line_s3_c2.json) */
#define FJR_PLANAR3_LINE_S3_C2_NHW 62      /* p_hw: simulated actuators and sensors (layout "hardware") */
#define FJR_PLANAR3_LINE_S3_C2_NHWS 225    /* simulated hardware state: applied torque, sensor history */
#define FJR_PLANAR3_LINE_S3_C2_MAX_DELAY 16  /* deepest simulated sensor delay, samples */
#define FJR_PLANAR3_LINE_S3_C2_NP 27        /* robot parameters (plant and model alike) */
#define FJR_PLANAR3_LINE_S3_C2_NCTRL 73  /* p_ctrl: gains, eps, rho, P1, force controller, guards, tau limits */
#define FJR_PLANAR3_LINE_S3_C2_NSIM 3    /* p_sim: plant substep h, Baumgarte a and b */
#define FJR_PLANAR3_LINE_S3_C2_NMEAS 13  /* measurement [q; dq; theta; dtheta; lambda] */
#define FJR_PLANAR3_LINE_S3_C2_NREF 7    /* reference [qd; dqd; ddqd; lambda_d] */
#define FJR_PLANAR3_LINE_S3_C2_NDIAG 21  /* diagnostics [theta_d; rho; beta; e5; e6; dq_used; dtheta_used; guard] */
#define FJR_PLANAR3_LINE_S3_C2_NLOG 54    /* one simulation log row: true signals, tau, diag, true phi, tau applied, measured */
#define FJR_PLANAR3_LINE_S3_C2_SZ_W 186    /* largest work array of any generated function */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_THETA_D 0  /* theta_d (3) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_RHO 3  /* rho (3) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_BETA 6  /* beta (2) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_E5 8  /* e5 (1) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_E6 9  /* e6 (1) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_DQ_USED 10  /* dq_used (3) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_DTHETA_USED 13  /* dtheta_used (3) in diag */
#define FJR_PLANAR3_LINE_S3_C2_DIAG_GUARD 16  /* guard (5) in diag */

/* Status bits returned by fjr_planar3_line_s3_c2_step (and fjr_planar3_line_s3_c2_simulate); any FATAL bit stops the step. */
#define FJR_PLANAR3_LINE_S3_C2_OK 0
#define FJR_PLANAR3_LINE_S3_C2_NONFINITE_INPUT 1  /* fatal: a measurement, reference or state is inf/NaN */
#define FJR_PLANAR3_LINE_S3_C2_NONFINITE_OUTPUT 2  /* fatal: the law produced inf/NaN */
#define FJR_PLANAR3_LINE_S3_C2_J_SIGMA_SINGULAR 4  /* fatal: |det J_sigma(model)| below its threshold (Assumption 2) */
#define FJR_PLANAR3_LINE_S3_C2_D_SINGULAR 8  /* fatal: |det D(model)| below its threshold (Assumption 3) */
#define FJR_PLANAR3_LINE_S3_C2_CONSTRAINT_RESIDUAL 16  /* fatal: |phi_model(q)| above its threshold */
#define FJR_PLANAR3_LINE_S3_C2_TAU_SATURATED 32  /* warning: a torque was clipped to its limit */
#define FJR_PLANAR3_LINE_S3_C2_EVAL_FAILED 64  /* fatal: a generated function returned an error */
#define FJR_PLANAR3_LINE_S3_C2_NONFINITE_STATE 128  /* fatal: (simulation only) the plant state went inf/NaN */
#define FJR_PLANAR3_LINE_S3_C2_PLANT_J_SIGMA_SINGULAR 256  /* fatal: (simulation only) the true J_sigma (Assumption 2) */
#define FJR_PLANAR3_LINE_S3_C2_PLANT_D_SINGULAR 512  /* fatal: (simulation only) the true D (Assumption 3) */
#define FJR_PLANAR3_LINE_S3_C2_CONTACT_LOST 1024  /* warning: lambda < 0: a wall would let go (in simulation fatal if p_hw says so) */
#define FJR_PLANAR3_LINE_S3_C2_APPROACH 2048  /* warning: the step ran the free-space approach law: the tool is not in contact yet */
#define FJR_PLANAR3_LINE_S3_C2_FATAL (FJR_PLANAR3_LINE_S3_C2_NONFINITE_INPUT | FJR_PLANAR3_LINE_S3_C2_NONFINITE_OUTPUT | FJR_PLANAR3_LINE_S3_C2_J_SIGMA_SINGULAR | FJR_PLANAR3_LINE_S3_C2_D_SINGULAR | FJR_PLANAR3_LINE_S3_C2_CONSTRAINT_RESIDUAL | FJR_PLANAR3_LINE_S3_C2_EVAL_FAILED | FJR_PLANAR3_LINE_S3_C2_NONFINITE_STATE | FJR_PLANAR3_LINE_S3_C2_PLANT_J_SIGMA_SINGULAR | FJR_PLANAR3_LINE_S3_C2_PLANT_D_SINGULAR)
#define FJR_PLANAR3_LINE_S3_C2_GUARD_OFFSET 52  /* p_ctrl offset of the guard thresholds, GUARD_* order */
#define FJR_PLANAR3_LINE_S3_C2_NGUARD 5  /* guard thresholds, and the values they judge in diag's guard block */

typedef struct {
  casadi_real p_model[FJR_PLANAR3_LINE_S3_C2_NP];    /* the controller's robot parameters */
  casadi_real p_ctrl[FJR_PLANAR3_LINE_S3_C2_NCTRL];  /* layout in fjr_planar3_line_s3_c2.json; tau_max = INFINITY for no limit */
} fjr_planar3_line_s3_c2_params;

typedef struct {
  casadi_real q[3], dq[3], theta[3], dtheta[3], lambda[1];  /* layout "measurement" in fjr_planar3_line_s3_c2.json */
} fjr_planar3_line_s3_c2_measurement;

typedef struct {
  casadi_real qd[2], dqd[2], ddqd[2], lambda_d[1];  /* layout "reference" */
} fjr_planar3_line_s3_c2_reference;

typedef struct {
  /* Zeroed by fjr_planar3_line_s3_c2_init. Layout "state" in fjr_planar3_line_s3_c2.json: the force controller's
   * xc, a started flag, the time since the first sample, the first sample's
   * errors (bumpless start) and the velocity estimator's state. */
  casadi_real x[FJR_PLANAR3_LINE_S3_C2_NXK];
} fjr_planar3_line_s3_c2_state;

typedef struct {
  casadi_real p_plant[FJR_PLANAR3_LINE_S3_C2_NP];  /* the true robot's parameters */
  casadi_real p_sim[FJR_PLANAR3_LINE_S3_C2_NSIM];
} fjr_planar3_line_s3_c2_plant_params;

typedef struct {
  casadi_real q[3], dq[3], theta[3], dtheta[3];  /* layout "plant_state" */
} fjr_planar3_line_s3_c2_plant_state;

/* The model hash this code was generated for (checked by the runtime). */
const char *fjr_planar3_line_s3_c2_model_hash(void);

/* Digest of the sources the library was built from ("unstamped" outside the Makefile). */
const char *fjr_planar3_line_s3_c2_source_digest(void);

/* Reset the controller: the next step is a first sample (bumpless start, estimator at rest). */
void fjr_planar3_line_s3_c2_init(fjr_planar3_line_s3_c2_state *state);

/* Reset the controller to take over from the torque the drives hold now, tau_held (n, N m):
 * with start_time > 0, the first step's tau is tau_held, and the model's holding torque, off by its
 * error in the joints' stiffness, fades in over start_time (bumpless transfer). */
void fjr_planar3_line_s3_c2_init_held(fjr_planar3_line_s3_c2_state *state, const casadi_real *tau_held);

/* One control sample. Writes tau (n) and, if diag is not NULL, the diagnostics
 * (NDIAG). Returns status bits; on any fatal bit tau is zero and the state is not
 * advanced. diag is written whenever the law's outputs are finite, also on a fatal
 * guard bit: its guard block holds the values that were judged (GUARD_* order). */
int fjr_planar3_line_s3_c2_step(const fjr_planar3_line_s3_c2_params *params, const fjr_planar3_line_s3_c2_measurement *meas,
              const fjr_planar3_line_s3_c2_reference *ref, fjr_planar3_line_s3_c2_state *state, casadi_real *tau,
              casadi_real *diag);

/* What the plant's sensors report at a state: the measurement, the true phi (m)
 * and, if guard is not NULL, the true plant's values of the guards (NGUARD, in
 * GUARD_* order: |det J_sigma|, |det D|, max |phi|, and their scale-free ratios). */
int fjr_planar3_line_s3_c2_plant_measure(const fjr_planar3_line_s3_c2_plant_params *pp, const fjr_planar3_line_s3_c2_plant_state *x,
                       fjr_planar3_line_s3_c2_measurement *meas, casadi_real *phi, casadi_real *guard);

/* One RK4 substep of the true plant with tau held. */
int fjr_planar3_line_s3_c2_plant_step(const fjr_planar3_line_s3_c2_plant_params *pp, const casadi_real *tau, fjr_planar3_line_s3_c2_plant_state *x);

/* The simulated robot one sample at a time, the two halves of fjr_planar3_line_s3_c2_simulate
 * around fjr_planar3_line_s3_c2_step, for a loop that runs the controller itself (a wall-clock
 * loop). robot_read, at global sample k: the true signals and what the sensors
 * of p_hw report (each NMEAS, packed q, dq, theta, dtheta, lambda), the true
 * phi (m), and *first (the robot's first sample); it returns the plant's
 * status bits (contact lost by the true lambda, the true J_sigma and D against
 * p_ctrl's guards) or an evaluation error. robot_write: tau through the
 * actuators (applied, n), then substeps RK4 steps of the plant state x (NX).
 * Called in turn with fjr_planar3_line_s3_c2_step, they give fjr_planar3_line_s3_c2_simulate's bits. */
int fjr_planar3_line_s3_c2_robot_read(long long k, unsigned long long seed, const casadi_real *x, casadi_real *hw,
                    const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                    const casadi_real *p_ctrl, casadi_real *truth, casadi_real *meas, casadi_real *phi,
                    int *first);
int fjr_planar3_line_s3_c2_robot_write(long long substeps, int first, const casadi_real *tau, casadi_real *x, casadi_real *hw,
                     const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                     casadi_real *applied);

/* The simulated sensors and actuators alone, for a plant of the caller's (another simulator, or
 * a test rig): the halves of robot_read and robot_write that do not touch this library's plant.
 * sense, at global sample k: what the sensors of p_hw report (NMEAS) for the true signals truth
 * (NMEAS, packed q, dq, theta, dtheta, lambda), and *first (the robot's first sample). actuate:
 * the command tau through the actuators of p_hw over one control period (s): applied (n). Both
 * keep their state in hw (NHWS), as robot_read and robot_write do. */
int fjr_planar3_line_s3_c2_sense(long long k, unsigned long long seed, const casadi_real *truth, casadi_real *hw,
               const casadi_real *p_hw, casadi_real *meas, int *first);
void fjr_planar3_line_s3_c2_actuate(casadi_real period, int first, const casadi_real *tau, casadi_real *hw, const casadi_real *p_hw,
                  casadi_real *applied);

/* Whether the simulated hardware p_hw is ideal, so that fjr_planar3_line_s3_c2_simulate with fuse
 * runs each sample as one function: the sensors report the truth (no noise,
 * bias, quantisation or delay) and the actuators apply the command (no limit,
 * rate limit or lag). */
int fjr_planar3_line_s3_c2_fuses(const casadi_real *p_hw);

/* Simulation: n_steps samples from the plant state x0, controller state xk0
 * and hardware state hw0 (all zero at the start of a run), substeps RK4 steps
 * per sample, through the actuators and sensors of p_hw. k0 is the global
 * index of the first sample: the sensor noise of sample k is drawn from
 * (seed, k) alone, so a run split into several calls gives the same bits.
 * ref holds n_steps rows of NREF, log receives n_steps rows of NLOG. Stops at
 * the first fatal status; *n_done counts complete rows, and the stopping
 * sample's row is logged with its (safe) output. With fuse != 0 and ideal
 * hardware (fjr_planar3_line_s3_c2_fuses), each sample is one generated function (fjr_planar3_line_s3_c2_sample: the plant's output, the law
 * and the first RK4 substep), with the same bits as the sample taken apart. */
int fjr_planar3_line_s3_c2_simulate(long long n_steps, long long substeps, long long k0, unsigned long long seed, int fuse,
                  const casadi_real *x0, const casadi_real *xk0, const casadi_real *hw0,
                  const casadi_real *ref, const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim, const casadi_real *p_hw,
                  casadi_real *log, casadi_real *x_out, casadi_real *xk_out, casadi_real *hw_out,
                  long long *n_done, int *status_log);

#ifdef __cplusplus
}
#endif

#endif
