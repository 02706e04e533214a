#include <string.h>

#include "${P}_api.h"

#define SZ_ARG ${SZ_ARG}
#define SZ_RES ${SZ_RES}
#define SZ_IW ${SZ_IW}

/* The build stamps a digest of the C sources it compiled (see the Makefile), so
 * the runtime can refuse a library built from sources other than generated/. */
#ifndef FJR_SOURCE_DIGEST
#define FJR_SOURCE_DIGEST "unstamped"
#endif

const char *${P}_model_hash(void) { return ${PU}_MODEL_HASH; }

const char *${P}_source_digest(void) { return FJR_SOURCE_DIGEST; }

static int all_finite(const casadi_real *v, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(v[i])) return 0;
  }
  return 1;
}

static void pack_measurement(const ${P}_measurement *m, casadi_real *v) {
  memcpy(v, m->q, sizeof m->q);
  memcpy(v + ${PU}_N, m->dq, sizeof m->dq);
  memcpy(v + 2 * ${PU}_N, m->theta, sizeof m->theta);
  memcpy(v + 3 * ${PU}_N, m->dtheta, sizeof m->dtheta);
  memcpy(v + 4 * ${PU}_N, m->lambda, sizeof m->lambda);
}

static void pack_reference(const ${P}_reference *r, casadi_real *v) {
  memcpy(v, r->qd, sizeof(casadi_real) * ${PU}_NA);
  memcpy(v + ${PU}_NA, r->dqd, sizeof(casadi_real) * ${PU}_NA);
  memcpy(v + 2 * ${PU}_NA, r->ddqd, sizeof(casadi_real) * ${PU}_NA);
  memcpy(v + 3 * ${PU}_NA, r->lambda_d, sizeof r->lambda_d);
}

static void pack_state(const ${P}_plant_state *x, casadi_real *v) {
  memcpy(v, x->q, sizeof x->q);
  memcpy(v + ${PU}_N, x->dq, sizeof x->dq);
  memcpy(v + 2 * ${PU}_N, x->theta, sizeof x->theta);
  memcpy(v + 3 * ${PU}_N, x->dtheta, sizeof x->dtheta);
}

static void unpack_state(const casadi_real *v, ${P}_plant_state *x) {
  memcpy(x->q, v, sizeof x->q);
  memcpy(x->dq, v + ${PU}_N, sizeof x->dq);
  memcpy(x->theta, v + 2 * ${PU}_N, sizeof x->theta);
  memcpy(x->dtheta, v + 3 * ${PU}_N, sizeof x->dtheta);
}

void ${P}_init(${P}_state *state) {
  memset(state, 0, sizeof *state);
}

int ${P}_step(const ${P}_params *params, const ${P}_measurement *meas,
              const ${P}_reference *ref, ${P}_state *state, casadi_real *tau,
              casadi_real *diag) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[${PU}_SZ_W > 0 ? ${PU}_SZ_W : 1];
  casadi_real m[${PU}_NMEAS], r[${PU}_NREF], xc_next[${PU}_NXC > 0 ? ${PU}_NXC : 1];
  casadi_real d[${PU}_NDIAG], flags = 0;
  int status;

  pack_measurement(meas, m);
  pack_reference(ref, r);
  if (!all_finite(m, ${PU}_NMEAS) || !all_finite(r, ${PU}_NREF) ||
      !all_finite(state->xc, ${PU}_NXC)) {
    memset(tau, 0, sizeof(casadi_real) * ${PU}_N);
    return ${PU}_NONFINITE_INPUT;
  }
  arg[0] = m; arg[1] = r; arg[2] = state->xc; arg[3] = params->p_model; arg[4] = params->p_ctrl;
  res[0] = tau; res[1] = xc_next; res[2] = d; res[3] = &flags;
  if (${P}_controller(arg, res, iw, w, 0)) {
    memset(tau, 0, sizeof(casadi_real) * ${PU}_N);
    return ${PU}_EVAL_FAILED;
  }
  status = (int)flags;
  if (!all_finite(tau, ${PU}_N) || !all_finite(xc_next, ${PU}_NXC) || !all_finite(d, ${PU}_NDIAG)) {
    status |= ${PU}_NONFINITE_OUTPUT;
  }
  if (status & ${PU}_FATAL) {
    memset(tau, 0, sizeof(casadi_real) * ${PU}_N);
    return status;
  }
  memcpy(state->xc, xc_next, sizeof(casadi_real) * ${PU}_NXC);
  if (diag) memcpy(diag, d, sizeof d);
  return status;
}

int ${P}_plant_measure(const ${P}_plant_params *pp, const ${P}_plant_state *x,
                       ${P}_measurement *meas, casadi_real *phi, casadi_real *guard) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[${PU}_SZ_W > 0 ? ${PU}_SZ_W : 1];
  casadi_real v[${PU}_NX], unused_guard[2];

  pack_state(x, v);
  memcpy(meas->q, x->q, sizeof x->q);
  memcpy(meas->dq, x->dq, sizeof x->dq);
  memcpy(meas->theta, x->theta, sizeof x->theta);
  memcpy(meas->dtheta, x->dtheta, sizeof x->dtheta);
  arg[0] = v; arg[1] = pp->p_plant; arg[2] = pp->p_sim;
  res[0] = meas->lambda; res[1] = phi; res[2] = guard ? guard : unused_guard;
  return ${P}_plant_output(arg, res, iw, w, 0) ? ${PU}_EVAL_FAILED : ${PU}_OK;
}

int ${P}_plant_step(const ${P}_plant_params *pp, const casadi_real *tau, ${P}_plant_state *x) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[${PU}_SZ_W > 0 ? ${PU}_SZ_W : 1];
  casadi_real v[${PU}_NX], v_next[${PU}_NX];

  pack_state(x, v);
  arg[0] = v; arg[1] = tau; arg[2] = pp->p_plant; arg[3] = pp->p_sim;
  res[0] = v_next;
  if (${P}_plant_rk4(arg, res, iw, w, 0)) return ${PU}_EVAL_FAILED;
  unpack_state(v_next, x);
  return all_finite(v_next, ${PU}_NX) ? ${PU}_OK : ${PU}_NONFINITE_STATE;
}

int ${P}_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done, int *status_log) {
  ${P}_params params;
  ${P}_plant_params pp;
  ${P}_plant_state x;
  ${P}_state state;
  ${P}_measurement meas;
  ${P}_reference r;
  casadi_real tau[${PU}_N], diag[${PU}_NDIAG], phi[${PU}_M], guard[2];
  const casadi_real *limits = p_ctrl + ${PU}_GUARD_OFFSET;
  long long k, j;
  int status = ${PU}_OK, worst = ${PU}_OK;

  memcpy(params.p_model, p_model, sizeof params.p_model);
  memcpy(params.p_ctrl, p_ctrl, sizeof params.p_ctrl);
  memcpy(pp.p_plant, p_plant, sizeof pp.p_plant);
  memcpy(pp.p_sim, p_sim, sizeof pp.p_sim);
  unpack_state(x0, &x);
  memcpy(state.xc, xc0, sizeof(casadi_real) * ${PU}_NXC);
  *n_done = 0;
  for (k = 0; k < n_steps; ++k) {
    casadi_real *row = log + k * ${PU}_NLOG;
    const casadi_real *rk = ref + k * ${PU}_NREF;

    status = ${P}_plant_measure(&pp, &x, &meas, phi, guard);
    if (status) break;
    memcpy(r.qd, rk, sizeof(casadi_real) * ${PU}_NA);
    memcpy(r.dqd, rk + ${PU}_NA, sizeof(casadi_real) * ${PU}_NA);
    memcpy(r.ddqd, rk + 2 * ${PU}_NA, sizeof(casadi_real) * ${PU}_NA);
    memcpy(r.lambda_d, rk + 3 * ${PU}_NA, sizeof r.lambda_d);
    memset(diag, 0, sizeof diag);
    status = ${P}_step(&params, &meas, &r, &state, tau, diag);
    /* The same thresholds as the controller's guards, on the true plant. */
    if (guard[0] < limits[0]) status |= ${PU}_PLANT_J_SIGMA_SINGULAR;
    if (guard[1] < limits[1]) status |= ${PU}_PLANT_D_SINGULAR;
    pack_measurement(&meas, row);
    memcpy(row + ${PU}_NMEAS, tau, sizeof tau);
    memcpy(row + ${PU}_NMEAS + ${PU}_N, diag, sizeof diag);
    memcpy(row + ${PU}_NMEAS + ${PU}_N + ${PU}_NDIAG, phi, sizeof phi);
    if (status_log) status_log[k] = status;
    *n_done = k + 1;
    worst |= status;
    if (status & ${PU}_FATAL) break;
    for (j = 0; j < substeps; ++j) {
      status = ${P}_plant_step(&pp, tau, &x);
      if (status) break;
    }
    if (status) break;
  }
  pack_state(&x, x_out);
  memcpy(xc_out, state.xc, sizeof(casadi_real) * ${PU}_NXC);
  return worst | status;
}
