/* The controller against a wall clock in C only, on the same generated API as
 * `python -m runtime realtime`: P_robot_read, P_step and P_robot_write once per
 * period, each cycle sleeping to an absolute deadline (clock_nanosleep,
 * TIMER_ABSTIME, CLOCK_MONOTONIC), with the same overrun policy (hold the last
 * on-time torque; zero torque and stop after 20 consecutive misses) and the
 * same statistics, printed as JSON in the keys of the Python loop's
 * realtime.json, so `realtime --compare` can draw both.
 *
 * Linux only. Build and run: `make realtime-c`, or
 *   build/realtime/loop RATE_HZ DURATION_S [SPIN_US [MAX_MISSES]] > realtime_c.json
 * The scenario header is examples/firmware's (`python -m runtime export-scenario`). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/prctl.h>

#include "paper_fig4_scenario.h"
#include "reference.h"

#define HISTOGRAM_US 200
#define MAX_CYCLES 1000000LL

static double latency[MAX_CYCLES], compute[MAX_CYCLES];
static unsigned char missed[MAX_CYCLES];

static long long now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void sleep_until(long long t) {
  struct timespec ts;
  ts.tv_sec = (time_t)(t / 1000000000LL);
  ts.tv_nsec = (long)(t % 1000000000LL);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) != 0) {
  }
}

static int by_value(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* min, mean, p50, p99, p99.9, max of v[0..n), as a JSON object (v is sorted in place). */
static void spread(const char *name, double *v, long long n) {
  double sum = 0.0;
  long long i;
  for (i = 0; i < n; ++i) sum += v[i];
  qsort(v, (size_t)n, sizeof *v, by_value);
  printf("  \"%s\": {\"min\": %.6g, \"mean\": %.6g, \"p50\": %.6g, \"p99\": %.6g, \"p99.9\": %.6g, \"max\": %.6g},\n",
         name, v[0], sum / (double)n, v[(long long)(0.5 * (double)(n - 1))], v[(long long)(0.99 * (double)(n - 1))],
         v[(long long)(0.999 * (double)(n - 1))], v[n - 1]);
}

int main(int argc, char **argv) {
  SC(params) params;
  SC(state) state;
  SC(measurement) m;
  SC(reference) r;
  casadi_real x[SC_NX], hw[SC_NHWS], truth[SC_NMEAS], meas[SC_NMEAS], phi[SC_M];
  casadi_real tau[SC_N], last[SC_N], zero[SC_N], applied[SC_N], diag[SC_NDIAG];
  double rate, duration;
  long long period, spin, start, k, n, done_cycles = 0, i, histogram[HISTOGRAM_US] = {0}, overflow = 0;
  long long misses = 0, consecutive = 0, longest = 0, first_missed[20], max_misses;
  int first, status, n_first = 0;
  const char *outcome = "ok";

  if (argc < 3) {
    fprintf(stderr, "usage: %s RATE_HZ DURATION_S [SPIN_US [MAX_MISSES]] > realtime_c.json\n", argv[0]);
    return 2;
  }
  rate = atof(argv[1]);
  duration = atof(argv[2]);
  n = (long long)(rate * duration + 0.5);
  if (!(rate > 0) || n < 1 || n > MAX_CYCLES) {
    fprintf(stderr, "error: RATE_HZ x DURATION_S must be 1..%lld cycles, got %s x %s\n", MAX_CYCLES, argv[1], argv[2]);
    return 2;
  }
  period = (long long)(1e9 / rate + 0.5);
  spin = argc > 3 ? (long long)(atof(argv[3]) * 1e3) : 0;
  max_misses = argc > 4 ? atoll(argv[4]) : 20;  /* consecutive, as libfranka's default */
  prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);  /* timers may otherwise fire up to 50 us late */

  memcpy(params.p_model, SC_P_MODEL, sizeof params.p_model);
  memcpy(params.p_ctrl, SC_P_CTRL, sizeof params.p_ctrl);
  memcpy(x, SC_X0, sizeof x);
  memset(hw, 0, sizeof hw);
  memset(zero, 0, sizeof zero);
  memset(last, 0, sizeof last);
  SC(init)(&state);

  start = now_ns() + period;
  for (k = 0; k < n; ++k) {
    long long deadline = start + k * period, woke, done;
    int plant;
    sleep_until(deadline - spin);
    while (now_ns() < deadline) {
    }
    woke = now_ns();
    plant = SC(robot_read)(k, SC_SENSOR_SEED, x, hw, SC_P_PLANT, SC_P_SIM, SC_P_HW, SC_P_CTRL, truth, meas, phi,
                           &first);
    memcpy(m.q, meas, sizeof m.q);
    memcpy(m.dq, meas + SC_N, sizeof m.dq);
    memcpy(m.theta, meas + 2 * SC_N, sizeof m.theta);
    memcpy(m.dtheta, meas + 3 * SC_N, sizeof m.dtheta);
    memcpy(m.lambda, meas + 4 * SC_N, sizeof m.lambda);
    reference((casadi_real)k * SC_CONTROL_PERIOD, &r);
    status = SC(step)(&params, &m, &r, &state, tau, diag) | plant;
    done = now_ns();
    latency[k] = (double)(woke - deadline) * 1e-3;
    compute[k] = (double)(done - woke) * 1e-3;
    done_cycles = k + 1;
    if (status & SC_FATAL) {
      outcome = "fault";
      SC(robot_write)(SC_SUBSTEPS, first, zero, x, hw, SC_P_PLANT, SC_P_SIM, SC_P_HW, applied);
      break;
    }
    if (done > deadline + period) {
      missed[k] = 1;
      ++misses;
      if (n_first < 20) first_missed[n_first++] = k;
      if (++consecutive > longest) longest = consecutive;
      if (consecutive >= max_misses) {
        outcome = "deadline";
        SC(robot_write)(SC_SUBSTEPS, first, zero, x, hw, SC_P_PLANT, SC_P_SIM, SC_P_HW, applied);
        break;
      }
    } else {
      consecutive = 0;
      memcpy(last, tau, sizeof last);
    }
    SC(robot_write)(SC_SUBSTEPS, first, last, x, hw, SC_P_PLANT, SC_P_SIM, SC_P_HW, applied);
  }

  for (i = 0; i < done_cycles; ++i) {
    long long b = (long long)latency[i];
    if (b < HISTOGRAM_US) ++histogram[b < 0 ? 0 : b]; else ++overflow;
  }
  printf("{\n  \"loop\": \"C\",\n  \"rate_hz\": %.6g,\n  \"cycles\": %lld,\n  \"status\": \"%s\",\n  \"detail\": \"\",\n", rate, done_cycles,
         outcome);
  spread("wakeup_latency_us", latency, done_cycles);
  spread("compute_us", compute, done_cycles);
  printf("  \"latency_histogram_us\": {\"bin_width\": 1.0, \"overflow\": %lld, \"counts\": [", overflow);
  for (i = 0; i < HISTOGRAM_US; ++i) printf("%s%lld", i ? ", " : "", histogram[i]);
  printf("]},\n  \"missed_deadlines\": %lld,\n  \"missed_fraction\": %.6g,\n  \"first_missed_cycles\": [", misses,
         (double)misses / (double)done_cycles);
  for (i = 0; i < n_first; ++i) printf("%s%lld", i ? ", " : "", first_missed[i]);
  printf("],\n  \"longest_consecutive_misses\": %lld,\n  \"notes\": []\n}\n", longest);
  return strcmp(outcome, "ok") == 0 ? 0 : 1;
}
