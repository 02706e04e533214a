/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.
 * Controller API, from codegen/templates/api.c.
 * Generator: codegen (this repository), CasADi 3.7.2
 * Inputs: robot=paper_two_link sigma=[2] (1-based) n_xc=2
 * Model hash: 8969a88e4e02e58c
 * SX operations: controller 668, controller_steady 467, plant_rk4 627, plant_output 170, sample 1301, sample_steady 1101, constraint 29, static_theta 67, joint_diagonals 12
 */
#include <stdint.h>
#include <string.h>

#include "fjr_paper_two_link_s2_c2_api.h"

#define SZ_ARG 7
#define SZ_RES 8
#define SZ_IW 0
/* Work arrays per caller, so that step's stack holds only what its controllers need. */
#define SZ_W_STEP 69
#define SZ_W_PLANT 69
#define SZ_W_SAMPLE 103
/* Offsets of the blocks of p_hw, of the hardware state, of a log row, of p_sim,
 * of the controller state, of p_ctrl, and within the guard thresholds and the
 * estimator's settings (layouts "hardware", "hardware_state", "log",
 * "simulation", "state", "control", and codegen.layout.GUARDS and ESTIMATOR). */
#define FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_LIMIT 0
#define FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_RATE 2
#define FJR_PAPER_TWO_LINK_S2_C2_HW_LAG 4
#define FJR_PAPER_TWO_LINK_S2_C2_HW_QUANTUM 6
#define FJR_PAPER_TWO_LINK_S2_C2_HW_SIGMA 15
#define FJR_PAPER_TWO_LINK_S2_C2_HW_BIAS 24
#define FJR_PAPER_TWO_LINK_S2_C2_HW_DELAY 33
#define FJR_PAPER_TWO_LINK_S2_C2_HW_CONTACT_FATAL 42
#define FJR_PAPER_TWO_LINK_S2_C2_HWS_TAU_APPLIED 0
#define FJR_PAPER_TWO_LINK_S2_C2_HWS_FILLED 2
#define FJR_PAPER_TWO_LINK_S2_C2_HWS_HISTORY 3
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_Q 0
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_DQ 2
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_THETA 4
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_DTHETA 6
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_LAMBDA 8
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_TAU 9
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_THETA_D 11
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_RHO 13
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_BETA 16
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_E5 17
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_E6 18
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_DQ_USED 19
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_DTHETA_USED 21
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_GUARD 23
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_PHI 28
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_TAU_APPLIED 29
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_Q_MEAS 31
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_DQ_MEAS 33
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_THETA_MEAS 35
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_DTHETA_MEAS 37
#define FJR_PAPER_TWO_LINK_S2_C2_LOG_LAMBDA_MEAS 39
#define FJR_PAPER_TWO_LINK_S2_C2_SIM_H 0
#define FJR_PAPER_TWO_LINK_S2_C2_SIM_BAUMGARTE 1
#define FJR_PAPER_TWO_LINK_S2_C2_XK_XC 0
#define FJR_PAPER_TWO_LINK_S2_C2_XK_STARTED 2
#define FJR_PAPER_TWO_LINK_S2_C2_XK_T 3
#define FJR_PAPER_TWO_LINK_S2_C2_XK_OFFSET 4
#define FJR_PAPER_TWO_LINK_S2_C2_XK_POS_HAT 9
#define FJR_PAPER_TWO_LINK_S2_C2_XK_VEL_HAT 13
#define FJR_PAPER_TWO_LINK_S2_C2_XK_TAU_PREV 17
#define FJR_PAPER_TWO_LINK_S2_C2_XK_Z 19
#define FJR_PAPER_TWO_LINK_S2_C2_XK_HELD 20
#define FJR_PAPER_TWO_LINK_S2_C2_XK_TAU_OFFSET 21
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_K1 0
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_K2 1
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_K3 2
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_K4 3
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_K5 4
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_EPS 5
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_RHO 8
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_P1 23
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_AC 27
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_BC 31
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_CC 33
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_DC 35
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_GUARD 36
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_TAU_MAX 41
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_L_AW 43
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_XC_START 45
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_PERIOD 47
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_START_TIME 48
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_ESTIMATOR 49
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_KI 53
#define FJR_PAPER_TWO_LINK_S2_C2_CTRL_FEEDFORWARD 54
#define FJR_PAPER_TWO_LINK_S2_C2_GUARD_DET_J_SIGMA_MIN 0
#define FJR_PAPER_TWO_LINK_S2_C2_GUARD_DET_D_MIN 1
#define FJR_PAPER_TWO_LINK_S2_C2_GUARD_PHI_MAX 2
#define FJR_PAPER_TWO_LINK_S2_C2_GUARD_J_SIGMA_RATIO_MIN 3
#define FJR_PAPER_TWO_LINK_S2_C2_GUARD_D_RATIO_MIN 4
#define FJR_PAPER_TWO_LINK_S2_C2_EST_ON 0
#define FJR_PAPER_TWO_LINK_S2_C2_EST_OMEGA 1
#define FJR_PAPER_TWO_LINK_S2_C2_EST_ZETA 2
#define FJR_PAPER_TWO_LINK_S2_C2_EST_MODEL 3

/* The build stamps a digest of the C sources it compiled (see the Makefile), so
 * the runtime can refuse a library built from sources other than generated/. */
#ifndef FJR_SOURCE_DIGEST
#define FJR_SOURCE_DIGEST "unstamped"
#endif

const char *fjr_paper_two_link_s2_c2_model_hash(void) { return FJR_PAPER_TWO_LINK_S2_C2_MODEL_HASH; }

const char *fjr_paper_two_link_s2_c2_source_digest(void) { return FJR_SOURCE_DIGEST; }

/* A value is not finite when its exponent bits are all ones, which is when adding one to
 * the exponent field carries into the sign bit. An AND, an ADD and an OR per value, with
 * no branch, which the compiler vectorises: 4x faster than isfinite in a loop. */
#ifdef FJR_FLOAT
typedef uint32_t real_bits;
#define EXPONENT 0x7F800000UL
#define EXPONENT_ONE 0x00800000UL
#else
typedef uint64_t real_bits;
#define EXPONENT 0x7FF0000000000000ULL
#define EXPONENT_ONE 0x0010000000000000ULL
#endif

static int all_finite(const casadi_real *v, int n) {
  real_bits acc = 0, b;
  int i;
  for (i = 0; i < n; ++i) {
    memcpy(&b, v + i, sizeof b);
    acc |= (real_bits)((b & EXPONENT) + EXPONENT_ONE);
  }
  return !(acc >> (8 * sizeof acc - 1));
}

/* Structs to and from the flat vectors of the generated functions (layouts in fjr_paper_two_link_s2_c2.json). */
static void pack_measurement(const fjr_paper_two_link_s2_c2_measurement *s, casadi_real *v) {
  memcpy(v + 0, s->q, sizeof s->q);
  memcpy(v + 2, s->dq, sizeof s->dq);
  memcpy(v + 4, s->theta, sizeof s->theta);
  memcpy(v + 6, s->dtheta, sizeof s->dtheta);
  memcpy(v + 8, s->lambda, sizeof s->lambda);
}

static void unpack_measurement(const casadi_real *v, fjr_paper_two_link_s2_c2_measurement *s) {
  memcpy(s->q, v + 0, sizeof s->q);
  memcpy(s->dq, v + 2, sizeof s->dq);
  memcpy(s->theta, v + 4, sizeof s->theta);
  memcpy(s->dtheta, v + 6, sizeof s->dtheta);
  memcpy(s->lambda, v + 8, sizeof s->lambda);
}

static void pack_reference(const fjr_paper_two_link_s2_c2_reference *s, casadi_real *v) {
  memcpy(v + 0, s->qd, sizeof s->qd);
  memcpy(v + 1, s->dqd, sizeof s->dqd);
  memcpy(v + 2, s->ddqd, sizeof s->ddqd);
  memcpy(v + 3, s->lambda_d, sizeof s->lambda_d);
}

static void unpack_reference(const casadi_real *v, fjr_paper_two_link_s2_c2_reference *s) {
  memcpy(s->qd, v + 0, sizeof s->qd);
  memcpy(s->dqd, v + 1, sizeof s->dqd);
  memcpy(s->ddqd, v + 2, sizeof s->ddqd);
  memcpy(s->lambda_d, v + 3, sizeof s->lambda_d);
}

static void pack_state(const fjr_paper_two_link_s2_c2_plant_state *s, casadi_real *v) {
  memcpy(v + 0, s->q, sizeof s->q);
  memcpy(v + 2, s->dq, sizeof s->dq);
  memcpy(v + 4, s->theta, sizeof s->theta);
  memcpy(v + 6, s->dtheta, sizeof s->dtheta);
}

static void unpack_state(const casadi_real *v, fjr_paper_two_link_s2_c2_plant_state *s) {
  memcpy(s->q, v + 0, sizeof s->q);
  memcpy(s->dq, v + 2, sizeof s->dq);
  memcpy(s->theta, v + 4, sizeof s->theta);
  memcpy(s->dtheta, v + 6, sizeof s->dtheta);
}

void fjr_paper_two_link_s2_c2_init(fjr_paper_two_link_s2_c2_state *state) {
  memset(state, 0, sizeof *state);
}

void fjr_paper_two_link_s2_c2_init_held(fjr_paper_two_link_s2_c2_state *state, const casadi_real *tau_held) {
  memset(state, 0, sizeof *state);
  memcpy(state->x + FJR_PAPER_TWO_LINK_S2_C2_XK_TAU_PREV, tau_held, FJR_PAPER_TWO_LINK_S2_C2_N * sizeof *tau_held);
  state->x[FJR_PAPER_TWO_LINK_S2_C2_XK_HELD] = FJR_R(1.0);
}

/* Whether the steady law applies: once started, past the start, and without the
 * model-driven observer. There fjr_paper_two_link_s2_c2_controller_steady gives the full law's bits
 * in some 40 % fewer operations (codegen.functions.controller). */
static int steady(const casadi_real *p_ctrl, const casadi_real *xk) {
  return xk[FJR_PAPER_TWO_LINK_S2_C2_XK_STARTED] != FJR_R(0.0) && xk[FJR_PAPER_TWO_LINK_S2_C2_XK_T] >= p_ctrl[FJR_PAPER_TWO_LINK_S2_C2_CTRL_START_TIME] &&
         p_ctrl[FJR_PAPER_TWO_LINK_S2_C2_CTRL_ESTIMATOR + FJR_PAPER_TWO_LINK_S2_C2_EST_MODEL] == FJR_R(0.0);
}

/* The law writes its outputs [tau; xk_next; diag] into one array, which one pass checks. */
#define OUT_XK FJR_PAPER_TWO_LINK_S2_C2_N
#define OUT_DIAG (FJR_PAPER_TWO_LINK_S2_C2_N + FJR_PAPER_TWO_LINK_S2_C2_NXK)
#define NOUT (FJR_PAPER_TWO_LINK_S2_C2_N + FJR_PAPER_TWO_LINK_S2_C2_NXK + FJR_PAPER_TWO_LINK_S2_C2_NDIAG)

/* The step's status from the law's flags and outputs; a fatal one zeroes tau and keeps the state. */
static int conclude(casadi_real flags, const casadi_real *out, fjr_paper_two_link_s2_c2_state *state, casadi_real *tau,
                    casadi_real *diag) {
  int status = (int)flags;
  if (!all_finite(out, NOUT)) status |= FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_OUTPUT;
  /* A finite diag is written even when the step is refused: its guard block says why. */
  if (diag && !(status & FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_OUTPUT)) memcpy(diag, out + OUT_DIAG, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NDIAG);
  if (status & FJR_PAPER_TWO_LINK_S2_C2_FATAL) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
    return status;
  }
  memcpy(tau, out, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
  memcpy(state->x, out + OUT_XK, sizeof state->x);
  return status;
}

int fjr_paper_two_link_s2_c2_step(const fjr_paper_two_link_s2_c2_params *params, const fjr_paper_two_link_s2_c2_measurement *meas,
              const fjr_paper_two_link_s2_c2_reference *ref, fjr_paper_two_link_s2_c2_state *state, casadi_real *tau,
              casadi_real *diag) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[SZ_W_STEP > 0 ? SZ_W_STEP : 1];
  casadi_real m[FJR_PAPER_TWO_LINK_S2_C2_NMEAS], r[FJR_PAPER_TWO_LINK_S2_C2_NREF], out[NOUT], flags = 0;

  pack_measurement(meas, m);
  pack_reference(ref, r);
  if (!all_finite(m, FJR_PAPER_TWO_LINK_S2_C2_NMEAS) || !all_finite(r, FJR_PAPER_TWO_LINK_S2_C2_NREF) ||
      !all_finite(state->x, FJR_PAPER_TWO_LINK_S2_C2_NXK)) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
    return FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_INPUT;
  }
  arg[0] = m; arg[1] = r; arg[2] = state->x; arg[3] = params->p_model; arg[4] = params->p_ctrl;
  res[0] = out; res[1] = out + OUT_XK; res[2] = out + OUT_DIAG; res[3] = &flags;
  if (steady(params->p_ctrl, state->x) ? fjr_paper_two_link_s2_c2_controller_steady(arg, res, iw, w, 0)
                                       : fjr_paper_two_link_s2_c2_controller(arg, res, iw, w, 0)) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
    return FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED;
  }
  return conclude(flags, out, state, tau, diag);
}

int fjr_paper_two_link_s2_c2_plant_measure(const fjr_paper_two_link_s2_c2_plant_params *pp, const fjr_paper_two_link_s2_c2_plant_state *x,
                       fjr_paper_two_link_s2_c2_measurement *meas, casadi_real *phi, casadi_real *guard) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[SZ_W_PLANT > 0 ? SZ_W_PLANT : 1];
  casadi_real v[FJR_PAPER_TWO_LINK_S2_C2_NX], unused_guard[FJR_PAPER_TWO_LINK_S2_C2_NGUARD];

  pack_state(x, v);
  memcpy(meas->q, x->q, sizeof x->q);
  memcpy(meas->dq, x->dq, sizeof x->dq);
  memcpy(meas->theta, x->theta, sizeof x->theta);
  memcpy(meas->dtheta, x->dtheta, sizeof x->dtheta);
  arg[0] = v; arg[1] = pp->p_plant; arg[2] = pp->p_sim;
  res[0] = meas->lambda; res[1] = phi; res[2] = guard ? guard : unused_guard;
  return fjr_paper_two_link_s2_c2_plant_output(arg, res, iw, w, 0) ? FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED : FJR_PAPER_TWO_LINK_S2_C2_OK;
}

int fjr_paper_two_link_s2_c2_plant_step(const fjr_paper_two_link_s2_c2_plant_params *pp, const casadi_real *tau, fjr_paper_two_link_s2_c2_plant_state *x) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[SZ_W_PLANT > 0 ? SZ_W_PLANT : 1];
  casadi_real v[FJR_PAPER_TWO_LINK_S2_C2_NX], v_next[FJR_PAPER_TWO_LINK_S2_C2_NX];

  pack_state(x, v);
  arg[0] = v; arg[1] = tau; arg[2] = pp->p_plant; arg[3] = pp->p_sim;
  res[0] = v_next;
  if (fjr_paper_two_link_s2_c2_plant_rk4(arg, res, iw, w, 0)) return FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED;
  unpack_state(v_next, x);
  return all_finite(v_next, FJR_PAPER_TWO_LINK_S2_C2_NX) ? FJR_PAPER_TWO_LINK_S2_C2_OK : FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_STATE;
}

/* Counter-based noise: SplitMix64's output number ctr for the stream of seed
 * (a pure function of both), so a sample's noise does not depend on how the
 * run is split into calls. */
static unsigned long long mix64(unsigned long long z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

static casadi_real uniform(unsigned long long seed, unsigned long long ctr) {
  return (casadi_real)(mix64(mix64(seed) + ctr * 0x9E3779B97F4A7C15ULL) >> 11) * FJR_R(1.1102230246251565e-16);
}

/* A standard normal (Box-Muller) for entry i of sample k. */
static casadi_real gaussian(unsigned long long seed, long long k, int i) {
  unsigned long long ctr = 2ULL * ((unsigned long long)k * FJR_PAPER_TWO_LINK_S2_C2_NMEAS + (unsigned long long)i);
  casadi_real u1 = uniform(seed, ctr) + FJR_R(1.1102230246251565e-16);  /* (0, 1]: log stays finite */
  casadi_real u2 = uniform(seed, ctr + 1ULL);
  return FJR_MATH(sqrt)(FJR_R(-2.0) * FJR_MATH(log)(u1)) * FJR_MATH(cos)(FJR_R(6.283185307179586) * u2);
}

/* Sample k's sensor reading v into the history ring; before the first sample
 * the robot is taken to have sat still, so the ring starts full of it. */
static void remember(casadi_real *hw, long long k, const casadi_real *v) {
  casadi_real *ring = hw + FJR_PAPER_TWO_LINK_S2_C2_HWS_HISTORY;
  long long j, slot = k % (FJR_PAPER_TWO_LINK_S2_C2_MAX_DELAY + 1);

  memcpy(ring + slot * FJR_PAPER_TWO_LINK_S2_C2_NMEAS, v, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NMEAS);
  if (hw[FJR_PAPER_TWO_LINK_S2_C2_HWS_FILLED] == FJR_R(0.0)) {
    for (j = 0; j <= FJR_PAPER_TWO_LINK_S2_C2_MAX_DELAY; ++j) memcpy(ring + j * FJR_PAPER_TWO_LINK_S2_C2_NMEAS, v, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NMEAS);
    hw[FJR_PAPER_TWO_LINK_S2_C2_HWS_FILLED] = FJR_R(1.0);
  }
}

/* The sensors: measured = Q(true + bias + sigma n), then delayed by whole
 * samples. The history ring holds the last MAX_DELAY + 1 readings. */
static void sense(const casadi_real *p_hw, casadi_real *hw, unsigned long long seed, long long k,
                  const fjr_paper_two_link_s2_c2_measurement *truth, fjr_paper_two_link_s2_c2_measurement *meas) {
  casadi_real t[FJR_PAPER_TWO_LINK_S2_C2_NMEAS], out[FJR_PAPER_TWO_LINK_S2_C2_NMEAS];
  casadi_real *ring = hw + FJR_PAPER_TWO_LINK_S2_C2_HWS_HISTORY;
  const casadi_real *quantum = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_QUANTUM, *sigma = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_SIGMA;
  const casadi_real *bias = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_BIAS, *delay = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_DELAY;
  const long long slots = FJR_PAPER_TWO_LINK_S2_C2_MAX_DELAY + 1;
  int i;

  pack_measurement(truth, t);
  for (i = 0; i < FJR_PAPER_TWO_LINK_S2_C2_NMEAS; ++i) {
    casadi_real v = t[i];
    if (bias[i] != FJR_R(0.0)) v += bias[i];
    if (sigma[i] > FJR_R(0.0)) v += sigma[i] * gaussian(seed, k, i);
    if (quantum[i] > FJR_R(0.0)) v = FJR_MATH(floor)(v / quantum[i]) * quantum[i];
    t[i] = v;
  }
  remember(hw, k, t);
  for (i = 0; i < FJR_PAPER_TWO_LINK_S2_C2_NMEAS; ++i) {
    long long back = (long long)delay[i];
    out[i] = ring[((k - back) % slots + slots) % slots * FJR_PAPER_TWO_LINK_S2_C2_NMEAS + i];
  }
  memcpy(meas->q, out, sizeof meas->q);
  memcpy(meas->dq, out + FJR_PAPER_TWO_LINK_S2_C2_N, sizeof meas->dq);
  memcpy(meas->theta, out + 2 * FJR_PAPER_TWO_LINK_S2_C2_N, sizeof meas->theta);
  memcpy(meas->dtheta, out + 3 * FJR_PAPER_TWO_LINK_S2_C2_N, sizeof meas->dtheta);
  memcpy(meas->lambda, out + 4 * FJR_PAPER_TWO_LINK_S2_C2_N, sizeof meas->lambda);
}

/* The actuators: the command through a first-order lag, a rate limit and a
 * torque limit, held over the control period dt. hw holds the applied torque;
 * at the first sample (first != 0) the actuator already gives the command,
 * as it did for whatever held the robot before the controller took over. */
static void actuate(const casadi_real *p_hw, casadi_real *hw, casadi_real dt, int first,
                    const casadi_real *tau, casadi_real *applied) {
  const casadi_real *limit = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_LIMIT, *rate = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_RATE;
  const casadi_real *lag = p_hw + FJR_PAPER_TWO_LINK_S2_C2_HW_LAG;
  casadi_real *prev = hw + FJR_PAPER_TWO_LINK_S2_C2_HWS_TAU_APPLIED;
  int i;

  if (first) memcpy(prev, tau, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
  for (i = 0; i < FJR_PAPER_TWO_LINK_S2_C2_N; ++i) {
    casadi_real v = tau[i];
    if (lag[i] > FJR_R(0.0)) v = prev[i] + (FJR_R(1.0) - FJR_MATH(exp)(-dt / lag[i])) * (v - prev[i]);
    if (rate[i] * dt < FJR_MATH(fabs)(v - prev[i])) v = v > prev[i] ? prev[i] + rate[i] * dt : prev[i] - rate[i] * dt;
    if (v > limit[i]) v = limit[i];
    if (v < -limit[i]) v = -limit[i];
    applied[i] = prev[i] = v;
  }
}

/* Whether a guard fails: its absolute value below its threshold, or its scale-free ratio not at
 * least its own (so that a NaN ratio fails too), as the law judges its model's. */
static int guard_fails(const casadi_real *guard, const casadi_real *limits, int absolute, int ratio) {
  return guard[absolute] < limits[absolute] || !(guard[ratio] >= limits[ratio]);
}

/* The plant's own status bits: contact lost by the true lambda (a pull, or no force), and the true
 * J_sigma and D against the controller's guard thresholds (limits). */
static int plant_bits(const casadi_real *lambda, const casadi_real *guard, const casadi_real *limits) {
  int i, bits = FJR_PAPER_TWO_LINK_S2_C2_OK;

  for (i = 0; i < FJR_PAPER_TWO_LINK_S2_C2_M; ++i) {
    if (lambda[i] <= FJR_R(0.0)) bits |= FJR_PAPER_TWO_LINK_S2_C2_CONTACT_LOST;  /* a compliant surface's force is 0 off it */
  }
  if (guard_fails(guard, limits, FJR_PAPER_TWO_LINK_S2_C2_GUARD_DET_J_SIGMA_MIN, FJR_PAPER_TWO_LINK_S2_C2_GUARD_J_SIGMA_RATIO_MIN)) {
    bits |= FJR_PAPER_TWO_LINK_S2_C2_PLANT_J_SIGMA_SINGULAR;
  }
  if (guard_fails(guard, limits, FJR_PAPER_TWO_LINK_S2_C2_GUARD_DET_D_MIN, FJR_PAPER_TWO_LINK_S2_C2_GUARD_D_RATIO_MIN)) bits |= FJR_PAPER_TWO_LINK_S2_C2_PLANT_D_SINGULAR;
  return bits;
}

/* The simulated robot at sample k, before the controller runs: the true
 * signals, what its sensors report, the true phi, whether this is the robot's
 * first sample, and its own status bits (plant_bits). */
static int robot_read(const fjr_paper_two_link_s2_c2_plant_params *pp, const casadi_real *p_hw, const casadi_real *limits,
                      casadi_real *hw, unsigned long long seed, long long k, const fjr_paper_two_link_s2_c2_plant_state *x,
                      fjr_paper_two_link_s2_c2_measurement *truth, fjr_paper_two_link_s2_c2_measurement *meas, casadi_real *phi, int *first,
                      int *plant_status) {
  casadi_real guard[FJR_PAPER_TWO_LINK_S2_C2_NGUARD];
  int status = fjr_paper_two_link_s2_c2_plant_measure(pp, x, truth, phi, guard);

  if (status) return status;
  *first = hw[FJR_PAPER_TWO_LINK_S2_C2_HWS_FILLED] == FJR_R(0.0);
  sense(p_hw, hw, seed, k, truth, meas);
  *plant_status = plant_bits(truth->lambda, guard, limits);
  return FJR_PAPER_TWO_LINK_S2_C2_OK;
}

/* The command through the actuators over one control period of substeps RK4
 * steps, then (if advance) those steps of the plant with the applied torque held. */
static int robot_write(const fjr_paper_two_link_s2_c2_plant_params *pp, const casadi_real *p_hw, casadi_real *hw,
                       long long substeps, int advance, int first, const casadi_real *tau,
                       fjr_paper_two_link_s2_c2_plant_state *x, casadi_real *applied) {
  long long j;
  int status = FJR_PAPER_TWO_LINK_S2_C2_OK;

  actuate(p_hw, hw, (casadi_real)substeps * pp->p_sim[FJR_PAPER_TWO_LINK_S2_C2_SIM_H], first, tau, applied);
  for (j = 0; advance && j < substeps; ++j) {
    status = fjr_paper_two_link_s2_c2_plant_step(pp, applied, x);
    if (status) break;
  }
  return status;
}

int fjr_paper_two_link_s2_c2_robot_read(long long k, unsigned long long seed, const casadi_real *x, casadi_real *hw,
                    const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                    const casadi_real *p_ctrl, casadi_real *truth, casadi_real *meas, casadi_real *phi,
                    int *first) {
  fjr_paper_two_link_s2_c2_plant_params pp;
  fjr_paper_two_link_s2_c2_plant_state xs;
  fjr_paper_two_link_s2_c2_measurement t, m;
  int plant = FJR_PAPER_TWO_LINK_S2_C2_OK, status;

  memcpy(pp.p_plant, p_plant, sizeof pp.p_plant);
  memcpy(pp.p_sim, p_sim, sizeof pp.p_sim);
  unpack_state(x, &xs);
  status = robot_read(&pp, p_hw, p_ctrl + FJR_PAPER_TWO_LINK_S2_C2_GUARD_OFFSET, hw, seed, k, &xs, &t, &m, phi, first, &plant);
  if (status) return status;
  pack_measurement(&t, truth);
  pack_measurement(&m, meas);
  return plant;
}

int fjr_paper_two_link_s2_c2_robot_write(long long substeps, int first, const casadi_real *tau, casadi_real *x, casadi_real *hw,
                     const casadi_real *p_plant, const casadi_real *p_sim, const casadi_real *p_hw,
                     casadi_real *applied) {
  fjr_paper_two_link_s2_c2_plant_params pp;
  fjr_paper_two_link_s2_c2_plant_state xs;
  int status;

  memcpy(pp.p_plant, p_plant, sizeof pp.p_plant);
  memcpy(pp.p_sim, p_sim, sizeof pp.p_sim);
  unpack_state(x, &xs);
  status = robot_write(&pp, p_hw, hw, substeps, 1, first, tau, &xs, applied);
  pack_state(&xs, x);
  return status;
}

int fjr_paper_two_link_s2_c2_sense(long long k, unsigned long long seed, const casadi_real *truth, casadi_real *hw,
               const casadi_real *p_hw, casadi_real *meas, int *first) {
  fjr_paper_two_link_s2_c2_measurement t, m;

  unpack_measurement(truth, &t);
  *first = hw[FJR_PAPER_TWO_LINK_S2_C2_HWS_FILLED] == FJR_R(0.0);
  sense(p_hw, hw, seed, k, &t, &m);
  pack_measurement(&m, meas);
  return FJR_PAPER_TWO_LINK_S2_C2_OK;
}

void fjr_paper_two_link_s2_c2_actuate(casadi_real period, int first, const casadi_real *tau, casadi_real *hw, const casadi_real *p_hw,
                  casadi_real *applied) {
  actuate(p_hw, hw, period, first, tau, applied);
}

int fjr_paper_two_link_s2_c2_fuses(const casadi_real *p_hw) {
  int i, ok = 1;

  for (i = 0; i < FJR_PAPER_TWO_LINK_S2_C2_N; ++i) {
    ok &= isinf(p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_LIMIT + i]) && p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_LIMIT + i] > FJR_R(0.0);
    ok &= isinf(p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_RATE + i]) && p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_TAU_RATE + i] > FJR_R(0.0);
    ok &= p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_LAG + i] <= FJR_R(0.0);
  }
  for (i = 0; i < FJR_PAPER_TWO_LINK_S2_C2_NMEAS; ++i) {
    ok &= p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_QUANTUM + i] <= FJR_R(0.0) && p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_SIGMA + i] <= FJR_R(0.0);
    ok &= p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_BIAS + i] == FJR_R(0.0) && p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_DELAY + i] == FJR_R(0.0);
  }
  return ok;
}

/* One sample of fjr_paper_two_link_s2_c2_simulate with ideal hardware, as one generated function
 * (fjr_paper_two_link_s2_c2_sample): robot_read, fjr_paper_two_link_s2_c2_step and robot_write's first RK4 substep,
 * with their bits. It writes the row's true measurement (the log opens with
 * it: [x; lambda]) and phi, and returns the step's status, or -1 if the fused
 * function failed (the caller then runs the sample the long way, which says
 * what failed). x_next is the state after the first substep. */
static int sample_fused(const fjr_paper_two_link_s2_c2_params *params, const fjr_paper_two_link_s2_c2_plant_params *pp, const casadi_real *limits,
                        casadi_real *hw, long long k, int first_call, const casadi_real *x,
                        const casadi_real *rk, fjr_paper_two_link_s2_c2_state *state, casadi_real *row, casadi_real *tau,
                        casadi_real *diag, casadi_real *x_next, int *plant) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[SZ_W_SAMPLE > 0 ? SZ_W_SAMPLE : 1];
  casadi_real *truth = row + FJR_PAPER_TWO_LINK_S2_C2_LOG_Q, out[NOUT], guard[FJR_PAPER_TWO_LINK_S2_C2_NGUARD], flags = 0;
  /* After a call's first sample, x and the controller state are ones this loop found finite. */
  int inputs_finite = all_finite(rk, FJR_PAPER_TWO_LINK_S2_C2_NREF) &&
                      (!first_call || (all_finite(x, FJR_PAPER_TWO_LINK_S2_C2_NX) && all_finite(state->x, FJR_PAPER_TWO_LINK_S2_C2_NXK)));

  arg[0] = x; arg[1] = rk; arg[2] = state->x; arg[3] = pp->p_plant; arg[4] = params->p_model;
  arg[5] = params->p_ctrl; arg[6] = pp->p_sim;
  res[0] = row + FJR_PAPER_TWO_LINK_S2_C2_LOG_LAMBDA; res[1] = row + FJR_PAPER_TWO_LINK_S2_C2_LOG_PHI; res[2] = guard; res[3] = out; res[4] = out + OUT_XK;
  res[5] = out + OUT_DIAG; res[6] = &flags; res[7] = x_next;
  if (steady(params->p_ctrl, state->x) ? fjr_paper_two_link_s2_c2_sample_steady(arg, res, iw, w, 0)
                                       : fjr_paper_two_link_s2_c2_sample(arg, res, iw, w, 0)) {
    return -1;
  }
  memcpy(truth, x, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NX);
  remember(hw, k, truth);
  *plant = plant_bits(truth + FJR_PAPER_TWO_LINK_S2_C2_NX, guard, limits);
  if (!inputs_finite || !all_finite(truth + FJR_PAPER_TWO_LINK_S2_C2_NX, FJR_PAPER_TWO_LINK_S2_C2_M)) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
    return FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_INPUT;
  }
  return conclude(flags, out, state, tau, diag);
}

/* A simulated sample's status from its step's: the step flags the measured lambda, the
 * simulation judges contact by the true one (plant's bits), except before contact (the
 * step's APPROACH bit); fatal, also for a lost contact where p_hw says so. */
static int judged(int step_status, int plant, int contact_fatal, int *fatal) {
  int status = (step_status & ~FJR_PAPER_TWO_LINK_S2_C2_CONTACT_LOST) |
               ((step_status & FJR_PAPER_TWO_LINK_S2_C2_APPROACH) ? (plant & ~FJR_PAPER_TWO_LINK_S2_C2_CONTACT_LOST) : plant);

  *fatal = (status & FJR_PAPER_TWO_LINK_S2_C2_FATAL) || (contact_fatal && (status & FJR_PAPER_TWO_LINK_S2_C2_CONTACT_LOST));
  return status;
}

int fjr_paper_two_link_s2_c2_simulate(long long n_steps, long long substeps, long long k0, unsigned long long seed, int fuse,
                  const casadi_real *x0, const casadi_real *xk0, const casadi_real *hw0,
                  const casadi_real *ref, const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim, const casadi_real *p_hw,
                  casadi_real *log, casadi_real *x_out, casadi_real *xk_out, casadi_real *hw_out,
                  long long *n_done, int *status_log) {
  fjr_paper_two_link_s2_c2_params params;
  fjr_paper_two_link_s2_c2_plant_params pp;
  fjr_paper_two_link_s2_c2_plant_state x;
  fjr_paper_two_link_s2_c2_state state;
  fjr_paper_two_link_s2_c2_measurement truth, meas;
  fjr_paper_two_link_s2_c2_reference r;
  casadi_real tau[FJR_PAPER_TWO_LINK_S2_C2_N], applied[FJR_PAPER_TWO_LINK_S2_C2_N], diag[FJR_PAPER_TWO_LINK_S2_C2_NDIAG], phi[FJR_PAPER_TWO_LINK_S2_C2_M];
  casadi_real hw[FJR_PAPER_TWO_LINK_S2_C2_NHWS], v[FJR_PAPER_TWO_LINK_S2_C2_NX], v_next[FJR_PAPER_TWO_LINK_S2_C2_NX];
  const casadi_real *limits = p_ctrl + FJR_PAPER_TWO_LINK_S2_C2_GUARD_OFFSET;
  const int contact_fatal = p_hw[FJR_PAPER_TWO_LINK_S2_C2_HW_CONTACT_FATAL] != FJR_R(0.0);
  const int fused = fuse && fjr_paper_two_link_s2_c2_fuses(p_hw);
  long long k, j;
  int first, fatal, plant, moved, status = FJR_PAPER_TWO_LINK_S2_C2_OK, worst = FJR_PAPER_TWO_LINK_S2_C2_OK;

  memcpy(params.p_model, p_model, sizeof params.p_model);
  memcpy(params.p_ctrl, p_ctrl, sizeof params.p_ctrl);
  memcpy(pp.p_plant, p_plant, sizeof pp.p_plant);
  memcpy(pp.p_sim, p_sim, sizeof pp.p_sim);
  memcpy(v, x0, sizeof v);
  memcpy(state.x, xk0, sizeof state.x);
  memcpy(hw, hw0, sizeof hw);
  *n_done = 0;
  for (k = 0; k < n_steps; ++k) {
    casadi_real *row = log + k * FJR_PAPER_TWO_LINK_S2_C2_NLOG;
    const casadi_real *rk = ref + k * FJR_PAPER_TWO_LINK_S2_C2_NREF;

    memset(diag, 0, sizeof diag);
    status = fused ? sample_fused(&params, &pp, limits, hw, k0 + k, k == 0, v, rk, &state, row, tau, diag, v_next,
                                 &plant) : -1;
    if (status >= 0) {
      /* The actuators apply the command: what actuate does when they are ideal. */
      memcpy(hw + FJR_PAPER_TWO_LINK_S2_C2_HWS_TAU_APPLIED, tau, sizeof tau);
      memcpy(applied, tau, sizeof tau);
      memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_LOG_Q_MEAS, row + FJR_PAPER_TWO_LINK_S2_C2_LOG_Q, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NMEAS);
      status = judged(status, plant, contact_fatal, &fatal);
      moved = FJR_PAPER_TWO_LINK_S2_C2_OK;
      if (!fatal) {
        memcpy(v, v_next, sizeof v);
        moved = all_finite(v, FJR_PAPER_TWO_LINK_S2_C2_NX) ? FJR_PAPER_TWO_LINK_S2_C2_OK : FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_STATE;
        if (substeps > 1 && moved == FJR_PAPER_TWO_LINK_S2_C2_OK) {
          unpack_state(v, &x);
          for (j = 1; moved == FJR_PAPER_TWO_LINK_S2_C2_OK && j < substeps; ++j) moved = fjr_paper_two_link_s2_c2_plant_step(&pp, applied, &x);
          pack_state(&x, v);
        }
      }
    } else {
      unpack_state(v, &x);
      status = robot_read(&pp, p_hw, limits, hw, seed, k0 + k, &x, &truth, &meas, phi, &first, &plant);
      if (status) break;
      unpack_reference(rk, &r);
      status = judged(fjr_paper_two_link_s2_c2_step(&params, &meas, &r, &state, tau, diag), plant, contact_fatal, &fatal);
      moved = robot_write(&pp, p_hw, hw, substeps, !fatal, first, tau, &x, applied);
      pack_state(&x, v);
      pack_measurement(&truth, row + FJR_PAPER_TWO_LINK_S2_C2_LOG_Q);
      memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_LOG_PHI, phi, sizeof phi);
      pack_measurement(&meas, row + FJR_PAPER_TWO_LINK_S2_C2_LOG_Q_MEAS);
    }
    memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_LOG_TAU, tau, sizeof tau);
    memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_LOG_THETA_D, diag, sizeof diag);  /* diag's blocks follow theta_d in the log */
    memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_LOG_TAU_APPLIED, applied, sizeof applied);
    if (status_log) status_log[k] = status;
    *n_done = k + 1;
    worst |= status;
    if (fatal) break;
    status = moved;
    if (status) break;
  }
  memcpy(x_out, v, sizeof v);
  memcpy(xk_out, state.x, sizeof state.x);
  memcpy(hw_out, hw, sizeof hw);
  return worst | status;
}
