/* GENERATED FILE - DO NOT EDIT. Written by `python -m runtime export-scenario paper_fig4.toml`.
 * The scenario of paper_fig4.toml resolved for fjr_paper_two_link_s2_c2_api.h (model hash 8969a88e4e02e58c).
 */
#ifndef SCENARIO_H
#define SCENARIO_H

#include "fjr_paper_two_link_s2_c2_api.h"

#define SC(name) fjr_paper_two_link_s2_c2_##name
#define SC_N FJR_PAPER_TWO_LINK_S2_C2_N
#define SC_M FJR_PAPER_TWO_LINK_S2_C2_M
#define SC_NA FJR_PAPER_TWO_LINK_S2_C2_NA
#define SC_NX FJR_PAPER_TWO_LINK_S2_C2_NX
#define SC_NP FJR_PAPER_TWO_LINK_S2_C2_NP
#define SC_NCTRL FJR_PAPER_TWO_LINK_S2_C2_NCTRL
#define SC_NSIM FJR_PAPER_TWO_LINK_S2_C2_NSIM
#define SC_NDIAG FJR_PAPER_TWO_LINK_S2_C2_NDIAG
#define SC_DIAG_THETA_D FJR_PAPER_TWO_LINK_S2_C2_DIAG_THETA_D
#define SC_DIAG_RHO FJR_PAPER_TWO_LINK_S2_C2_DIAG_RHO
#define SC_NHW FJR_PAPER_TWO_LINK_S2_C2_NHW
#define SC_NHWS FJR_PAPER_TWO_LINK_S2_C2_NHWS
#define SC_NMEAS FJR_PAPER_TWO_LINK_S2_C2_NMEAS
#define SC_SENSOR_SEED 0ULL
#define SC_FATAL FJR_PAPER_TWO_LINK_S2_C2_FATAL
#define SC_MODEL_HASH FJR_PAPER_TWO_LINK_S2_C2_MODEL_HASH
#define SC_SZ_W FJR_PAPER_TWO_LINK_S2_C2_SZ_W
#define SC_N_SAMPLES 100001LL
#define SC_SUBSTEPS 1
#define SC_CONTROL_PERIOD FJR_R(0.0001)
#define SC_KNOTS 6

static const char SC_CSV_HEADER[] = "t,q1,q2,dq1,dq2,theta1,theta2,dtheta1,dtheta2,lambda1,tau1,tau2,qd1,dqd1,ddqd1,lambda_d1,rho1,rho2,rho3,phi1,thetad1,thetad2,status";
static const char SC_MODEL_HASH_EXPECTED[] = "8969a88e4e02e58c";

static const casadi_real SC_P_PLANT[SC_NP] = {FJR_R(1.0), FJR_R(1.0), FJR_R(0.08333333333333333), FJR_R(0.08333333333333333), FJR_R(1.0), FJR_R(1.0), FJR_R(0.5), FJR_R(0.5), FJR_R(9.81), FJR_R(10.0), FJR_R(10.0), FJR_R(0.5), FJR_R(0.5), FJR_R(0.1), FJR_R(0.1), FJR_R(1.2), FJR_R(0.1), FJR_R(0.1)};
static const casadi_real SC_P_MODEL[SC_NP] = {FJR_R(0.9), FJR_R(1.1), FJR_R(0.09166666666666667), FJR_R(0.09166666666666667), FJR_R(0.9), FJR_R(0.9), FJR_R(0.55), FJR_R(0.55), FJR_R(8.829), FJR_R(9.0), FJR_R(11.0), FJR_R(0.45), FJR_R(0.45), FJR_R(0.11000000000000001), FJR_R(0.09000000000000001), FJR_R(1.08), FJR_R(0.1), FJR_R(0.1)};
static const casadi_real SC_P_CTRL[SC_NCTRL] = {FJR_R(8.0), FJR_R(16.0), FJR_R(10.0), FJR_R(10.0), FJR_R(50.0), FJR_R(0.1), FJR_R(0.1), FJR_R(0.1), FJR_R(10.0), FJR_R(5.0), FJR_R(20.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(1.281250000000002), FJR_R(0.06250000000000014), FJR_R(0.06250000000000014), FJR_R(0.035156250000000014), FJR_R(1.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.9900497512437813), FJR_R(0.0001), FJR_R(0.009950248756218907), FJR_R(0.047784013921559586), FJR_R(-0.6724165560488412), FJR_R(0.699920110049454), FJR_R(1e-09), FJR_R(0.0), FJR_R(0.0), FJR_R(0.001), FJR_R(1e-06), FJR_R(INFINITY), FJR_R(INFINITY), FJR_R(0.00014287344878965449), FJR_R(0.014216263561159653), FJR_R(20.927501018260244), FJR_R(0.0), FJR_R(0.0001), FJR_R(2.0), FJR_R(0.0), FJR_R(0.0), FJR_R(1.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0)};
static const casadi_real SC_P_SIM[SC_NSIM] = {FJR_R(0.0001), FJR_R(20.0), FJR_R(20.0)};
/* the simulated actuators and sensors (P_robot_read, P_robot_write, P_simulate) */
static const casadi_real SC_P_HW[SC_NHW] = {FJR_R(INFINITY), FJR_R(INFINITY), FJR_R(INFINITY), FJR_R(INFINITY), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(0.0), FJR_R(1.0)};
static const casadi_real SC_X0[SC_NX] = {FJR_R(0.4), FJR_R(1.7964479956057657), FJR_R(0.1), FJR_R(0.057278122729947964), FJR_R(-0.402619851720712), FJR_R(1.1071049839710152), FJR_R(0.1), FJR_R(0.057278122729947964)};
/* q^d_j(t) = offset + amplitude sin(omega t + phase), per position joint, in alpha order */
static const casadi_real SC_QD_OFFSET[SC_NA] = {FJR_R(0.4)};
static const casadi_real SC_QD_AMPLITUDE[SC_NA] = {FJR_R(0.1)};
static const casadi_real SC_QD_OMEGA[SC_NA] = {FJR_R(1.0)};
static const casadi_real SC_QD_PHASE[SC_NA] = {FJR_R(0.0)};
/* lambda^d_i(t): piecewise linear through (t, value), held outside; unused knots repeat the last */
static const int SC_LD_COUNT[SC_M] = {6};
static const casadi_real SC_LD_T[SC_M * SC_KNOTS] = {FJR_R(0.0), FJR_R(2.0), FJR_R(4.0), FJR_R(6.0), FJR_R(7.0), FJR_R(10.0)};
static const casadi_real SC_LD_VALUE[SC_M * SC_KNOTS] = {FJR_R(5.0), FJR_R(5.0), FJR_R(10.0), FJR_R(10.0), FJR_R(7.0), FJR_R(7.0)};

#endif
