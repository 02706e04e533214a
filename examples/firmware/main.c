/* The paper scenario in C only: the generated controller and plant in a
 * fixed-step loop, printing the columns of `runtime simulate`'s trajectory.csv.
 *
 * Build: `make firmware` (host, double and float) or `make firmware-arm`.
 * Needs only generated/, libm and a scenario header written by
 * `python -m runtime export-scenario` (SCENARIO, default "scenario.h"). */
#include <stdio.h>
#include <string.h>

#ifndef SCENARIO
#define SCENARIO "paper_fig4_scenario.h"
#endif
#include SCENARIO
#include "reference.h"

#ifdef FJR_FLOAT
#define FMT "%.9g"
#else
#define FMT "%.17g"
#endif

static void put(const casadi_real *v, int n) {
  int i;
  for (i = 0; i < n; ++i) printf("," FMT, (double)v[i]);
}

int main(void) {
  SC(params) params;
  SC(plant_params) pp;
  SC(plant_state) x;
  SC(state) state;
  SC(measurement) meas;
  SC(reference) ref;
  casadi_real tau[SC_N], diag[SC_NDIAG], phi[SC_M];
  long long k;
  int j, status = 0;

  if (strcmp(SC(model_hash)(), SC_MODEL_HASH_EXPECTED) != 0) {
    fprintf(stderr, "scenario was exported for another model: re-run export-scenario\n");
    return 2;
  }
  scenario_start(&params, &pp, &x);
  SC(init)(&state);
  memset(diag, 0, sizeof diag);

  puts(SC_CSV_HEADER);
  for (k = 0; k < SC_N_SAMPLES; ++k) {
    casadi_real t = (casadi_real)k * SC_CONTROL_PERIOD;
    reference(t, &ref);
    if (SC(plant_measure)(&pp, &x, &meas, phi, NULL)) return 1;
    status = SC(step)(&params, &meas, &ref, &state, tau, diag);
    printf(FMT, (double)t);
    put(meas.q, SC_N); put(meas.dq, SC_N); put(meas.theta, SC_N); put(meas.dtheta, SC_N);
    put(meas.lambda, SC_M); put(tau, SC_N);
    put(ref.qd, SC_NA); put(ref.dqd, SC_NA); put(ref.ddqd, SC_NA); put(ref.lambda_d, SC_M);
    put(diag + SC_DIAG_RHO, 3); put(phi, SC_M); put(diag + SC_DIAG_THETA_D, SC_N);
    printf(",%d\n", status);
    if (status & SC_FATAL) return 1;
    for (j = 0; j < SC_SUBSTEPS; ++j) {
      if (SC(plant_step)(&pp, tau, &x)) return 1;
    }
  }
  return 0;
}
