/* Memory-safety harness for the generated C: 1e5 closed-loop samples through the
 * API and the raw CasADi controller, with canary words after every caller-owned
 * buffer. Run under valgrind memcheck and under ASan/UBSan by tests/test_harness.py. */
#include <stdio.h>
#include <string.h>

#include "paper_fig4_scenario.h"
#include "reference.h"

#define SAMPLES 100000L
#define NCANARY 4
static const unsigned char CANARY_BYTE = 0xA5;

/* A buffer followed by canary bytes; offsetof keeps the check independent of padding. */
#define GUARDED(type, name) struct { type v; unsigned char canary[NCANARY * sizeof(casadi_real)]; } name
#define GUARDED_ARRAY(type, n, name) struct { type v[n]; unsigned char canary[NCANARY * sizeof(casadi_real)]; } name
#define ARM(g) memset((g).canary, CANARY_BYTE, sizeof (g).canary)

static int intact(const unsigned char *c, size_t n) {
  size_t i;
  for (i = 0; i < n; ++i) {
    if (c[i] != CANARY_BYTE) return 0;
  }
  return 1;
}
#define INTACT(g) intact((g).canary, sizeof (g).canary)

int main(void) {
  GUARDED(SC(params), params);
  GUARDED(SC(plant_params), pp);
  GUARDED(SC(plant_state), x);
  GUARDED(SC(state), state);
  GUARDED(SC(measurement), meas);
  GUARDED(SC(reference), ref);
  GUARDED_ARRAY(casadi_real, SC_N, tau);
  GUARDED_ARRAY(casadi_real, SC_NDIAG, diag);
  GUARDED_ARRAY(casadi_real, SC_M, phi);
  /* The raw CasADi controller with caller-sized work arrays. */
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  GUARDED_ARRAY(casadi_real, SC_SZ_W + 1, w);
  GUARDED_ARRAY(casadi_int, 8, iw);
  GUARDED_ARRAY(casadi_real, SC_N, tau_raw);
  GUARDED_ARRAY(casadi_real, 64, scratch);
  const casadi_real *arg[16];
  casadi_real *res[16];
  casadi_real mvec[64], rvec[64], flags;
  long k;
  int j, status;

  SC(controller_work)(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_w > SC_SZ_W + 1 || sz_iw > 8 || sz_arg > 16 || sz_res > 16) {
    fprintf(stderr, "work sizes exceed the harness buffers\n");
    return 3;
  }
  ARM(params); ARM(pp); ARM(x); ARM(state); ARM(meas); ARM(ref); ARM(tau); ARM(diag); ARM(phi);
  ARM(w); ARM(iw); ARM(tau_raw); ARM(scratch);
  scenario_start(&params.v, &pp.v, &x.v);
  SC(init)(&state.v);

  for (k = 0; k < SAMPLES; ++k) {
    casadi_real t = (casadi_real)k * SC_CONTROL_PERIOD;
    ref.v.qd[0] = SC_QD_OFFSET[0] + SC_QD_AMPLITUDE[0] * FJR_MATH(sin)(t);
    ref.v.dqd[0] = SC_QD_AMPLITUDE[0] * FJR_MATH(cos)(t);
    ref.v.ddqd[0] = -SC_QD_AMPLITUDE[0] * FJR_MATH(sin)(t);
    ref.v.lambda_d[0] = SC_LD_VALUE[0];
    if (SC(plant_measure)(&pp.v, &x.v, &meas.v, phi.v, NULL)) return 4;
    status = SC(step)(&params.v, &meas.v, &ref.v, &state.v, tau.v, diag.v);
    if (status & SC_FATAL) {
      fprintf(stderr, "fatal status %d at sample %ld\n", status, k);
      return 5;
    }
    /* The same sample through the raw function, on caller-owned work arrays. */
    memcpy(mvec, &meas.v, sizeof meas.v);
    memcpy(rvec, &ref.v, sizeof ref.v);
    arg[0] = mvec; arg[1] = rvec; arg[2] = state.v.x; arg[3] = params.v.p_model; arg[4] = params.v.p_ctrl;
    res[0] = tau_raw.v; res[1] = scratch.v; res[2] = scratch.v + 32; res[3] = &flags;
    if (SC(controller)(arg, res, iw.v, w.v, 0)) return 6;
    for (j = 0; j < SC_SUBSTEPS; ++j) {
      if (SC(plant_step)(&pp.v, tau.v, &x.v)) return 7;
    }
    if (!(INTACT(params) && INTACT(pp) && INTACT(x) && INTACT(state) && INTACT(meas) && INTACT(ref) &&
          INTACT(tau) && INTACT(diag) && INTACT(phi) && INTACT(w) && INTACT(iw) && INTACT(tau_raw) &&
          INTACT(scratch))) {
      fprintf(stderr, "canary overwritten at sample %ld\n", k);
      return 8;
    }
  }
  printf("%ld samples, canaries intact, q1=%.6f\n", SAMPLES, (double)x.v.q[0]);
  return 0;
}
