/* EVAL_FAILED driven from the C. CasADi's SX functions cannot fail, so the
 * generated functions are wrapped at link time (ld --wrap): the wrapper runs
 * the real function, then on request scribbles NaN over its outputs and
 * returns 1, as a failing evaluation may. The API must report EVAL_FAILED,
 * zero tau, and leave the controller and plant states untouched; P_simulate
 * must stop there. A failed fused sample is run again the long way, with the same bits. Exit 0 when every check holds; stderr names the first that
 * does not. Built and run by tests/test_harness.py. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "paper_fig4_scenario.h"
#include "reference.h"

/* The scenario header names functions (SC) but not every macro of the API header. */
#define PU(name) FJR_PAPER_TWO_LINK_S2_C2_##name
#define LOG_TAU SC_NMEAS  /* a log row opens with the true measurement, then tau (log_layout) */
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define WRAP(f) CAT(__wrap_, SC(f))
#define REAL(f) CAT(__real_, SC(f))
#define CASADI_ARGS const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem

enum { NONE, CONTROLLER, PLANT_RK4, PLANT_OUTPUT, SAMPLE };  /* CONTROLLER: either law; SAMPLE: either fused one */
static int fail_in = NONE;   /* which function fails ... */
static long fail_at = 0;     /* ... at its fail_at-th call from now (0: the next) */

static int failing(int which, casadi_real **res, int n_res) {
  int i;
  if (fail_in != which || fail_at-- > 0) return 0;
  fail_in = NONE;
  for (i = 0; i < n_res; ++i) {
    if (res[i]) res[i][0] = (casadi_real)NAN;
  }
  return 1;
}

/* The real function, then a failure on request: one wrapper per wrapped function. */
#define WRAPPER(f, which, n_res)                     \
  int REAL(f)(CASADI_ARGS);                          \
  int WRAP(f)(CASADI_ARGS);                          \
  int WRAP(f)(CASADI_ARGS) {                         \
    int r = REAL(f)(arg, res, iw, w, mem);           \
    return failing(which, res, n_res) ? 1 : r;       \
  }

WRAPPER(controller, CONTROLLER, 4)
WRAPPER(controller_steady, CONTROLLER, 4)
WRAPPER(plant_rk4, PLANT_RK4, 1)
WRAPPER(plant_output, PLANT_OUTPUT, 3)
WRAPPER(sample, SAMPLE, 8)
WRAPPER(sample_steady, SAMPLE, 8)

#define CHECK(cond, what)                                  \
  do {                                                     \
    if (!(cond)) {                                         \
      fprintf(stderr, "check failed: %s\n", what);         \
      return 1;                                            \
    }                                                      \
  } while (0)

static int all_zero(const casadi_real *v, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (v[i] != 0) return 0;
  }
  return 1;
}

static void reference_at(long k, SC(reference) *ref) { reference((casadi_real)k * SC_CONTROL_PERIOD, ref); }

#define WARM 2000L  /* samples before the failure, so the states are far from zero */
#define RUN 600L

static casadi_real refs[RUN * PU(NREF)], log_a[RUN * PU(NLOG)], log_b[RUN * PU(NLOG)], log_c[RUN * PU(NLOG)];

int main(void) {
  SC(params) params;
  SC(plant_params) pp;
  SC(plant_state) x, x_before;
  SC(state) state, state_before;
  SC(measurement) meas;
  SC(reference) ref;
  casadi_real tau[SC_N], diag[SC_NDIAG], phi[SC_M];
  casadi_real x0[SC_NX], xk0[PU(NXK)], hw0[SC_NHWS], x_a[SC_NX], xk_a[PU(NXK)], hw_a[SC_NHWS];
  casadi_real x_b[SC_NX], xk_b[PU(NXK)], hw_b[SC_NHWS];
  long long done_a, done_b;
  long k;
  int i, status;

  scenario_start(&params, &pp, &x);
  SC(init)(&state);
  for (k = 0; k < WARM; ++k) {
    reference_at(k, &ref);
    CHECK(SC(plant_measure)(&pp, &x, &meas, phi, NULL) == PU(OK), "warm-up measure");
    CHECK(!(SC(step)(&params, &meas, &ref, &state, tau, diag) & SC_FATAL), "warm-up step");
    CHECK(SC(plant_step)(&pp, tau, &x) == PU(OK), "warm-up plant step");
  }
  CHECK(!all_zero(state.x, PU(NXK)), "a nonzero controller state");

  /* P_step: the controller fails. */
  reference_at(WARM, &ref);
  CHECK(SC(plant_measure)(&pp, &x, &meas, phi, NULL) == PU(OK), "measure");
  state_before = state;
  for (i = 0; i < SC_N; ++i) tau[i] = 7;
  for (i = 0; i < SC_NDIAG; ++i) diag[i] = 7;
  fail_in = CONTROLLER; fail_at = 0;
  status = SC(step)(&params, &meas, &ref, &state, tau, diag);
  CHECK(status == PU(EVAL_FAILED), "step returns exactly EVAL_FAILED");
  CHECK(status & SC_FATAL, "EVAL_FAILED is fatal");
  CHECK(all_zero(tau, SC_N), "tau = 0 after EVAL_FAILED");
  CHECK(memcmp(&state, &state_before, sizeof state) == 0, "controller state untouched after EVAL_FAILED");
  CHECK(diag[0] == 7, "diag untouched after EVAL_FAILED");
  /* Not sticky: the next call is the one the failed call would have been. */
  status = SC(step)(&params, &meas, &ref, &state, tau, diag);
  CHECK(!(status & SC_FATAL) && !all_zero(tau, SC_N), "step recovers after EVAL_FAILED");

  /* P_plant_step: RK4 fails. */
  x_before = x;
  fail_in = PLANT_RK4; fail_at = 0;
  CHECK(SC(plant_step)(&pp, tau, &x) == PU(EVAL_FAILED), "plant_step returns EVAL_FAILED");
  CHECK(memcmp(&x, &x_before, sizeof x) == 0, "plant state untouched after EVAL_FAILED");

  /* P_plant_measure: the plant output fails. */
  fail_in = PLANT_OUTPUT; fail_at = 0;
  CHECK(SC(plant_measure)(&pp, &x, &meas, phi, NULL) == PU(EVAL_FAILED), "plant_measure returns EVAL_FAILED");

  /* P_simulate: a failure at sample 400 of the controller stops the run there,
   * with that row's tau zero and the states of a clean 400-sample run. */
  memcpy(x0, SC_X0, sizeof x0);
  memset(hw0, 0, sizeof hw0);
  SC(init)(&state);
  memcpy(xk0, state.x, sizeof xk0);
  for (k = 0; k < RUN; ++k) {
    reference_at(k, &ref);
    memcpy(refs + k * PU(NREF), &ref, sizeof ref);
  }
  status = SC(simulate)(400, SC_SUBSTEPS, 0, SC_SENSOR_SEED, 0, x0, xk0, hw0, refs, SC_P_PLANT, SC_P_MODEL,
                        SC_P_CTRL, SC_P_SIM, SC_P_HW, log_b, x_b, xk_b, hw_b, &done_b, NULL);
  CHECK(!(status & SC_FATAL) && done_b == 400, "a clean 400-sample run");
  fail_in = CONTROLLER; fail_at = 400;
  status = SC(simulate)(RUN, SC_SUBSTEPS, 0, SC_SENSOR_SEED, 0, x0, xk0, hw0, refs, SC_P_PLANT, SC_P_MODEL,
                        SC_P_CTRL, SC_P_SIM, SC_P_HW, log_a, x_a, xk_a, hw_a, &done_a, NULL);
  CHECK(status & PU(EVAL_FAILED), "simulate reports EVAL_FAILED");
  CHECK(done_a == 401, "simulate stops at the failing sample, its row logged");
  CHECK(all_zero(log_a + 400 * PU(NLOG) + LOG_TAU, SC_N), "the failing row's tau is zero");
  CHECK(memcmp(log_a, log_b, sizeof(casadi_real) * 400 * PU(NLOG)) == 0, "rows before the failure unchanged");
  CHECK(memcmp(xk_a, xk_b, sizeof xk_a) == 0, "controller state of the last good sample");

  /* ... and a failure of RK4 at sample 300 stops it too. */
  fail_in = PLANT_RK4; fail_at = 300L * SC_SUBSTEPS;
  status = SC(simulate)(RUN, SC_SUBSTEPS, 0, SC_SENSOR_SEED, 0, x0, xk0, hw0, refs, SC_P_PLANT, SC_P_MODEL,
                        SC_P_CTRL, SC_P_SIM, SC_P_HW, log_a, x_a, xk_a, hw_a, &done_a, NULL);
  CHECK(status & PU(EVAL_FAILED), "simulate reports a failed plant step");
  CHECK(done_a == 301, "simulate stops at the sample whose plant step failed");
  for (i = 0; i < SC_NX; ++i) CHECK(isfinite(x_a[i]), "the plant state of the last good step");
  /* The fused loop: a failed fused sample at 400 is run the long way, with the bits of a clean run. */
  status = SC(simulate)(RUN, SC_SUBSTEPS, 0, SC_SENSOR_SEED, 1, x0, xk0, hw0, refs, SC_P_PLANT, SC_P_MODEL,
                        SC_P_CTRL, SC_P_SIM, SC_P_HW, log_b, x_b, xk_b, hw_b, &done_b, NULL);
  CHECK(!(status & SC_FATAL) && done_b == RUN, "a clean fused run");
  fail_in = SAMPLE; fail_at = 400;
  status = SC(simulate)(RUN, SC_SUBSTEPS, 0, SC_SENSOR_SEED, 1, x0, xk0, hw0, refs, SC_P_PLANT, SC_P_MODEL,
                        SC_P_CTRL, SC_P_SIM, SC_P_HW, log_c, x_a, xk_a, hw_a, &done_a, NULL);
  CHECK(fail_in == NONE, "the fused sample failed once");
  CHECK(!(status & SC_FATAL) && done_a == RUN, "a failed fused sample does not stop the run");
  CHECK(memcmp(log_c, log_b, sizeof(casadi_real) * RUN * PU(NLOG)) == 0 && memcmp(x_a, x_b, sizeof x_a) == 0 &&
        memcmp(xk_a, xk_b, sizeof xk_a) == 0 && memcmp(hw_a, hw_b, sizeof hw_a) == 0,
        "the sample run the long way gives the fused run's bits");
  printf("EVAL_FAILED: step, plant_step, plant_measure and simulate all stop cleanly\n");
  return 0;
}
