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
#define ${PU}_NXK ${NXK}      /* whole controller state (layout "state" in ${P}.json) */
#define ${PU}_NHW ${NHW}      /* p_hw: simulated actuators and sensors (layout "hardware") */
#define ${PU}_NHWS ${NHWS}    /* simulated hardware state: applied torque, sensor history */
#define ${PU}_MAX_DELAY ${MAX_DELAY}  /* deepest simulated sensor delay, samples */
#define ${PU}_NP ${NP}        /* robot parameters (plant and model alike) */
#define ${PU}_NCTRL ${NCTRL}  /* p_ctrl: gains, eps, rho, P1, force controller, guards, tau limits */
#define ${PU}_NSIM ${NSIM}    /* p_sim: plant substep h, Baumgarte a and b */
#define ${PU}_NMEAS ${NMEAS}  /* measurement [q; dq; theta; dtheta; lambda] */
#define ${PU}_NREF ${NREF}    /* reference [qd; dqd; ddqd; lambda_d] */
#define ${PU}_NDIAG ${NDIAG}  /* diagnostics [theta_d; rho; beta; e5; e6; dq_used; dtheta_used; guard] */
#define ${PU}_NLOG ${NLOG}    /* one simulation log row: true signals, tau, diag, true phi, tau applied, measured */
#define ${PU}_SZ_W ${SZ_W}    /* largest work array of any generated function */
${DIAG_OFFSETS}

/* Status bits returned by ${P}_step (and ${P}_simulate); any FATAL bit stops the step. */
${STATUS}
#define ${PU}_GUARD_OFFSET ${GUARD_OFFSET}  /* p_ctrl offset of the guard thresholds, GUARD_* order */
#define ${PU}_NGUARD ${NGUARD}  /* guard thresholds, and the values they judge in diag's guard block */

typedef struct {
  casadi_real p_model[${PU}_NP];    /* the controller's robot parameters */
  casadi_real p_ctrl[${PU}_NCTRL];  /* layout in ${P}.json; tau_max = INFINITY for no limit */
} ${P}_params;

typedef struct {
  ${MEASUREMENT_FIELDS}  /* layout "measurement" in ${P}.json */
} ${P}_measurement;

typedef struct {
  ${REFERENCE_FIELDS}  /* layout "reference" */
} ${P}_reference;

typedef struct {
  /* Zeroed by ${P}_init. Layout "state" in ${P}.json: the force controller's
   * xc, a started flag, the time since the first sample, the first sample's
   * errors (bumpless start) and the velocity estimator's state. */
  casadi_real x[${PU}_NXK];
} ${P}_state;

typedef struct {
  casadi_real p_plant[${PU}_NP];  /* the true robot's parameters */
  casadi_real p_sim[${PU}_NSIM];
} ${P}_plant_params;

typedef struct {
  ${PLANT_STATE_FIELDS}  /* layout "plant_state" */
} ${P}_plant_state;

/* The model hash this code was generated for (checked by the runtime). */
const char *${P}_model_hash(void);

/* Digest of the sources the library was built from ("unstamped" outside the Makefile). */
const char *${P}_source_digest(void);

/* Reset the controller: the next step is a first sample (bumpless start, estimator at rest). */
void ${P}_init(${P}_state *state);

/* Reset the controller to take over from the torque the drives hold now, tau_held (n, N m):
 * with start_time > 0, the first step's tau is tau_held, and the model's holding torque, off by its
 * error in the joints' stiffness, fades in over start_time (bumpless transfer). */
void ${P}_init_held(${P}_state *state, const casadi_real *tau_held);

/* One control sample. Writes tau (n) and, if diag is not NULL, the diagnostics
 * (NDIAG). Returns status bits; on any fatal bit tau is zero and the state is not
 * advanced. diag is written whenever the law's outputs are finite, also on a fatal
 * guard bit: its guard block holds the values that were judged (GUARD_* order). */
int ${P}_step(const ${P}_params *params, const ${P}_measurement *meas,
              const ${P}_reference *ref, ${P}_state *state, casadi_real *tau,
              casadi_real *diag);

/* What the plant's sensors report at a state: the measurement, the true phi (m)
 * and, if guard is not NULL, the true plant's values of the guards (NGUARD, in
 * GUARD_* order: |det J_sigma|, |det D|, max |phi|, and their scale-free ratios). */
int ${P}_plant_measure(const ${P}_plant_params *pp, const ${P}_plant_state *x,
                       ${P}_measurement *meas, casadi_real *phi, casadi_real *guard);

/* One RK4 substep of the true plant with tau held. */
int ${P}_plant_step(const ${P}_plant_params *pp, const casadi_real *tau, ${P}_plant_state *x);

/* The simulated robot one sample at a time, the two halves of ${P}_simulate
 * around ${P}_step, for a loop that runs the controller itself (a wall-clock
 * loop). robot_read, at global sample k: the true signals and what the sensors
 * of p_hw report (each NMEAS, packed q, dq, theta, dtheta, lambda), the true
 * phi (m), and *first (the robot's first sample); it returns the plant's
 * status bits (contact lost by the true lambda, the true J_sigma and D against
 * p_ctrl's guards) or an evaluation error. robot_write: tau through the
 * actuators (applied, n), then substeps RK4 steps of the plant state x (NX).
 * Called in turn with ${P}_step, they give ${P}_simulate's bits. */
int ${P}_robot_read(long long k, unsigned long long seed, const casadi_real *x, casadi_real *hw,
                    const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                    const casadi_real *p_ctrl, casadi_real *truth, casadi_real *meas, casadi_real *phi,
                    int *first);
int ${P}_robot_write(long long substeps, int first, const casadi_real *tau, casadi_real *x, casadi_real *hw,
                     const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                     casadi_real *applied);

/* The simulated sensors and actuators alone, for a plant of the caller's (another simulator, or
 * a test rig): the halves of robot_read and robot_write that do not touch this library's plant.
 * sense, at global sample k: what the sensors of p_hw report (NMEAS) for the true signals truth
 * (NMEAS, packed q, dq, theta, dtheta, lambda), and *first (the robot's first sample). actuate:
 * the command tau through the actuators of p_hw over one control period (s): applied (n). Both
 * keep their state in hw (NHWS), as robot_read and robot_write do. */
int ${P}_sense(long long k, unsigned long long seed, const casadi_real *truth, casadi_real *hw,
               const casadi_real *p_hw, casadi_real *meas, int *first);
void ${P}_actuate(casadi_real period, int first, const casadi_real *tau, casadi_real *hw, const casadi_real *p_hw,
                  casadi_real *applied);

/* Whether the simulated hardware p_hw is ideal, so that ${P}_simulate with fuse
 * runs each sample as one function: the sensors report the truth (no noise,
 * bias, quantisation or delay) and the actuators apply the command (no limit,
 * rate limit or lag). */
int ${P}_fuses(const casadi_real *p_hw);

/* Simulation: n_steps samples from the plant state x0, controller state xk0
 * and hardware state hw0 (all zero at the start of a run), substeps RK4 steps
 * per sample, through the actuators and sensors of p_hw. k0 is the global
 * index of the first sample: the sensor noise of sample k is drawn from
 * (seed, k) alone, so a run split into several calls gives the same bits.
 * ref holds n_steps rows of NREF, log receives n_steps rows of NLOG. Stops at
 * the first fatal status; *n_done counts complete rows, and the stopping
 * sample's row is logged with its (safe) output. With fuse != 0 and ideal
 * hardware (${P}_fuses), each sample is one generated function (${P}_sample: the plant's output, the law
 * and the first RK4 substep), with the same bits as the sample taken apart. */
int ${P}_simulate(long long n_steps, long long substeps, long long k0, unsigned long long seed, int fuse,
                  const casadi_real *x0, const casadi_real *xk0, const casadi_real *hw0,
                  const casadi_real *ref, const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim, const casadi_real *p_hw,
                  casadi_real *log, casadi_real *x_out, casadi_real *xk_out, casadi_real *hw_out,
                  long long *n_done, int *status_log);

#ifdef __cplusplus
}
#endif

#endif
