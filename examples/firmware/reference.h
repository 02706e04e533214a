/* The scenario's start and its references at time t: q^d, q'^d, q''^d of the
 * sinusoids and the piecewise-linear lambda^d, from the header export-scenario
 * writes. Shared by the C-only examples (examples/firmware/main.c,
 * examples/realtime/loop.c), the benchmark and the C test harnesses. */
#ifndef SCENARIO_REFERENCE_H
#define SCENARIO_REFERENCE_H

#include <string.h>

/* Both functions are inline, so that a file that calls only one compiles
 * without an unused-function warning. */

/* The controller's and the plant's parameters, and the plant's start state. */
static inline void scenario_start(SC(params) *params, SC(plant_params) *pp, SC(plant_state) *x) {
  memcpy(params->p_model, SC_P_MODEL, sizeof params->p_model);
  memcpy(params->p_ctrl, SC_P_CTRL, sizeof params->p_ctrl);
  memcpy(pp->p_plant, SC_P_PLANT, sizeof pp->p_plant);
  memcpy(pp->p_sim, SC_P_SIM, sizeof pp->p_sim);
  memcpy(x->q, SC_X0, sizeof x->q);
  memcpy(x->dq, SC_X0 + SC_N, sizeof x->dq);
  memcpy(x->theta, SC_X0 + 2 * SC_N, sizeof x->theta);
  memcpy(x->dtheta, SC_X0 + 3 * SC_N, sizeof x->dtheta);
}

static inline void reference(casadi_real t, SC(reference) *r) {
  int i, k;
  for (i = 0; i < SC_NA; ++i) {
    casadi_real arg = SC_QD_OMEGA[i] * t + SC_QD_PHASE[i];
    casadi_real a = SC_QD_AMPLITUDE[i];
    r->qd[i] = SC_QD_OFFSET[i] + a * FJR_MATH(sin)(arg);
    r->dqd[i] = a * SC_QD_OMEGA[i] * FJR_MATH(cos)(arg);
    r->ddqd[i] = -a * SC_QD_OMEGA[i] * SC_QD_OMEGA[i] * FJR_MATH(sin)(arg);
  }
  for (i = 0; i < SC_M; ++i) {
    const casadi_real *kt = SC_LD_T + i * SC_KNOTS, *kv = SC_LD_VALUE + i * SC_KNOTS;
    int n = SC_LD_COUNT[i];
    if (t <= kt[0]) {
      r->lambda_d[i] = kv[0];
    } else if (t >= kt[n - 1]) {
      r->lambda_d[i] = kv[n - 1];
    } else {
      for (k = 1; t > kt[k]; ++k) {
      }
      r->lambda_d[i] = kv[k - 1] + (kv[k] - kv[k - 1]) * (t - kt[k - 1]) / (kt[k] - kt[k - 1]);
    }
  }
}

#endif
