/* Timing harness for the generated C: per-call latency of the control law and
 * the closed-loop step, over many calls, each timed on its own.
 * Prints one JSON object; bench/run.py reads it. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "clock.h"

#include "paper_fig4_scenario.h"
#include "reference.h"

#ifndef CALLS
#define CALLS 1000000L
#endif

static void report(const char *name, double *t, long n, double overhead, int last) {
  long i;
  for (i = 0; i < n; ++i) t[i] -= overhead;
  qsort(t, (size_t)n, sizeof *t, cmp);
  printf("  \"%s\": {\"calls\": %ld, \"min_ns\": %.1f, \"median_ns\": %.1f, \"p99_ns\": %.1f, \"max_ns\": %.1f}%s\n",
         name, n, t[0], t[n / 2], t[(long)(0.99 * (double)n)], t[n - 1], last ? "" : ",");
}

int main(void) {
  SC(params) params;
  SC(plant_params) pp;
  SC(plant_state) x, x0;
  SC(state) state;
  SC(measurement) meas;
  SC(reference) ref;
  casadi_real tau[SC_N], phi[SC_M];
  double *t = malloc(sizeof(double) * CALLS), overhead, t0, sink = 0;
  long k;

  scenario_start(&params, &pp, &x0);

  /* Timer overhead: the median of empty intervals. */
  for (k = 0; k < CALLS; ++k) {
    t0 = now_ns();
    t[k] = now_ns() - t0;
  }
  qsort(t, (size_t)CALLS, sizeof *t, cmp);
  overhead = t[CALLS / 2];

  /* The control law alone (P_step, with its input checks), along the closed loop. */
  x = x0;
  SC(init)(&state);
  for (k = 0; k < CALLS; ++k) {
    casadi_real tt = (casadi_real)(k % 100000) * SC_CONTROL_PERIOD;
    if (k % 100000 == 0) { x = x0; SC(init)(&state); }
    ref.qd[0] = SC_QD_OFFSET[0] + SC_QD_AMPLITUDE[0] * FJR_MATH(sin)(tt);
    ref.dqd[0] = SC_QD_AMPLITUDE[0] * FJR_MATH(cos)(tt);
    ref.ddqd[0] = -SC_QD_AMPLITUDE[0] * FJR_MATH(sin)(tt);
    ref.lambda_d[0] = SC_LD_VALUE[0];
    SC(plant_measure)(&pp, &x, &meas, phi, NULL);
    t0 = now_ns();
    SC(step)(&params, &meas, &ref, &state, tau, NULL);
    t[k] = now_ns() - t0;
    SC(plant_step)(&pp, tau, &x);
    sink += tau[0];
  }
  printf("{\n  \"timer_overhead_ns\": %.1f,\n", overhead);
  report("control_law", t, CALLS, overhead, 0);

  /* One closed-loop sample: measure, step, one RK4 substep. */
  x = x0;
  SC(init)(&state);
  for (k = 0; k < CALLS; ++k) {
    if (k % 100000 == 0) { x = x0; SC(init)(&state); }
    t0 = now_ns();
    SC(plant_measure)(&pp, &x, &meas, phi, NULL);
    SC(step)(&params, &meas, &ref, &state, tau, NULL);
    SC(plant_step)(&pp, tau, &x);
    t[k] = now_ns() - t0;
    sink += x.q[0];
  }
  report("closed_loop_sample", t, CALLS, overhead, 1);
  printf("}\n");
  fprintf(stderr, "checksum %g\n", sink);
  free(t);
  return 0;
}
