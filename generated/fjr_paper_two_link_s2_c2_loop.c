/* GENERATED FILE - DO NOT EDIT. Regenerate with `make generate`.
 * Closed-loop driver, from codegen/templates/loop.c.
 * Generator: codegen (this repository), CasADi 3.7.2
 * Inputs: robot=paper_two_link sigma=[2] (1-based) n_xc=2
 * Model hash: 517aaf1a334e18c0
 * SX operations: controller 237, plant_step 554, plant_output 122, constraint 20, static_theta 59, joint_diagonals 12
 */
#include <math.h>
#include <string.h>

#include "fjr_paper_two_link_s2_c2_loop.h"

#define SZ_ARG 5
#define SZ_RES 3
#define SZ_IW 0
#define SZ_W 63

const char *fjr_paper_two_link_s2_c2_model_hash(void) { return FJR_PAPER_TWO_LINK_S2_C2_MODEL_HASH; }

static int all_finite(const casadi_real *v, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    if (!isfinite(v[i])) return 0;
  }
  return 1;
}

int fjr_paper_two_link_s2_c2_simulate(long long n_steps, long long substeps,
                  const casadi_real *x0, const casadi_real *xc0, const casadi_real *ref,
                  const casadi_real *p_plant, const casadi_real *p_model,
                  const casadi_real *p_ctrl, const casadi_real *p_sim,
                  casadi_real *log, casadi_real *x_out, casadi_real *xc_out,
                  long long *n_done) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_int iw[SZ_IW > 0 ? SZ_IW : 1];
  casadi_real w[SZ_W > 0 ? SZ_W : 1];
  casadi_real meas[FJR_PAPER_TWO_LINK_S2_C2_NMEAS], x_next[FJR_PAPER_TWO_LINK_S2_C2_NX], xc[FJR_PAPER_TWO_LINK_S2_C2_NXC > 0 ? FJR_PAPER_TWO_LINK_S2_C2_NXC : 1];
  casadi_real xc_next[FJR_PAPER_TWO_LINK_S2_C2_NXC > 0 ? FJR_PAPER_TWO_LINK_S2_C2_NXC : 1];
  casadi_real tau[FJR_PAPER_TWO_LINK_S2_C2_N], diag[FJR_PAPER_TWO_LINK_S2_C2_NDIAG], phi[FJR_PAPER_TWO_LINK_S2_C2_M];
  casadi_real *x = meas; /* the state is the first NX entries of the measurement */
  long long k, j;
  int status = FJR_PAPER_TWO_LINK_S2_C2_OK;

  memcpy(x, x0, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NX);
  memcpy(xc, xc0, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NXC);
  *n_done = 0;
  for (k = 0; k < n_steps; ++k) {
    casadi_real *row = log + k * FJR_PAPER_TWO_LINK_S2_C2_NLOG;

    arg[0] = x; arg[1] = p_plant; arg[2] = p_sim;
    res[0] = meas + FJR_PAPER_TWO_LINK_S2_C2_NX; res[1] = phi;
    if (fjr_paper_two_link_s2_c2_plant_output(arg, res, iw, w, 0)) { status = FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED; break; }

    arg[0] = meas; arg[1] = ref + k * FJR_PAPER_TWO_LINK_S2_C2_NREF; arg[2] = xc; arg[3] = p_model; arg[4] = p_ctrl;
    res[0] = tau; res[1] = xc_next; res[2] = diag;
    if (fjr_paper_two_link_s2_c2_controller(arg, res, iw, w, 0)) { status = FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED; break; }

    memcpy(row, meas, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NMEAS);
    memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_NMEAS, tau, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_N);
    memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_NMEAS + FJR_PAPER_TWO_LINK_S2_C2_N, diag, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NDIAG);
    memcpy(row + FJR_PAPER_TWO_LINK_S2_C2_NMEAS + FJR_PAPER_TWO_LINK_S2_C2_N + FJR_PAPER_TWO_LINK_S2_C2_NDIAG, phi, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_M);
    *n_done = k + 1;
    if (!all_finite(tau, FJR_PAPER_TWO_LINK_S2_C2_N)) { status = FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_TAU; break; }
    memcpy(xc, xc_next, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NXC);

    for (j = 0; j < substeps; ++j) {
      arg[0] = x; arg[1] = tau; arg[2] = p_plant; arg[3] = p_sim;
      res[0] = x_next;
      if (fjr_paper_two_link_s2_c2_plant_step(arg, res, iw, w, 0)) { status = FJR_PAPER_TWO_LINK_S2_C2_EVAL_FAILED; break; }
      memcpy(x, x_next, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NX);
    }
    if (status) break;
    if (!all_finite(x, FJR_PAPER_TWO_LINK_S2_C2_NX)) { status = FJR_PAPER_TWO_LINK_S2_C2_NONFINITE_STATE; break; }
  }
  memcpy(x_out, x, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NX);
  memcpy(xc_out, xc, sizeof(casadi_real) * FJR_PAPER_TWO_LINK_S2_C2_NXC);
  return status;
}
