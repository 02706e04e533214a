#include <math.h>
#include <string.h>

#include "${P}_loop.h"

#define SZ_ARG ${SZ_ARG}
#define SZ_RES ${SZ_RES}
#define SZ_IW ${SZ_IW}
#define SZ_W ${SZ_W}

const char *${P}_model_hash(void) { return ${PU}_MODEL_HASH; }

static int all_finite(const casadi_real *v, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(v[i])) return 0;
  }
  return 1;
}

int ${P}_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[SZ_W > 0 ? SZ_W : 1];
  casadi_real meas[${PU}_NMEAS], x_next[${PU}_NX], xc[${PU}_NXC > 0 ? ${PU}_NXC : 1];
  casadi_real xc_next[${PU}_NXC > 0 ? ${PU}_NXC : 1];
  casadi_real tau[${PU}_N], diag[${PU}_NDIAG], phi[${PU}_M];
  casadi_real *x = meas; /* the state is the first NX entries of the measurement */
  long long k, j;
  int status = ${PU}_OK;

  memcpy(x, x0, sizeof(casadi_real) * ${PU}_NX);
  memcpy(xc, xc0, sizeof(casadi_real) * ${PU}_NXC);
  *n_done = 0;
  for (k = 0; k < n_steps; ++k) {
    casadi_real *row = log + k * ${PU}_NLOG;

    arg[0] = x; arg[1] = p_plant; arg[2] = p_sim;
    res[0] = meas + ${PU}_NX; res[1] = phi;
    if (${P}_plant_output(arg, res, iw, w, 0)) { status = ${PU}_EVAL_FAILED; break; }

    arg[0] = meas; arg[1] = ref + k * ${PU}_NREF; arg[2] = xc; arg[3] = p_model; arg[4] = p_ctrl;
    res[0] = tau; res[1] = xc_next; res[2] = diag;
    if (${P}_controller(arg, res, iw, w, 0)) { status = ${PU}_EVAL_FAILED; break; }

    memcpy(row, meas, sizeof(casadi_real) * ${PU}_NMEAS);
    memcpy(row + ${PU}_NMEAS, tau, sizeof(casadi_real) * ${PU}_N);
    memcpy(row + ${PU}_NMEAS + ${PU}_N, diag, sizeof(casadi_real) * ${PU}_NDIAG);
    memcpy(row + ${PU}_NMEAS + ${PU}_N + ${PU}_NDIAG, phi, sizeof(casadi_real) * ${PU}_M);
    *n_done = k + 1;
    if (!all_finite(tau, ${PU}_N)) { status = ${PU}_NONFINITE_TAU; break; }
    memcpy(xc, xc_next, sizeof(casadi_real) * ${PU}_NXC);

    for (j = 0; j < substeps; ++j) {
      arg[0] = x; arg[1] = tau; arg[2] = p_plant; arg[3] = p_sim;
      res[0] = x_next;
      if (${P}_plant_step(arg, res, iw, w, 0)) { status = ${PU}_EVAL_FAILED; break; }
      memcpy(x, x_next, sizeof(casadi_real) * ${PU}_NX);
    }
    if (status) break;
    if (!all_finite(x, ${PU}_NX)) { status = ${PU}_NONFINITE_STATE; break; }
  }
  memcpy(x_out, x, sizeof(casadi_real) * ${PU}_NX);
  memcpy(xc_out, xc, sizeof(casadi_real) * ${PU}_NXC);
  return status;
}
