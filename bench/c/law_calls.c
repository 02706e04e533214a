/* Calls the generated P_step CALLS times on a scenario's start, for bench/cycles.py.
 *
 *   law_calls CALLS [steady]
 *
 * Run under qemu-arm with every instruction logged: runs of 0 and 1 calls differ by exactly
 * what the first law (the full one) executes, libm included. With `steady`, start_time (at
 * offset START_TIME_AT of p_ctrl) is 0, so that the second call already runs the steady law,
 * whose operations do not depend on start_time: runs of 1 and 2 calls differ by one steady
 * law. Built with SCENARIO naming the header `python -m runtime export-scenario` wrote, and
 * -DFJR_FLOAT for the float build. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include SCENARIO
#include "reference.h"

/* newlib's libm, linked in to count what the firmware's libm executes, sets errno through
 * this function; glibc, which runs the process, keeps errno elsewhere. */
int *__errno(void);
int *__errno(void) { return &errno; }

int main(int argc, char **argv) {
  SC(params) params;
  SC(plant_params) pp;
  SC(plant_state) x;
  SC(state) state;
  SC(measurement) meas;
  SC(reference) ref;
  casadi_real tau[SC_N], diag[SC_NDIAG], phi[SC_M];
  long k, calls = argc > 1 ? atol(argv[1]) : 1;
  int status = 0;

  scenario_start(&params, &pp, &x);
  if (argc > 2 && strcmp(argv[2], "steady") == 0) params.p_ctrl[START_TIME_AT] = FJR_R(0.0);
  SC(init)(&state);
  memset(diag, 0, sizeof diag);
  memset(tau, 0, sizeof tau);
  reference(FJR_R(0.0), &ref);
  if (SC(plant_measure)(&pp, &x, &meas, phi, NULL)) return 1;
  for (k = 0; k < calls; ++k) status |= SC(step)(&params, &meas, &ref, &state, tau, diag);
  /* The status only: printing a value that differs between runs would run different code. */
  printf("%d\n", status);
  return status & SC_FATAL ? 1 : 0;
}
