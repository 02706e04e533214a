/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.
 * Controller API, from codegen/templates/api.h.
 * Generator: codegen (this repository), CasADi 3.7.2
 * Inputs: robot=planar sigma=[2, 3] (1-based) n_xc=4
 * Model hash: 11d9c1070b8dbef6
 * SX operations: controller 1618, controller_steady 1047, plant_rk4 2624, plant_output 677, sample 4264, sample_steady 3694, constraint 54, static_theta 399, joint_diagonals 18
 */
/* Controller and plant API for fjr_planar3_line_orientation_s23_c4.
 *
 * Call fjr_planar3_line_orientation_s23_c4_init once, then fjr_planar3_line_orientation_s23_c4_step once per control period. All memory is
 * the caller's (the structs below) or on the stack; there is no heap, no static
 * mutable state and no I/O, so several controllers can run side by side.
 *
 * Memory: each call keeps its work arrays on the stack, at most FJR_PLANAR3_LINE_ORIENTATION_S23_C4_SZ_W
 * casadi_real plus the packed inputs; `make firmware-arm` reports the measured
 * stack per function (gcc -fstack-usage). */
#ifndef FJR_PLANAR3_LINE_ORIENTATION_S23_C4_API_H
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_API_H

#include <stddef.h>

#include "fjr_real.h"
#include "fjr_planar3_line_orientation_s23_c4.h"

#ifdef __cplusplus
extern "C" {
#endif

#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_MODEL_HASH "11d9c1070b8dbef6"
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_N 3          /* joints */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_M 2          /* constraints */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NA 1        /* position-controlled joints, n - m */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NX 12        /* plant state [q; dq; theta; dtheta] */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NXC 4      /* force-controller state */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NXK 30      /* whole controller state (layout "state" in fjr_planar3_line_orientation_s23_c4.json) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NHW 66      /* p_hw: simulated actuators and sensors (layout "hardware") */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NHWS 242    /* simulated hardware state: applied torque, sensor history */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_MAX_DELAY 16  /* deepest simulated sensor delay, samples */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NP 28        /* robot parameters (plant and model alike) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NCTRL 96  /* p_ctrl: gains, eps, rho, P1, force controller, guards, tau limits */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NSIM 3    /* p_sim: plant substep h, Baumgarte a and b */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NMEAS 14  /* measurement [q; dq; theta; dtheta; lambda] */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NREF 5    /* reference [qd; dqd; ddqd; lambda_d] */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NDIAG 22  /* diagnostics [theta_d; rho; beta; e5; e6; dq_used; dtheta_used; guard] */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NLOG 58    /* one simulation log row: true signals, tau, diag, true phi, tau applied, measured */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_SZ_W 185    /* largest work array of any generated function */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_THETA_D 0  /* theta_d (3) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_RHO 3  /* rho (3) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_BETA 6  /* beta (1) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_E5 7  /* e5 (2) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_E6 9  /* e6 (2) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_DQ_USED 11  /* dq_used (3) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_DTHETA_USED 14  /* dtheta_used (3) in diag */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_DIAG_GUARD 17  /* guard (5) in diag */

/* Status bits returned by fjr_planar3_line_orientation_s23_c4_step (and fjr_planar3_line_orientation_s23_c4_simulate); any FATAL bit stops the step. */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_OK 0
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NONFINITE_INPUT 1  /* fatal: a measurement, reference or state is inf/NaN */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NONFINITE_OUTPUT 2  /* fatal: the law produced inf/NaN */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_J_SIGMA_SINGULAR 4  /* fatal: |det J_sigma(model)| below its threshold (Assumption 2) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_D_SINGULAR 8  /* fatal: |det D(model)| below its threshold (Assumption 3) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_CONSTRAINT_RESIDUAL 16  /* fatal: |phi_model(q)| above its threshold */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_TAU_SATURATED 32  /* warning: a torque was clipped to its limit */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_EVAL_FAILED 64  /* fatal: a generated function returned an error */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NONFINITE_STATE 128  /* fatal: (simulation only) the plant state went inf/NaN */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_PLANT_J_SIGMA_SINGULAR 256  /* fatal: (simulation only) the true J_sigma (Assumption 2) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_PLANT_D_SINGULAR 512  /* fatal: (simulation only) the true D (Assumption 3) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_CONTACT_LOST 1024  /* warning: lambda < 0: a wall would let go (in simulation fatal if p_hw says so) */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_APPROACH 2048  /* warning: the step ran the free-space approach law: the tool is not in contact yet */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_FATAL (FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NONFINITE_INPUT | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NONFINITE_OUTPUT | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_J_SIGMA_SINGULAR | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_D_SINGULAR | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_CONSTRAINT_RESIDUAL | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_EVAL_FAILED | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NONFINITE_STATE | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_PLANT_J_SIGMA_SINGULAR | FJR_PLANAR3_LINE_ORIENTATION_S23_C4_PLANT_D_SINGULAR)
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_GUARD_OFFSET 64  /* p_ctrl offset of the guard thresholds, GUARD_* order */
#define FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NGUARD 5  /* guard thresholds, and the values they judge in diag's guard block */

typedef struct {
  casadi_real p_model[FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NP];    /* the controller's robot parameters */
  casadi_real p_ctrl[FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NCTRL];  /* layout in fjr_planar3_line_orientation_s23_c4.json; tau_max = INFINITY for no limit */
} fjr_planar3_line_orientation_s23_c4_params;

typedef struct {
  casadi_real q[3], dq[3], theta[3], dtheta[3], lambda[2];  /* layout "measurement" in fjr_planar3_line_orientation_s23_c4.json */
} fjr_planar3_line_orientation_s23_c4_measurement;

typedef struct {
  casadi_real qd[1], dqd[1], ddqd[1], lambda_d[2];  /* layout "reference" */
} fjr_planar3_line_orientation_s23_c4_reference;

typedef struct {
  /* Zeroed by fjr_planar3_line_orientation_s23_c4_init. Layout "state" in fjr_planar3_line_orientation_s23_c4.json: the force controller's
   * xc, a started flag, the time since the first sample, the first sample's
   * errors (bumpless start) and the velocity estimator's state. */
  casadi_real x[FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NXK];
} fjr_planar3_line_orientation_s23_c4_state;

typedef struct {
  casadi_real p_plant[FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NP];  /* the true robot's parameters */
  casadi_real p_sim[FJR_PLANAR3_LINE_ORIENTATION_S23_C4_NSIM];
} fjr_planar3_line_orientation_s23_c4_plant_params;

typedef struct {
  casadi_real q[3], dq[3], theta[3], dtheta[3];  /* layout "plant_state" */
} fjr_planar3_line_orientation_s23_c4_plant_state;

/* The model hash this code was generated for (checked by the runtime). */
const char *fjr_planar3_line_orientation_s23_c4_model_hash(void);

/* Digest of the sources the library was built from ("unstamped" outside the Makefile). */
const char *fjr_planar3_line_orientation_s23_c4_source_digest(void);

/* Reset the controller: the next step is a first sample (bumpless start, estimator at rest). */
void fjr_planar3_line_orientation_s23_c4_init(fjr_planar3_line_orientation_s23_c4_state *state);

/* Reset the controller to take over from the torque the drives hold now, tau_held (n, N m):
 * with start_time > 0, the first step's tau is tau_held, and the model's holding torque, off by its
 * error in the joints' stiffness, fades in over start_time (bumpless transfer). */
void fjr_planar3_line_orientation_s23_c4_init_held(fjr_planar3_line_orientation_s23_c4_state *state, const casadi_real *tau_held);

/* One control sample. Writes tau (n) and, if diag is not NULL, the diagnostics
 * (NDIAG). Returns status bits; on any fatal bit tau is zero and the state is not
 * advanced. diag is written whenever the law's outputs are finite, also on a fatal
 * guard bit: its guard block holds the values that were judged (GUARD_* order). */
int fjr_planar3_line_orientation_s23_c4_step(const fjr_planar3_line_orientation_s23_c4_params *params, const fjr_planar3_line_orientation_s23_c4_measurement *meas,
              const fjr_planar3_line_orientation_s23_c4_reference *ref, fjr_planar3_line_orientation_s23_c4_state *state, casadi_real *tau,
              casadi_real *diag);

/* What the plant's sensors report at a state: the measurement, the true phi (m)
 * and, if guard is not NULL, the true plant's values of the guards (NGUARD, in
 * GUARD_* order: |det J_sigma|, |det D|, max |phi|, and their scale-free ratios). */
int fjr_planar3_line_orientation_s23_c4_plant_measure(const fjr_planar3_line_orientation_s23_c4_plant_params *pp, const fjr_planar3_line_orientation_s23_c4_plant_state *x,
                       fjr_planar3_line_orientation_s23_c4_measurement *meas, casadi_real *phi, casadi_real *guard);

/* One RK4 substep of the true plant with tau held. */
int fjr_planar3_line_orientation_s23_c4_plant_step(const fjr_planar3_line_orientation_s23_c4_plant_params *pp, const casadi_real *tau, fjr_planar3_line_orientation_s23_c4_plant_state *x);

/* The simulated robot one sample at a time, the two halves of fjr_planar3_line_orientation_s23_c4_simulate
 * around fjr_planar3_line_orientation_s23_c4_step, for a loop that runs the controller itself (a wall-clock
 * loop). robot_read, at global sample k: the true signals and what the sensors
 * of p_hw report (each NMEAS, packed q, dq, theta, dtheta, lambda), the true
 * phi (m), and *first (the robot's first sample); it returns the plant's
 * status bits (contact lost by the true lambda, the true J_sigma and D against
 * p_ctrl's guards) or an evaluation error. robot_write: tau through the
 * actuators (applied, n), then substeps RK4 steps of the plant state x (NX).
 * Called in turn with fjr_planar3_line_orientation_s23_c4_step, they give fjr_planar3_line_orientation_s23_c4_simulate's bits. */
int fjr_planar3_line_orientation_s23_c4_robot_read(long long k, unsigned long long seed, const casadi_real *x, casadi_real *hw,
                    const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                    const casadi_real *p_ctrl, casadi_real *truth, casadi_real *meas, casadi_real *phi,
                    int *first);
int fjr_planar3_line_orientation_s23_c4_robot_write(long long substeps, int first, const casadi_real *tau, casadi_real *x, casadi_real *hw,
                     const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                     casadi_real *applied);

/* The simulated sensors and actuators alone, for a plant of the caller's (another simulator, or
 * a test rig): the halves of robot_read and robot_write that do not touch this library's plant.
 * sense, at global sample k: what the sensors of p_hw report (NMEAS) for the true signals truth
 * (NMEAS, packed q, dq, theta, dtheta, lambda), and *first (the robot's first sample). actuate:
 * the command tau through the actuators of p_hw over one control period (s): applied (n). Both
 * keep their state in hw (NHWS), as robot_read and robot_write do. */
int fjr_planar3_line_orientation_s23_c4_sense(long long k, unsigned long long seed, const casadi_real *truth, casadi_real *hw,
               const casadi_real *p_hw, casadi_real *meas, int *first);
void fjr_planar3_line_orientation_s23_c4_actuate(casadi_real period, int first, const casadi_real *tau, casadi_real *hw, const casadi_real *p_hw,
                  casadi_real *applied);

/* Whether the simulated hardware p_hw is ideal, so that fjr_planar3_line_orientation_s23_c4_simulate with fuse
 * runs each sample as one function: the sensors report the truth (no noise,
 * bias, quantisation or delay) and the actuators apply the command (no limit,
 * rate limit or lag). */
int fjr_planar3_line_orientation_s23_c4_fuses(const casadi_real *p_hw);

/* Simulation: n_steps samples from the plant state x0, controller state xk0
 * and hardware state hw0 (all zero at the start of a run), substeps RK4 steps
 * per sample, through the actuators and sensors of p_hw. k0 is the global
 * index of the first sample: the sensor noise of sample k is drawn from
 * (seed, k) alone, so a run split into several calls gives the same bits.
 * ref holds n_steps rows of NREF, log receives n_steps rows of NLOG. Stops at
 * the first fatal status; *n_done counts complete rows, and the stopping
 * sample's row is logged with its (safe) output. With fuse != 0 and ideal
 * hardware (fjr_planar3_line_orientation_s23_c4_fuses), each sample is one generated function (fjr_planar3_line_orientation_s23_c4_sample: the plant's output, the law
 * and the first RK4 substep), with the same bits as the sample taken apart. */
int fjr_planar3_line_orientation_s23_c4_simulate(long long n_steps, long long substeps, long long k0, unsigned long long seed, int fuse,
                  const casadi_real *x0, const casadi_real *xk0, const casadi_real *hw0,
                  const casadi_real *ref, const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim, const casadi_real *p_hw,
                  casadi_real *log, casadi_real *x_out, casadi_real *xk_out, casadi_real *hw_out,
                  long long *n_done, int *status_log);

#ifdef __cplusplus
}
#endif

#endif
