/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.
 * Controller API, from codegen/templates/api.c.
 * Generator: codegen (this repository), CasADi 3.7.2
 * Inputs: robot=planar sigma=[3] (1-based) n_xc=2
 * Model hash: 05dc8689b0d21dd0
 * SX operations: controller 839, plant_rk4 2715, plant_output 712, constraint 53, static_theta 397, joint_diagonals 18
 */
#include <string.h>

#include "fjr_planar3_line_s3_c2_api.h"

#define SZ_ARG 5
#define SZ_RES 4
#define SZ_IW 0

/* The build stamps a digest of the C sources it compiled (see the Makefile), so
 * the runtime can refuse a library built from sources other than generated/. */
#ifndef FJR_SOURCE_DIGEST
#define FJR_SOURCE_DIGEST "unstamped"
#endif

const char *fjr_planar3_line_s3_c2_model_hash(void) { return FJR_PLANAR3_LINE_S3_C2_MODEL_HASH; }

const char *fjr_planar3_line_s3_c2_source_digest(void) { return FJR_SOURCE_DIGEST; }

static int all_finite(const casadi_real *v, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(v[i])) return 0;
  }
  return 1;
}

static void pack_measurement(const fjr_planar3_line_s3_c2_measurement *m, casadi_real *v) {
  memcpy(v, m->q, sizeof m->q);
  memcpy(v + FJR_PLANAR3_LINE_S3_C2_N, m->dq, sizeof m->dq);
  memcpy(v + 2 * FJR_PLANAR3_LINE_S3_C2_N, m->theta, sizeof m->theta);
  memcpy(v + 3 * FJR_PLANAR3_LINE_S3_C2_N, m->dtheta, sizeof m->dtheta);
  memcpy(v + 4 * FJR_PLANAR3_LINE_S3_C2_N, m->lambda, sizeof m->lambda);
}

static void pack_reference(const fjr_planar3_line_s3_c2_reference *r, casadi_real *v) {
  memcpy(v, r->qd, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NA);
  memcpy(v + FJR_PLANAR3_LINE_S3_C2_NA, r->dqd, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NA);
  memcpy(v + 2 * FJR_PLANAR3_LINE_S3_C2_NA, r->ddqd, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NA);
  memcpy(v + 3 * FJR_PLANAR3_LINE_S3_C2_NA, r->lambda_d, sizeof r->lambda_d);
}

static void pack_state(const fjr_planar3_line_s3_c2_plant_state *x, casadi_real *v) {
  memcpy(v, x->q, sizeof x->q);
  memcpy(v + FJR_PLANAR3_LINE_S3_C2_N, x->dq, sizeof x->dq);
  memcpy(v + 2 * FJR_PLANAR3_LINE_S3_C2_N, x->theta, sizeof x->theta);
  memcpy(v + 3 * FJR_PLANAR3_LINE_S3_C2_N, x->dtheta, sizeof x->dtheta);
}

static void unpack_state(const casadi_real *v, fjr_planar3_line_s3_c2_plant_state *x) {
  memcpy(x->q, v, sizeof x->q);
  memcpy(x->dq, v + FJR_PLANAR3_LINE_S3_C2_N, sizeof x->dq);
  memcpy(x->theta, v + 2 * FJR_PLANAR3_LINE_S3_C2_N, sizeof x->theta);
  memcpy(x->dtheta, v + 3 * FJR_PLANAR3_LINE_S3_C2_N, sizeof x->dtheta);
}

void fjr_planar3_line_s3_c2_init(fjr_planar3_line_s3_c2_state *state) {
  memset(state, 0, sizeof *state);
}

int fjr_planar3_line_s3_c2_step(const fjr_planar3_line_s3_c2_params *params, const fjr_planar3_line_s3_c2_measurement *meas,
              const fjr_planar3_line_s3_c2_reference *ref, fjr_planar3_line_s3_c2_state *state, casadi_real *tau,
              casadi_real *diag) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[FJR_PLANAR3_LINE_S3_C2_SZ_W > 0 ? FJR_PLANAR3_LINE_S3_C2_SZ_W : 1];
  casadi_real m[FJR_PLANAR3_LINE_S3_C2_NMEAS], r[FJR_PLANAR3_LINE_S3_C2_NREF], xc_next[FJR_PLANAR3_LINE_S3_C2_NXC > 0 ? FJR_PLANAR3_LINE_S3_C2_NXC : 1];
  casadi_real d[FJR_PLANAR3_LINE_S3_C2_NDIAG], flags = 0;
  int status;

  pack_measurement(meas, m);
  pack_reference(ref, r);
  if (!all_finite(m, FJR_PLANAR3_LINE_S3_C2_NMEAS) || !all_finite(r, FJR_PLANAR3_LINE_S3_C2_NREF) ||
      !all_finite(state->xc, FJR_PLANAR3_LINE_S3_C2_NXC)) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_N);
    return FJR_PLANAR3_LINE_S3_C2_NONFINITE_INPUT;
  }
  arg[0] = m; arg[1] = r; arg[2] = state->xc; arg[3] = params->p_model; arg[4] = params->p_ctrl;
  res[0] = tau; res[1] = xc_next; res[2] = d; res[3] = &flags;
  if (fjr_planar3_line_s3_c2_controller(arg, res, iw, w, 0)) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_N);
    return FJR_PLANAR3_LINE_S3_C2_EVAL_FAILED;
  }
  status = (int)flags;
  if (!all_finite(tau, FJR_PLANAR3_LINE_S3_C2_N) || !all_finite(xc_next, FJR_PLANAR3_LINE_S3_C2_NXC) || !all_finite(d, FJR_PLANAR3_LINE_S3_C2_NDIAG)) {
    status |= FJR_PLANAR3_LINE_S3_C2_NONFINITE_OUTPUT;
  }
  if (status & FJR_PLANAR3_LINE_S3_C2_FATAL) {
    memset(tau, 0, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_N);
    return status;
  }
  memcpy(state->xc, xc_next, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NXC);
  if (diag) memcpy(diag, d, sizeof d);
  return status;
}

int fjr_planar3_line_s3_c2_plant_measure(const fjr_planar3_line_s3_c2_plant_params *pp, const fjr_planar3_line_s3_c2_plant_state *x,
                       fjr_planar3_line_s3_c2_measurement *meas, casadi_real *phi, casadi_real *guard) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[FJR_PLANAR3_LINE_S3_C2_SZ_W > 0 ? FJR_PLANAR3_LINE_S3_C2_SZ_W : 1];
  casadi_real v[FJR_PLANAR3_LINE_S3_C2_NX], unused_guard[2];

  pack_state(x, v);
  memcpy(meas->q, x->q, sizeof x->q);
  memcpy(meas->dq, x->dq, sizeof x->dq);
  memcpy(meas->theta, x->theta, sizeof x->theta);
  memcpy(meas->dtheta, x->dtheta, sizeof x->dtheta);
  arg[0] = v; arg[1] = pp->p_plant; arg[2] = pp->p_sim;
  res[0] = meas->lambda; res[1] = phi; res[2] = guard ? guard : unused_guard;
  return fjr_planar3_line_s3_c2_plant_output(arg, res, iw, w, 0) ? FJR_PLANAR3_LINE_S3_C2_EVAL_FAILED : FJR_PLANAR3_LINE_S3_C2_OK;
}

int fjr_planar3_line_s3_c2_plant_step(const fjr_planar3_line_s3_c2_plant_params *pp, const casadi_real *tau, fjr_planar3_line_s3_c2_plant_state *x) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[FJR_PLANAR3_LINE_S3_C2_SZ_W > 0 ? FJR_PLANAR3_LINE_S3_C2_SZ_W : 1];
  casadi_real v[FJR_PLANAR3_LINE_S3_C2_NX], v_next[FJR_PLANAR3_LINE_S3_C2_NX];

  pack_state(x, v);
  arg[0] = v; arg[1] = tau; arg[2] = pp->p_plant; arg[3] = pp->p_sim;
  res[0] = v_next;
  if (fjr_planar3_line_s3_c2_plant_rk4(arg, res, iw, w, 0)) return FJR_PLANAR3_LINE_S3_C2_EVAL_FAILED;
  unpack_state(v_next, x);
  return all_finite(v_next, FJR_PLANAR3_LINE_S3_C2_NX) ? FJR_PLANAR3_LINE_S3_C2_OK : FJR_PLANAR3_LINE_S3_C2_NONFINITE_STATE;
}

int fjr_planar3_line_s3_c2_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done, int *status_log) {
  fjr_planar3_line_s3_c2_params params;
  fjr_planar3_line_s3_c2_plant_params pp;
  fjr_planar3_line_s3_c2_plant_state x;
  fjr_planar3_line_s3_c2_state state;
  fjr_planar3_line_s3_c2_measurement meas;
  fjr_planar3_line_s3_c2_reference r;
  casadi_real tau[FJR_PLANAR3_LINE_S3_C2_N], diag[FJR_PLANAR3_LINE_S3_C2_NDIAG], phi[FJR_PLANAR3_LINE_S3_C2_M], guard[2];
  const casadi_real *limits = p_ctrl + FJR_PLANAR3_LINE_S3_C2_GUARD_OFFSET;
  long long k, j;
  int status = FJR_PLANAR3_LINE_S3_C2_OK, worst = FJR_PLANAR3_LINE_S3_C2_OK;

  memcpy(params.p_model, p_model, sizeof params.p_model);
  memcpy(params.p_ctrl, p_ctrl, sizeof params.p_ctrl);
  memcpy(pp.p_plant, p_plant, sizeof pp.p_plant);
  memcpy(pp.p_sim, p_sim, sizeof pp.p_sim);
  unpack_state(x0, &x);
  memcpy(state.xc, xc0, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NXC);
  *n_done = 0;
  for (k = 0; k < n_steps; ++k) {
    casadi_real *row = log + k * FJR_PLANAR3_LINE_S3_C2_NLOG;
    const casadi_real *rk = ref + k * FJR_PLANAR3_LINE_S3_C2_NREF;

    status = fjr_planar3_line_s3_c2_plant_measure(&pp, &x, &meas, phi, guard);
    if (status) break;
    memcpy(r.qd, rk, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NA);
    memcpy(r.dqd, rk + FJR_PLANAR3_LINE_S3_C2_NA, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NA);
    memcpy(r.ddqd, rk + 2 * FJR_PLANAR3_LINE_S3_C2_NA, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NA);
    memcpy(r.lambda_d, rk + 3 * FJR_PLANAR3_LINE_S3_C2_NA, sizeof r.lambda_d);
    memset(diag, 0, sizeof diag);
    status = fjr_planar3_line_s3_c2_step(&params, &meas, &r, &state, tau, diag);
    /* The same thresholds as the controller's guards, on the true plant. */
    if (guard[0] < limits[0]) status |= FJR_PLANAR3_LINE_S3_C2_PLANT_J_SIGMA_SINGULAR;
    if (guard[1] < limits[1]) status |= FJR_PLANAR3_LINE_S3_C2_PLANT_D_SINGULAR;
    pack_measurement(&meas, row);
    memcpy(row + FJR_PLANAR3_LINE_S3_C2_NMEAS, tau, sizeof tau);
    memcpy(row + FJR_PLANAR3_LINE_S3_C2_NMEAS + FJR_PLANAR3_LINE_S3_C2_N, diag, sizeof diag);
    memcpy(row + FJR_PLANAR3_LINE_S3_C2_NMEAS + FJR_PLANAR3_LINE_S3_C2_N + FJR_PLANAR3_LINE_S3_C2_NDIAG, phi, sizeof phi);
    if (status_log) status_log[k] = status;
    *n_done = k + 1;
    worst |= status;
    if (status & FJR_PLANAR3_LINE_S3_C2_FATAL) break;
    for (j = 0; j < substeps; ++j) {
      status = fjr_planar3_line_s3_c2_plant_step(&pp, tau, &x);
      if (status) break;
    }
    if (status) break;
  }
  pack_state(&x, x_out);
  memcpy(xc_out, state.xc, sizeof(casadi_real) * FJR_PLANAR3_LINE_S3_C2_NXC);
  return worst | status;
}
