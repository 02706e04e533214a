"""`make mutants`: small plausible bugs that the test suite must catch, one at a time.

Each mutant replaces one exact snippet in a scratch clone of the committed tree
(``git clone`` of HEAD, sharing this checkout's venv). A mutant in ``codegen/``
regenerates every shipped structure and rebuilds the libraries first, so the
bug reaches the C. Then the tests named for it run with ``-x``; the mutant is
caught when they fail. After the mutants, the test that caught each one must
pass on the unmutated clone; a mutant whose catching test fails there too,
whose tree does not build, or whose snippet is not found exactly once, is an
error of the list, not a kill. The C compiles through ccache when it is
installed (.ci/run installs it): a mutant that leaves a file's code as it was
does not compile it again.

The list holds at least one bug per equation group, per status bit, per sensor
and actuator model and per runtime stage.
It is a curated list rather than mutmut or cosmic-ray: most of the law lives
in generated C, which those tools cannot reach without a regeneration per
mutant, and a named bug per place says what each test is for.

Usage: ``python tests/mutants.py [NAME ...]`` (all by default). Exit 0 when
every mutant is caught, 1 otherwise. Mutants run on one scratch clone per core
(``FJR_MUTANT_JOBS`` sets how many), each clone's tests and builds its own.
"""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CONTROL = ("tests/test_control.py", "tests/test_controller.py", "tests/test_loop.py")
API = ("tests/test_controller.py", "tests/test_hardware.py", "tests/test_realtime.py")
HARDWARE = ("tests/test_hardware.py",)
THEOREM1 = ("tests/test_theorem1.py",)
AUTOTUNE = ("tests/test_autotune.py",)
CONTACT = ("tests/test_contact.py", "tests/test_contact_checks.py")
CYCLES = ("tests/test_cycles.py",)
EVAL = ("tests/test_harness.py::test_eval_failed_zeroes_tau_keeps_the_states_and_stops_the_run",)


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTANTS = (
    # The control law, eq. by eq. (codegen/control.py)
    Mutant("e1 sign (13)", "codegen/control.py", "faded(q_a - ref.qd, 0, na)", "faded(ref.qd - q_a, 0, na)", CONTROL),
    Mutant("e2 adds q'd (14)", "codegen/control.py", "faded(dq_a - ref.dqd, na, na)", "faded(dq_a + ref.dqd, na, na)",
           CONTROL),
    Mutant("g dropped from theta_d (18)", "codegen/control.py",
           "(D_hat.times(ddqd - G.K1 * e1 - G.K2 * e2) + g_hat", "(D_hat.times(ddqd - G.K1 * e1 - G.K2 * e2)", CONTROL),
    Mutant("B1 = [0; D] (19)", "codegen/control.py", "return self.D_hat.solve(u)", "return self.D_hat.times(u)",
           CONTROL),
    Mutant("B1^T P1 r1 from P1 r1's upper half (19)", "codegen/control.py", "w[self.D_hat.S.shape[0]:]",
           "w[:self.D_hat.S.shape[0]]", CONTROL),
    Mutant("B1^T from D^-1, not D^-T (19)", "codegen/dynamics.py", "return self.K_alpha * self.factored.solve(w)",
           "return self.factored.solve(self.K_alpha * w)", (*THEOREM1, "tests/test_dynamics.py")),
    Mutant("D's tangent-space inertia without the transposed cross term (12)", "codegen/dynamics.py",
           "M_aa[i, j] + (R[i, j] + R[j, i])", "M_aa[i, j] + 2 * R[i, j]", ("tests/test_dynamics.py",)),
    Mutant("the LDL^T's det without its last pivot", "codegen/linalg.py", "for dj in self.d[1:]:",
           "for dj in self.d[1:-1]:", ("tests/test_linalg.py",)),
    Mutant("beta uses eps1 (22)", "codegen/control.py", "e3 * (rho2**2 * linalg.reciprocal(G.eps[1]))",
           "e3 * (rho2**2 * linalg.reciprocal(G.eps[0]))", CONTROL),
    Mutant("tau_alpha uses K3 for K4 (24)", "codegen/control.py", "(-e3 - G.K4 * e4", "(-e3 - G.K3 * e4", CONTROL),
    # The same kind of bug, caught by the Lyapunov property of Theorem 1 alone
    Mutant("beta drops B1^T P1 r1 (22)", "codegen/control.py", "return (-B1_.T_times(G.P1 @ r1) - G.K3 * e3",
           "return (-G.K3 * e3", THEOREM1),
    Mutant("tau_alpha drops -e3 (24)", "codegen/control.py", "T_aa * (-e3 - G.K4 * e4", "T_aa * (-G.K4 * e4",
           THEOREM1),
    Mutant("e5 sign (45)", "codegen/control.py", "e5 = lam - ref.lambda_d", "e5 = ref.lambda_d - lam", CONTROL),
    Mutant("theta_d_sigma minus q_sigma (47)", "codegen/control.py", "G.K5 * e5 + q_s", "G.K5 * e5 - q_s", CONTROL),
    Mutant("force controller D term sign", "codegen/control.py", "G.Cc @ xc + G.Dc @ u", "G.Cc @ xc - G.Dc @ u",
           CONTROL),
    Mutant("anti-windup sign", "codegen/control.py", "G.L_aw @ (tau_s_clipped - tau_s)",
           "G.L_aw @ (tau_s - tau_s_clipped)", CONTROL),
    Mutant("rho ramps outer loop first", "codegen/control.py", "for k in (3, 2, 1))", "for k in (1, 2, 3))", CONTROL),
    Mutant("beta without the stiff-joint feedforward", "codegen/control.py", "\n            + G.feedforward * dq_a)",
           ")", CONTROL),
    Mutant("the feedforward's q''_alpha without D^-1 (12)", "codegen/control.py",
           "return B1_.lower_times(theta_a - g_hat)", "return theta_a - g_hat", CONTROL),
    Mutant("tau_alpha without the feedforward's rate (24)", "codegen/control.py",
           " + G.feedforward * ddq_a)", ")", CONTROL),
    Mutant("friction compensation adds Q to h (12)", "codegen/control.py", "g = g_hat - (Q_a - split(J_hat, a)",
           "g = g_hat + (Q_a - split(J_hat, a)", ("tests/test_control.py",)),
    Mutant("friction compensation without the sigma motors' torque", "codegen/control.py",
           "linalg.reciprocal(split(K_hat, s)), -Q_s\n", "linalg.reciprocal(split(K_hat, s)), 0 * Q_s\n",
           ("tests/test_control.py",)),
    Mutant("friction compensation's slip always measured", "codegen/control.py",
           "dq_slip = G.slip_measured * dq + (1 - G.slip_measured) * dq_ref", "dq_slip = dq", ("tests/test_control.py",)),
    Mutant("friction compensation on the raw lambda", "codegen/control.py",
           "Q = friction_torque(robot, q, dq_slip, lam_f, p_model", "Q = friction_torque(robot, q, dq_slip, lam, p_model",
           ("tests/test_control.py",)),
    Mutant("lambda's low pass not started on the measurement", "codegen/control.py",
           "return first * lam + (1 - first) * (lambda_f", "return (1 - first) * (lambda_f",
           ("tests/test_control.py::test_the_low_pass_on_lambda_starts_on_the_measurement",)),
    Mutant("friction compensation without lambda", "codegen/control.py", "Q += Jp.T @ (-G.mu_hat[k] * lam[k] * u)",
           "Q += Jp.T @ (-G.mu_hat[k] * u)", ("tests/test_control.py",)),
    Mutant("the contact detector needs no debounce", "codegen/control.py", "touched = count >= G.debounce[0]",
           "touched = count >= 1", ("tests/test_approach.py",)),
    Mutant("the constrained law starts before contact", "codegen/control.py",
           "law_first = (x.phase == 1) if approach and not steady else first",
           "law_first = (x.phase == 0) if approach and not steady else first", ("tests/test_approach.py",)),
    Mutant("the free-space law's D = M, not K^-1 M (12)", "codegen/control.py",
           "D = ReducedInertia(M, K)  ", "D = ReducedInertia(M, 1 + 0 * K)  ", ("tests/test_approach.py",)),
    Mutant("contact judged by the true lambda before contact", "codegen/templates/api.c",
           "((step_status & ${PU}_APPROACH) ? (plant & ~${PU}_CONTACT_LOST) : plant)", "plant",
           ("tests/test_approach.py",)),
    Mutant("an approaching task's metrics from t = 0", "runtime/metrics.py",
           "return self.t_contact + self.config.simulation.metrics_from if", "return self.config.simulation.metrics_from if",
           ("tests/test_approach.py",)),
    Mutant("an approaching task's lambda_min from t = 0, in free space", "runtime/metrics.py",
           "touching = t >= self.t_contact if cfg.approach is not None else", "touching = t >= -np.inf if cfg.approach is not None else",
           ("tests/test_approach.py",)),
    Mutant("KI shaping integrates e2", "codegen/control.py", "e2 + G.KI * e1", "e2 + G.KI * e2", CONTROL),
    Mutant("integral not held while clipped", "codegen/control.py", "(z_next - x.z) * (n_clipped == 0)",
           "(z_next - x.z)", CONTROL),
    # Status bits from the law and the API
    Mutant("J_sigma guard on the D threshold", "codegen/control.py",
           'v["det_J_sigma_min"] < limit["det_J_sigma_min"]', 'v["det_J_sigma_min"] < limit["det_D_min"]', API),
    Mutant("D guard reversed", "codegen/control.py", 'v["det_D_min"] < limit["det_D_min"]',
           'v["det_D_min"] > limit["det_D_min"]', API),
    Mutant("the J_sigma ratio guard ignored", "codegen/control.py",
           '1 - (v["J_sigma_ratio_min"] >= limit["J_sigma_ratio_min"])', '0', CONTROL),
    Mutant("a NaN ratio passes the guard", "codegen/control.py",
           '1 - (v["J_sigma_ratio_min"] >= limit["J_sigma_ratio_min"])',
           '(v["J_sigma_ratio_min"] < limit["J_sigma_ratio_min"])', ("tests/test_controller.py",)),
    Mutant("the D ratio is |det D|", "codegen/dynamics.py", "ratio_D = ratio_D / ca.fabs(D.S[i, i])",
           "ratio_D = ratio_D", ("tests/test_urdf.py::test_the_default_guards_let_a_7_dof_arm_run_where_its_det_D_is_1e_30",
                                 "tests/test_urdf.py::test_select_joints_scores_a_spatial_arm_whose_base_joint_cannot_press")),
    Mutant("the J ratio by the 1-norm", "codegen/dynamics.py", "ratio_J = ratio_J / ca.norm_2(J[:, i])",
           "ratio_J = ratio_J / ca.norm_1(J[:, i])", CONTROL),
    Mutant("a refused step's diag left unwritten", "codegen/templates/api.c",
           "  if (diag && !(status & ${PU}_NONFINITE_OUTPUT)) memcpy(diag, out + OUT_DIAG, sizeof(casadi_real) * ${PU}_NDIAG);\n",
           "  if (diag && !(status & ${PU}_FATAL)) memcpy(diag, out + OUT_DIAG, sizeof(casadi_real) * ${PU}_NDIAG);\n", API),
    Mutant("saturation bit never set", "codegen/control.py", "Status.TAU_SATURATED * (n_clipped > 0)",
           "Status.TAU_SATURATED * (n_clipped < 0)", API),
    Mutant("the clip hides a non-finite torque", "codegen/control.py",
           "+ Status.NONFINITE_OUTPUT * (n_nonfinite > 0) ", "", ("tests/test_controller.py",)),
    Mutant("NONFINITE_OUTPUT never set", "codegen/templates/api.c", "  if (!all_finite(out, NOUT)) status |= ${PU}_NONFINITE_OUTPUT;\n",
           "", API),
    Mutant("NONFINITE_INPUT ignores the state", "codegen/templates/api.c",
           " ||\n      !all_finite(state->x, ${PU}_NXK)) {", ") {", API),
    Mutant("state advanced before the fatal check", "codegen/templates/api.c",
           "  int status = (int)flags;\n",
           "  int status = (int)flags;\n  memcpy(state->x, out + OUT_XK, sizeof state->x);\n", API),
    Mutant("EVAL_FAILED leaves tau as the failed call wrote it", "codegen/templates/api.c",
           "    memset(tau, 0, sizeof(casadi_real) * ${PU}_N);\n    return ${PU}_EVAL_FAILED;",
           "    return ${PU}_EVAL_FAILED;", EVAL),
    Mutant("a failed plant step still moves the state", "codegen/templates/api.c",
           "  if (${P}_plant_rk4(arg, res, iw, w, 0)) return ${PU}_EVAL_FAILED;\n  unpack_state(v_next, x);",
           "  if (${P}_plant_rk4(arg, res, iw, w, 0)) { unpack_state(v_next, x); return ${PU}_EVAL_FAILED; }\n"
           "  unpack_state(v_next, x);", EVAL),
    Mutant("PLANT_J_SIGMA bit dropped", "codegen/templates/api.c",
           "    bits |= ${PU}_PLANT_J_SIGMA_SINGULAR;\n", "", API),
    Mutant("PLANT_D bit dropped", "codegen/templates/api.c",
           "  if (guard_fails(guard, limits, ${PU}_GUARD_DET_D_MIN, ${PU}_GUARD_D_RATIO_MIN)) bits |= ${PU}_PLANT_D_SINGULAR;\n",
           "", API),
    Mutant("the plant's ratios not judged", "codegen/templates/api.c",
           " || !(guard[ratio] >= limits[ratio]);", " || guard[ratio] != guard[ratio];", API),
    Mutant("contact lost only below -1 N", "codegen/templates/api.c",
           "if (lambda[i] <= FJR_R(0.0))", "if (lambda[i] < FJR_R(-1.0))", HARDWARE),
    # The simulated sensors and actuators
    Mutant("encoder rounds instead of floors", "codegen/templates/api.c", "FJR_MATH(floor)(v / quantum[i])",
           "FJR_MATH(floor)(v / quantum[i] + FJR_R(0.5))", HARDWARE),
    Mutant("noise shared by all channels", "codegen/templates/api.c", "sigma[i] * gaussian(seed, k, i)",
           "sigma[i] * gaussian(seed, k, 0)", HARDWARE),
    Mutant("bias subtracted", "codegen/templates/api.c", "v += bias[i];", "v -= bias[i];", HARDWARE),
    Mutant("delay one sample short", "codegen/templates/api.c", "long long back = (long long)delay[i];",
           "long long back = (long long)delay[i] - (delay[i] > FJR_R(0.0));", HARDWARE),
    Mutant("lag as Euler", "codegen/templates/api.c", "(FJR_R(1.0) - FJR_MATH(exp)(-dt / lag[i]))", "(dt / lag[i])",
           HARDWARE),
    Mutant("rate limit doubled", "codegen/templates/api.c", "? prev[i] + rate[i] * dt :",
           "? prev[i] + 2 * rate[i] * dt :", HARDWARE),
    Mutant("torque limit only from above", "codegen/templates/api.c", "    if (v < -limit[i]) v = -limit[i];\n", "",
           HARDWARE),
    # The plant
    Mutant("Baumgarte b^2 phi as b phi", "codegen/dynamics.py", "- b**2 * phi\n", "- b * phi\n",
           ("tests/test_dynamics.py",)),
    Mutant("Baumgarte damping halved", "codegen/dynamics.py", "- 2 * a * (J.T @ dq)", "- a * (J.T @ dq)",
           ("tests/test_dynamics.py",)),
    Mutant("J'^T q' differentiates through a q-dependent velocity", "codegen/dynamics.py",
           "return ca.substitute(ca.jtimes(J.T @ v, q, v), v, dq)", "return ca.jtimes(J.T @ dq, q, dq)",
           ("tests/test_dynamics.py",)),
    Mutant("Schur complement without its refinement step", "codegen/dynamics.py",
           "return ddq - Minv_J @ dlam, lam + dlam", "return ddq, lam", ("tests/test_linalg.py",)),
    Mutant("reciprocal folds back into divisions", "codegen/linalg.py", "return 0.5 * (2 / d)", "return 1 / d",
           ("tests/test_linalg.py",)),
    Mutant("reciprocal off by its halving", "codegen/linalg.py", "return 0.5 * (2 / d)", "return 2 / d",
           ("tests/test_linalg.py",)),
    # The true plant's contact models, against NumPy and SciPy
    Mutant("Coulomb friction pushes along the slip", "codegen/contact.py",
           "coulomb[k] = mu * v / ca.sqrt(", "coulomb[k] = -mu * v / ca.sqrt(", CONTACT),
    Mutant("Stribeck's static friction ignored", "codegen/contact.py",
           "(cp.mu_static[k] - cp.mu[k]) * ca.exp(", "0 * ca.exp(", CONTACT),
    Mutant("viscous friction along the normal too", "codegen/contact.py",
           "viscous[k] = -cp.viscous[k] * v\n", "viscous[k] = -cp.viscous[k] * v_point\n", CONTACT),
    Mutant("Hunt-Crossley damping without the depth", "codegen/contact.py",
           "(1 - hc + hc * delta)", "(1 - hc + hc)", CONTACT),
    Mutant("a compliant surface pulls", "codegen/contact.py",
           "ca.fmax(cp.stiffness[k] * delta + damping, 0)", "cp.stiffness[k] * delta + damping", CONTACT),
    Mutant("the slip keeps the normal velocity", "codegen/contact.py",
           "projections.append(ca.SX.eye(d) - n_k @ n_k.T)", "projections.append(ca.SX.eye(d))", CONTACT),
    Mutant("Painleve's margin without the coefficient", "codegen/contact.py",
           "painleve -= mu_max * ca.norm_fro(", "painleve -= ca.norm_fro(", CONTACT),
    Mutant("a compliant start on the surface, not pressed", "runtime/contact.py",
           "np.array([l / c.stiffness if c.compliant else 0.0", "np.array([0.0 * l if c.compliant else 0.0",
           CONTACT),
    # URDF arms, against Pinocchio
    Mutant("a tree's payload without its Coriolis torques", "codegen/robots/urdf.py",
           "                + v[\"payload\"] * (Jv.T @ ca.jtimes(Jv @ dq, q, dq)))", "                )",
           ("tests/test_recursive.py",)),
    Mutant("URDF payload without its centripetal force", "codegen/robots/recursive.py",
           "fp = m * (a + ca.cross(dw, cp) + ca.cross(w, ca.cross(w, cp)))", "fp = m * (a + ca.cross(dw, cp))",
           ("tests/test_urdf.py",)),
    Mutant("RNEA without the parent's centripetal acceleration", "codegen/robots/recursive.py",
           "a = R.T @ (a + ca.cross(dw, p) + ca.cross(w, ca.cross(w, p)))", "a = R.T @ (a + ca.cross(dw, p))",
           ("tests/test_recursive.py",)),
    Mutant("CRBA shifts a composite's inertia the wrong way", "codegen/robots/recursive.py",
           "- m * (p[a] * p[b])", "+ m * (p[a] * p[b])", ("tests/test_recursive.py",)),
    Mutant("a joint along -e_k turns as one along +e_k", "codegen/robots/recursive.py",
           "self.s = self.sin if joint.axis[k] > 0 else -self.sin", "self.s = self.sin", ("tests/test_recursive.py",)),
    Mutant("CRBA turns a composite's inertia the wrong way about its joint", "codegen/robots/recursive.py",
           "(b, a): cs * (I[a, a] - I[b, b])", "(b, a): cs * (I[b, b] - I[a, a])", ("tests/test_recursive.py",)),
    Mutant("a skewed joint axis turns the other way", "codegen/robots/recursive.py",
           "return c * ca.SX.eye(3) + s * K +", "return c * ca.SX.eye(3) - s * K +", ("tests/test_recursive.py",)),
    Mutant("J'q' keeps the gravity RNEA's forward pass starts with", "codegen/robots/recursive.py",
           "ca.cross(w, ca.cross(w, c))) + ca.dot(grad, gravity)\n", "ca.cross(w, ca.cross(w, c)))\n",
           ("tests/test_recursive.py",)),
    Mutant("a hinge's entry of J^T grad turns the other way", "codegen/robots/recursive.py",
           "ca.dot(g, ca.cross(z, arm))", "ca.dot(g, ca.cross(arm, z))", ("tests/test_recursive.py",)),
    Mutant("the frame's origin by Horner's rule without the joint offsets", "codegen/robots/recursive.py",
           "        v = p + R @ v\n", "        v = R @ v\n", ("tests/test_recursive.py",)),
    Mutant("a slide's Coriolis acceleration dropped from J'q'", "codegen/robots/recursive.py",
           "            a = a + 2 * ca.cross(w, z * dq[i])\n", "", ("tests/test_recursive.py",)),
    Mutant("J'^T q' without a sphere's curvature", "codegen/robots/urdf.py",
           "\n                                            + dx.T @ H @ dx, point, x))", ", point, x))",
           ("tests/test_urdf.py::test_the_recursive_J_and_J_dot_equal_those_by_AD",)),
    Mutant("a hinge's column of J about the wrong point", "codegen/robots/recursive.py",
           "ca.cross(z, x - o) if revolute else z", "ca.cross(z, x) if revolute else z",
           ("tests/test_urdf.py::test_the_recursive_J_and_J_dot_equal_those_by_AD",)),
    Mutant("a bolted-on link at its joint's origin", "codegen/robots/recursive.py",
           "bodies[j] = bodies[j] + Body.of_link(link, R, p)",
           "bodies[j] = bodies[j] + Body.of_link(link, np.eye(3), np.zeros(3))", ("tests/test_recursive.py",)),
    Mutant("the tool body's centre of mass at the flange", "codegen/robots/urdf.py",
           'xyz=" ".join(repr(float(v)) for v in body.com)', 'xyz="0 0 0"',
           ("tests/test_urdf.py::test_a_mounted_tool_matches_pinocchio_with_the_body_added_to_its_joint",)),
    Mutant("the TCP at the flange", "codegen/robots/urdf.py", "    fixed(tip, tcp)", "    fixed(tip, (0, 0, 0))",
           ("tests/test_urdf.py::test_a_mounted_tool_matches_pinocchio_with_the_body_added_to_its_joint",)),
    Mutant("the URDF parser's complaints on stderr", "codegen/robots/urdf.py",
           "previous, core.on_error = core.on_error, ignored.append", "previous = core.on_error",
           ("tests/test_recursive.py::test_a_tree_is_no_serial_chain_and_its_arm_falls_back_to_the_tree_algorithms",)),
    Mutant("a joint limit enters the model hash", "codegen/robots/urdf.py",
           '_NOT_DYNAMICS = ("limit", "dynamics", "safety_controller", "calibration")',
           '_NOT_DYNAMICS = ("dynamics", "safety_controller", "calibration")',
           ("tests/test_urdf.py::test_a_limit_or_a_damping_edit_leaves_the_model_hash_and_a_mass_edit_does_not",)),
    Mutant("a speed limit is never judged", "codegen/motion.py", '("speed", np.abs(dq[:, j]), None, lim.velocity, "rad/s")',
           '("speed", np.abs(dq[:, j]), None, None, "rad/s")',
           ("tests/test_urdf.py::test_a_motion_beyond_a_joint_limit_is_refused_before_it_is_simulated",)),
    Mutant("the URDF's efforts ignored", "codegen/config.py",
           'limits("tau_max", [e or 0.0 for e in efforts] if efforts else 0.0)', 'limits("tau_max")',
           ("tests/test_urdf.py::test_the_urdf_gives_the_link_damping_and_the_actuators_effort_limits_where_the_config_is_silent",)),
    Mutant("the URDF's damping ignored", "codegen/config.py", '                values[f"c{j}"] = damping\n',
           '                values[f"c{j}"] = 0.0\n',
           ("tests/test_urdf.py::test_the_urdf_gives_the_link_damping_and_the_actuators_effort_limits_where_the_config_is_silent",)),
    Mutant("a wrong-sign normal passes the start", "runtime/cli.py", "            if phi > 0:\n",
           "            if phi > 1:\n", ("tests/test_urdf.py::test_a_table_normal_of_the_wrong_sign_is_named_before_the_run",)),
    Mutant("pose leaves the tool's axis free", "runtime/analyses/pose.py",
           "        eq = ca.vertcat(eq, ca.dot(R[:, 0], nrm), ca.dot(R[:, 1], nrm))\n", "        pass\n",
           ("tests/test_pose.py::test_a_pose_puts_the_pad_on_the_table_along_its_normal_inside_every_limit",)),
    Mutant("pose off the surface", "runtime/analyses/pose.py", "rows = [phi[i] for i in range(m) if touching[i]]",
           "rows = [phi[i] - 0.01 for i in range(m) if touching[i]]",
           ("tests/test_pose.py::test_a_pose_puts_the_pad_on_the_table_along_its_normal_inside_every_limit",)),
    Mutant("modes' differences off by two", "runtime/analyses/modes.py", "/ (2 * STEP * s)", "/ (STEP * s)",
           ("tests/test_modes.py::test_the_finite_differences_through_the_c_are_the_loops_exact_jacobian",)),
    Mutant("modes keeps the states that act on nothing", "runtime/analyses/modes.py", "keep=_influential(A), settled",
           "keep=np.arange(len(A)), settled", ("tests/test_modes.py::test_modes_exits_3_and_names_the_joints_when_a_mode_grows",)),
    Mutant("tune loses a hand-set PID's sign", "runtime/analyses/autotune.py",
           'math.copysign(values[f"{gain}[{i}]"], v)', 'values[f"{gain}[{i}]"]',
           ("tests/test_autotune.py::test_a_hand_set_force_pid_is_searched_by_magnitude_with_its_sign_kept",)),
    Mutant("select-joints passes only the top-ranked sigma", "codegen/selection.py",
           "    return _own(config, candidates).failure() is None", "    return candidates[0].sigma == config.sigma",
           ("tests/test_selection.py",)),
    Mutant("select-joints ignores the D guard", "codegen/selection.py", '"D_ratio_min": 3, "det_D_min": 3}', '}',
           ("tests/test_selection.py",)),
    Mutant("a locked prismatic joint moved the wrong way", "codegen/robots/urdf.py",
           "xyz = xyz + R @ (axis / np.linalg.norm(axis)) * value",
           "xyz = xyz - R @ (axis / np.linalg.norm(axis)) * value", ("tests/test_urdf.py",)),
    Mutant("a transmission's joint read as a joint", "codegen/robots/urdf.py",
           'return [j.get("name") for j in root.findall("joint") if', 'return [j.get("name") for j in root.iter("joint") if',
           ("tests/test_urdf.py::test_transmissions_and_gazebo_blocks_name_no_joints",)),
    Mutant("the tool-normal constraint on the tool's z axis", "codegen/robots/urdf.py",
           "return [ca.dot(R[:, 0], n), ca.dot(R[:, 1], n)]", "return [ca.dot(R[:, 0], n), ca.dot(R[:, 2], n)]",
           ("tests/test_urdf.py",)),
    # The variants that stand in for the plain functions (steady law, fused sample)
    Mutant("steady law during the bumpless start", "codegen/templates/api.c",
           "xk[${PU}_XK_T] >= p_ctrl[${PU}_CTRL_START_TIME]", "xk[${PU}_XK_T] >= FJR_R(0.0)", ("tests/test_loop.py",)),
    Mutant("steady law with the model-driven observer", "codegen/templates/api.c",
           " &&\n         p_ctrl[${PU}_CTRL_ESTIMATOR + ${PU}_EST_MODEL] == FJR_R(0.0);", ";", ("tests/test_loop.py",)),
    Mutant("fused sample leaves the plant where it was", "codegen/templates/api.c",
           "        memcpy(v, v_next, sizeof v);\n", "", ("tests/test_loop.py",)),
    Mutant("fused sample takes a NaN controller state as finite", "codegen/templates/api.c",
           "(!first_call || (all_finite(x, ${PU}_NX) && all_finite(state->x, ${PU}_NXK)))",
           "(!first_call || all_finite(x, ${PU}_NX))",
           ("tests/test_loop.py",)),
    # Runtime stages: no regeneration
    Mutant("A1 with K1 and K2 swapped (21)", "runtime/resolve.py", "[-np.diag(K1), -np.diag(K2)]",
           "[-np.diag(K2), -np.diag(K1)]", ("tests/test_resolve.py",)),
    Mutant("reference velocity sign", "runtime/references.py", "np.vstack([qd, dqd, ddqd, lam])",
           "np.vstack([qd, -dqd, ddqd, lam])", ("tests/test_loop.py",)),
    Mutant("initial velocity not tangent", "runtime/initial.py", "dq[s] = -np.linalg.solve(",
           "dq[s] = 0.0 * np.linalg.solve(", ("tests/test_initial.py",)),
    Mutant("metrics from after metrics_from", "runtime/metrics.py", "keep = t >= self.metrics_from",
           "keep = t > self.metrics_from", ("tests/test_loop.py",)),
    Mutant("tune judges the best draw, not the worst", "runtime/analyses/autotune.py",
           "return max(draw_cost(r, config) for r in rows)", "return min(draw_cost(r, config) for r in rows)",
           AUTOTUNE),
    Mutant("tune ranks infeasible runs against their survival", "runtime/analyses/autotune.py",
           "INFEASIBLE * (2.0 - min(reached, 1.0))", "INFEASIBLE * (1.0 + min(reached, 1.0))", AUTOTUNE),
    Mutant("tune's resume asks anew instead of finishing the pending generation", "runtime/analyses/autotune.py",
           "                if state.pending is None:", "                if True:", AUTOTUNE),
    Mutant("tune's early cut lets every candidate through", "runtime/analyses/autotune.py",
           "if draw_cost(row, config) < INFEASIBLE:", "if True:", AUTOTUNE),
    Mutant("CSV through float32", "runtime/outputs.py", "np.ascontiguousarray(data, dtype=np.float64)",
           "np.ascontiguousarray(data, dtype=np.float32)",
           ("tests/test_cli.py::test_npz_is_lossless_and_csv_reads_back_the_same",)),
    Mutant("bounds: rho2's term keeps the fed-forward q'_alpha", "runtime/analyses/bounds.py",
           ' - kappa * result["dq_used"][:, a]', "", ("tests/test_bounds.py",)),
    Mutant("bounds: eta3 keeps the fed-forward q''_alpha", "runtime/analyses/bounds.py",
           " - kappa * ddq_model", "", ("tests/test_bounds.py",)),
    Mutant("CSV fallback at 12 digits", "runtime/outputs.py", "LOSSLESS_DIGITS = 17", "LOSSLESS_DIGITS = 12",
           ("tests/test_outputs.py",)),
    Mutant("verdict at twice the limit", "runtime/verdict.py", "else self.value <= self.limit",
           "else self.value <= 2 * self.limit", ("tests/test_cli.py::test_two_constraints_are_judged_each_on_its_own",)),
    Mutant("a Ctrl-C while a sweep row is written is lost", "runtime/analyses/sweep.py",
           "                if stop.requested:  # it came", "                if False:  # it came", ("tests/test_interrupts.py",)),
    Mutant("the figure's TCP path from the pose's bottom row", "runtime/figure.py",
           "robot.tool_pose(q)[:3, 3]", "robot.tool_pose(q)[3, :3]", ("tests/test_figure.py",)),
    Mutant("the figure keeps each column's maximum only", "runtime/figure.py",
           "keep += [start + pad.argmin(axis=1), start + pad.argmax(axis=1)]",
           "keep += [start + pad.argmax(axis=1)]", ("tests/test_figure.py",)),
    Mutant("the figure's process dies of a terminal's Ctrl-C", "runtime/painter.py",
           "    signal.signal(signal.SIGINT, signal.SIG_IGN)\n", "", ("tests/test_painter.py",)),
    Mutant("the figure's process draws the first rows only", "runtime/painter.py",
           "signals={k: result.signals[k] for k in keep}",
           "signals={k: result.signals[k][:1000] for k in keep}", ("tests/test_painter.py",)),
    # The start from the held torque and the gain design
    Mutant("a held start holds sigma at the model's torque", "codegen/control.py",
           "tau_hold = x.held * split(x.tau_prev, s) + (1 - x.held) * (",
           "tau_hold = 0 * split(x.tau_prev, s) + 1 * (", ("tests/test_control.py",)),
    Mutant("a held start does not fade the alpha torques", "codegen/control.py",
           "    tau_a = tau_a - blend * o_tau\n", "", ("tests/test_control.py",)),
    Mutant("the simulated held torque with the spring's sign flipped", "runtime/loop.py",
           "F * dtheta - K * (q - theta)", "F * dtheta + K * (q - theta)", ("tests/test_loop.py",)),
    Mutant("reset(tau_held) is P_init", "runtime/controller.py",
           "self._init_held(self._args[3], held.ctypes.data_as(ctypes.c_void_p))", "self._init(self._args[3])",
           ("tests/test_controller.py",)),
    Mutant("the designed PID ignores gamma's sign", "codegen/gains.py", "ki=omega_f * K / gamma,",
           "ki=omega_f * K / abs(gamma),", ("tests/test_gains.py",)),
    Mutant("the K3 floor ignores the mismatch", "codegen/gains.py",
           "need = HOLD_MARGIN * (2 * mismatch + mismatch**2)", "need = HOLD_MARGIN * 0.21", ("tests/test_gains.py",)),
    Mutant("K5 designed at the largest lambda^d's deflection only", "runtime/design.py",
           "np.maximum(np.abs(theta - q0), np.abs(theta_low - q0))", "np.abs(theta - q0)", ("tests/test_design.py",)),
    Mutant("the design's D from the plant, not the model", "runtime/design.py",
           "_D(config, q0, theta, p_model)", "_D(config, q0, theta, np.array(config.plant))", ("tests/test_design.py",)),
    Mutant("a tuned design keeps gains = design", "runtime/analyses/autotune.py",
           '        del control["gains"]\n', "", ("tests/test_autotune.py::test_a_designed_config_tunes_into_one_that_gives_every_gain",)),
    Mutant("joints softer than the loops get designed gains", "runtime/design.py",
           "    if link < omega1 / gains.LINK_RATIO_MIN:", "    if False:",
           ("tests/test_design.py::test_joints_softer_than_the_loops_are_refused_in_one_line",)),
    # Integrity under faults: the campaign store, signals, the run directory, the cache, the start
    Mutant("the store commits at close, not per row", "runtime/analyses/store.py",
           "sqlite3.connect(self.path, isolation_level=None)", "sqlite3.connect(self.path)",
           ("tests/test_store.py::test_two_hundred_random_interruptions_resume_to_the_uninterrupted_table",)),
    Mutant("a campaign's identity without its config", "runtime/analyses/store.py",
           'payload = json.dumps({"schema": SCHEMA, **identity}, sort_keys=True)',
           'payload = json.dumps({"schema": SCHEMA, **identity, "config": None}, sort_keys=True)',
           ("tests/test_store.py::test_resume_refuses_an_edited_config_and_names_what_changed",)),
    Mutant("a finished draw with a NaN metric counts as completed", "runtime/analyses/sweep.py",
           'else "nonfinite metric" for r in rs}', 'else "ok" for r in rs}',
           ("tests/test_sweep.py::test_a_finished_draw_with_a_metric_that_is_not_a_number_is_a_failure_not_the_worst_error",)),
    Mutant("SIGTERM left to kill the process", "runtime/cli.py", "    interrupts.route_sigterm()\n", "",
           ("tests/test_cli.py::test_ctrl_c_or_sigterm_saves_the_partial_run",)),
    Mutant("the figure's process outlives a killed parent", "runtime/painter.py", "    _die_with(parent)\n", "",
           ("tests/test_painter.py::test_the_figure_process_dies_with_a_parent_killed_by_sigkill",)),
    Mutant("an earlier run's files kept beside a smaller run", "runtime/outputs.py",
           "                (out / name).unlink()", "                pass",
           ("tests/test_outputs.py::test_a_run_that_writes_fewer_files_leaves_only_its_own",)),
    Mutant("a live run's private directory taken for a leftover", "runtime/outputs.py",
           "if not (pid.isdigit() and _alive(int(pid))):", "if True:",
           ("tests/test_outputs.py::test_what_killed_runs_left_is_removed_and_a_live_runs_is_kept",)),
    Mutant("a cached library loaded unchecked", "runtime/library.py",
           "if so_path.exists() and not intact(so_path):", "if False:",
           ("tests/test_library.py::test_a_damaged_cache_entry_is_built_afresh_once_with_one_line",)),
    Mutant("a foreign cached library opened to be judged", "runtime/library.py",
           "    if so_path.exists() and not all(mark in so_path.read_bytes() for mark in",
           "    if False and not all(mark in so_path.read_bytes() for mark in",
           ("tests/test_library.py::test_a_damaged_cache_entry_is_built_afresh_once_with_one_line",)),
    Mutant("the start's Newton against a fixed tolerance", "codegen/motion.py",
           "return q, J, bool(np.max(np.abs(phi)) <= tol * max(1.0, scale))",
           "return q, J, bool(np.max(np.abs(phi)) <= tol)",
           ("tests/test_initial.py::test_a_start_on_a_surface_of_any_size_is_found",)),
    Mutant("an integer past a C int passed on", "codegen/config.py", "        if v > maximum:", "        if False:",
           ("tests/test_cli.py::test_bad_configs_through_the_cli",)),
    Mutant("an --out that cannot be made is a traceback", "runtime/cli.py",
           "    except OSError as exc:\n        raise _input_error(f\"--out {text}: cannot write there",
           "    except PermissionError as exc:\n        raise _input_error(f\"--out {text}: cannot write there",
           ("tests/test_faults.py::test_an_out_that_cannot_be_written_is_refused_before_the_run",)),
    Mutant("a file --out leaves its directory unmade", "runtime/cli.py", "    _writable(out.parent, path)\n", "",
           ("tests/test_cli.py::test_a_file_out_in_a_missing_directory_makes_it",)),
    Mutant("a search's interrupt leaves no history.csv", "runtime/analyses/autotune.py",
           "        with interrupts.atomic():  # the export is written whole even if Ctrl-C comes again\n"
           "            records.export_csv(history_path, cols)\n", "",
           ("tests/test_autotune.py::test_ctrl_c_during_a_search_keeps_whole_candidates_and_resumes",)),
    Mutant("a compliant start's residual measured from the surface", "runtime/loop.py",
           '"start_residual": residual(lib, p_plant, x0, depth)', '"start_residual": residual(lib, p_plant, x0)',
           ("tests/test_contact_checks.py::test_a_compliant_start_is_pressed_to_its_static_depth",)),
    # MuJoCo as the second plant
    Mutant("MuJoCo's solref without the contact's inverse inertia A0", "runtime/mjcf.py",
           "return -stiffness * (1.0 - IMPEDANCE) * diag_approx, -damping * (1.0 - IMPEDANCE) * diag_approx",
           "return -stiffness * (1.0 - IMPEDANCE), -damping * (1.0 - IMPEDANCE)",
           ("tests/test_mjcf.py::test_a_compliant_surfaces_normal_force_at_rest_is_its_stiffness_times_the_depth",)),
    Mutant("a rotor's armature is T plus its body's inertia", "runtime/mjcf.py", "drive.t - ROTOR_INERTIA",
           "drive.t + ROTOR_INERTIA",
           ("tests/test_mjcf.py::test_mass_matrix_bias_and_springs_are_the_models_at_100_random_states",)),
    Mutant("the joint spring pulls the link the wrong way", "runtime/mjcf.py",
           "tendon.wrap_joint(joint, -1.0)", "tendon.wrap_joint(joint, 1.0)",
           ("tests/test_mjcf.py::test_mass_matrix_bias_and_springs_are_the_models_at_100_random_states",)),
    Mutant("the plane at the offset, not a tip's radius beyond it", "runtime/mjcf.py",
           "(surface.offset + TIP_RADIUS) * normal", "surface.offset * normal",
           ("tests/test_mjcf.py::test_the_surface_is_where_the_config_puts_it_and_a_plant_mujoco_cannot_express_is_named",)),
    # The documentation against the code
    Mutant("a config key missing from its reference page", "docs/reference/config.md",
           "| `v_stribeck` | number | 0.01 | m/s: the Stribeck velocity |\n", "",
           ("tests/test_docs.py::test_every_key_the_reader_reads_is_on_the_config_reference_page",)),
    Mutant("the CLI page without the flags that take no value", "docs/hooks.py",
           "if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):",
           "if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction, argparse._StoreTrueAction)):",
           ("tests/test_docs.py::test_the_cli_page_has_every_verb_and_every_flag_of_the_parser",)),
    Mutant("a posed copy keeps its URDF path as written", "runtime/analyses/pose.py",
           "    if not Path(str(urdf)).is_absolute():", "    if False:",
           ("tests/test_pose.py::test_a_posed_copy_written_elsewhere_still_finds_its_urdf",)),
    Mutant("a mimic joint is driven as a joint", "codegen/config.py", "        if names[-1] in mimicking:",
           "        if False:", ("tests/test_pose.py::test_a_mimic_joint_listed_as_a_joint_is_refused_with_the_joint_it_follows",)),
    Mutant("orjson imported with Ctrl-C live", "runtime/outputs.py", "with interrupts.atomic():\n    import orjson",
           "if True:\n    import orjson",
           ("tests/test_outputs.py::test_a_ctrl_c_inside_orjsons_import_waits_for_it_instead_of_crashing_the_process",)),
    Mutant("the CSV's blocks overlap", "runtime/outputs.py", "data[start:start + CSV_BLOCK_ROWS]", "data[start:]",
           ("tests/test_outputs.py::test_the_csv_is_written_in_blocks_that_join_to_the_whole",)),
    # An explicit model and its box (codegen/config.py, runtime/analyses/draws.py)
    Mutant("an explicit model is ignored for the mismatch draw", "codegen/config.py",
           "    if config.model is not None:\n        return np.array(config.model)",
           "    if False:\n        return np.array(config.model)", ("tests/test_modelfile.py",)),
    Mutant("a box may exclude its model value", "codegen/config.py", "            if not lo <= v <= hi:",
           "            if not lo <= hi:", ("tests/test_modelfile.py",)),
    Mutant("a relative box is a fraction of 1, not of the value", "codegen/config.py",
           "half = abs(v) * _percent(t, key, spec)", "half = _percent(t, key, spec)", ("tests/test_modelfile.py",)),
    Mutant("a draw of a box starts at its middle", "runtime/analyses/draws.py",
           "plant[k] = lower[k] + 0.5 * (1.0 + float(f) / box) * (upper[k] - lower[k])",
           "plant[k] = lower[k] + 0.5 * (2.0 + float(f) / box) * (upper[k] - lower[k])", ("tests/test_draws.py",)),
    Mutant("an explicit model's draw moves the model, not the plant", "runtime/analyses/draws.py",
           "    drawn, contact_values = drawn_contact(drawn_plant(config, model_factors, box),",
           "    drawn, contact_values = drawn_contact(config,", ("tests/test_draws.py",)),
    Mutant("the model file is not in a campaign's identity", "runtime/analyses/store.py",
           '((data.get("plant"), "urdf"), (data, "model"))', '((data.get("plant"), "urdf"),)', ("tests/test_store.py",)),
    # Identification (codegen/identification.py, runtime/excitation.py, runtime/identify.py)
    Mutant("the regressor's motor spring pulls the wrong way (2)", "codegen/identification.py",
           "motor = T * ddtheta + F * dtheta + K * (theta - q) - tau", "motor = T * ddtheta + F * dtheta + K * (q - theta) - tau",
           ("tests/test_identification.py",)),
    Mutant("base parameters unscaled the wrong way round", "codegen/identification.py",
           "P[:, dependent] = Kd * scale[independent][:, None] / scale[dependent][None, :]",
           "P[:, dependent] = Kd * scale[dependent][None, :] / scale[independent][:, None]",
           ("tests/test_identification.py",)),
    Mutant("a series ends its period still accelerating", "runtime/excitation.py",
           "b[:, -1] = -(b[:, :-1] * l[:-1]).sum(axis=1) / L", "b[:, -1] = -(b[:, :-1]).sum(axis=1)",
           ("tests/test_excitation.py",)),
    Mutant("a series starts with a jerk", "runtime/excitation.py",
           "a[:, -1] = ((L - 1) ** 2 * s0 - s2) / (L**2 - (L - 1) ** 2)",
           "a[:, -1] = ((L - 1) ** 2 * s0) / (L**2 - (L - 1) ** 2)", ("tests/test_excitation.py",)),
    Mutant("an experiment may touch its surface", "runtime/experiment.py",
           'm["surface_distance_min"], 0.0, "m",', 'm["surface_distance_min"], -1.0, "m",',
           ("tests/test_experiment.py",)),
    Mutant("an experiment counts no clipped torque", "runtime/experiment.py",
           "np.mean(np.abs(log.tau[:, j]) >= torque[j])", "np.mean(np.abs(log.tau[:, j]) > torque[j])",
           ("tests/test_experiment.py",)),
    Mutant("an excitation takes a task beside it", "codegen/config.py", "    if others:\n        t.fail(others[0]",
           "    if False:\n        t.fail(others[0]", ("tests/test_experiment.py",)),
    Mutant("the drive damps the wrong way", "runtime/experiment.py", "self.kd * (dthd - dth)", "self.kd * (dth - dthd)",
           ("tests/test_experiment.py",)),
    Mutant("two processes build one library at once", "runtime/library.py", "    with _building(where):",
           "    with contextlib.nullcontext():", ("tests/test_library.py",)),
    # A model's own link inertials (codegen/functions.py, codegen/spec.py, runtime/design.py, bounds)
    Mutant("the law on the plant's arm", "codegen/functions.py", "out = control_law(model.law_robot,",
           "out = control_law(model.robot,", ("tests/test_functions.py",)),
    Mutant("two models of one arm share a hash", "codegen/spec.py",
           'if fields["model_arm"] is None:  # and before', 'if True:  # and before', ("tests/test_functions.py",)),
    Mutant("bounds' model terms on the plant's arm", "runtime/analyses/bounds.py",
           "Dh, gh = D_and_g(model.law_robot, sp,", "Dh, gh = D_and_g(r, sp,", ("tests/test_bounds.py",)),
    Mutant("the design rule's D on the plant's arm", "runtime/design.py",
           "robot, sigma = config.model_robot, config.chosen_sigma", "robot, sigma = config.robot, config.chosen_sigma",
           ("tests/test_design.py",)),
    Mutant("an inertial override keeps the URDF's mass", "codegen/robots/urdf.py",
           'inertial.find("mass").set("value", repr(float(given.mass)))', "pass", ("tests/test_urdf.py",)),
    Mutant("a quantiser rounds up", "runtime/excitation.py", "x = np.floor(x / sensor.quantum) * sensor.quantum",
           "x = np.ceil(x / sensor.quantum) * sensor.quantum", ("tests/test_excitation.py",)),
    Mutant("identify ignores the sensors' delay", "runtime/identify.py",
           'return {"t": log.t[:end], **{k: v[d:d + end] for k, (v, d) in chans.items()}}',
           'return {"t": log.t[:end], **{k: v[:end] for k, (v, d) in chans.items()}}', ("tests/test_identify.py",)),
    Mutant("the model's fill may be no body", "runtime/identify.py", "    if np.all(body(x) > 0):\n        return pi",
           "    if True:\n        return pi", ("tests/test_identify.py",)),
    # The Cortex-M report (bench/cycles.py)
    Mutant("a branch is taken when it falls through", "bench/cycles.py", "ran[i + 1] != pc + size",
           "ran[i + 1] == pc + size", CYCLES),
    Mutant("no load is pipelined", "bench/cycles.py", 'tally[(cls, words, cls == "memory" and after_memory)]',
           "tally[(cls, words, False)]", CYCLES),
    Mutant("the M4F built with a double-precision FPU", "bench/cycles.py", '"-mfpu=fpv4-sp-d16"', '"-mfpu=fpv5-d16"',
           CYCLES),
    Mutant("the stack is the entry's frame alone", "bench/cycles.py",
           "frame.get(fn, 0) + max(", "frame.get(fn, 0) + 0 * max(", CYCLES),
)


def _run(cmd: list[str], cwd: Path, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _regenerate(scratch: Path) -> subprocess.CompletedProcess:
    # The configs `make generate` commits C for (the Makefile's CONFIGS): the URDF arms build on demand.
    configs = sorted(str(p.relative_to(scratch)) for p in (scratch / "configs").glob("*.toml")
                     if 'robot = "urdf"' not in p.read_text().splitlines())
    gen = _run([sys.executable, "-m", "codegen", "--out", "generated", *configs], scratch)
    if gen.returncode:
        return gen
    return _build(scratch)


def _build(scratch: Path) -> subprocess.CompletedProcess:
    # The gate judges the law, not the optimiser: -O0 compiles the libraries three times
    # faster than the shipped -O3, with the same IEEE arithmetic (no -ffast-math, no
    # contraction under the strict flags). `make test` runs the -O3 build.
    return _run(["make", "-s", "build", "CFLAGS=-O0", *_compiler()], scratch)


def _compiler() -> list[str]:
    """ccache in front of the compiler when it is installed (its cache in the gate's temp dir, main).

    Every mutant in codegen/ changes the model hash in every generated file's banner, and
    make then compiles everything again; ccache hashes the preprocessed source, in which the
    banner comment is gone, so only the files whose code changed compile (a URDF-arm or
    template mutant leaves the CasADi C of every shipped structure as it was).
    """
    if shutil.which("ccache") is None:
        return []
    return [f"CC=ccache {os.environ.get('CC', 'gcc')}"]


def _tests(scratch: Path, tests: tuple[str, ...], first_failure: bool = True) -> subprocess.CompletedProcess:
    return _run([sys.executable, "-m", "pytest", *(["-x"] if first_failure else []), "-q", "-m", "not slow",
                 "-p", "no:cacheprovider", *tests], scratch)


def _failures(proc: subprocess.CompletedProcess) -> list[str]:
    """The node ids pytest's summary names FAILED or ERROR (a module's, for a collection error)."""
    return [ln.split(" ", 1)[1].split(" - ", 1)[0] for ln in proc.stdout.splitlines()
            if ln.startswith(("FAILED ", "ERROR "))]


def _scratch(tmp: Path, k: int) -> Path:
    """A clone of the committed tree that shares this checkout's venv, built."""
    scratch = tmp / f"tree{k}"
    subprocess.run(["git", "clone", "-q", "--local", str(ROOT), str(scratch)], check=True)
    (scratch / ".venv").symlink_to(ROOT / ".venv")
    built = _build(scratch)
    if built.returncode:
        raise RuntimeError(f"the unmutated clone does not build:\n{built.stderr[-2000:]}")
    # The unmutated libraries, put back after each codegen/ mutant instead of compiled again.
    shutil.copytree(scratch / "build", _clean_build(scratch), ignore=shutil.ignore_patterns("cache"))
    return scratch


def _clean_build(scratch: Path) -> Path:
    return scratch.parent / f"{scratch.name}-clean-build"


def _restore_build(scratch: Path) -> None:
    """The unmutated libraries back in ``scratch``'s build/ (copy2 keeps their stamps: a library
    is judged by the source digest it carries, which matches the checked-out C again)."""
    shutil.copytree(_clean_build(scratch), scratch / "build", dirs_exist_ok=True)


def _try(scratch: Path, m: Mutant) -> tuple[str, str, tuple[str, ...]]:
    """Apply ``m`` in ``scratch``, run its tests, restore: ('caught' | 'survived' | 'error', detail,
    the tests that caught it: the failing node, or the whole selection when none is named)."""
    target = scratch / m.path
    text = target.read_text()
    if text.count(m.old) != 1:
        return "error", f"the snippet occurs {text.count(m.old)} times in {m.path}", ()
    target.write_text(text.replace(m.old, m.new))
    try:
        if m.path.startswith("codegen/"):
            regen = _regenerate(scratch)
            if regen.returncode:
                return ("error", "the mutated tree does not build: "
                        f"{(regen.stderr or regen.stdout).strip().splitlines()[-1:]}", ())
        proc = _tests(scratch, m.tests)
        if not proc.returncode:
            return "survived", "", ()
        failed = _failures(proc)[:1]
        return "caught", failed[0][:120] if failed else f"pytest exited {proc.returncode}", tuple(failed) or m.tests
    finally:
        _run(["git", "checkout", "-q", "--", "."], scratch)
        if m.path.startswith("codegen/"):
            _restore_build(scratch)


def main(names: list[str]) -> int:
    chosen = [m for m in MUTANTS if not names or m.name in names]
    if names and len(chosen) != len(names):
        known = {m.name for m in MUTANTS}
        print(f"error: unknown mutant(s) {sorted(set(names) - known)}", file=sys.stderr)
        return 2
    # One scratch clone per worker: a mutant regenerates and rebuilds its clone's C, so two
    # never share one. FJR_MUTANT_JOBS overrides the default of one per core.
    jobs = max(1, min(int(os.environ.get("FJR_MUTANT_JOBS", os.cpu_count() or 1)), len(chosen)))
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mutants-") as tmp:
        os.environ["CCACHE_DIR"] = str(Path(tmp) / "ccache")  # shared by the clones, gone with them
        try:
            with ThreadPoolExecutor(jobs) as pool:
                clones = list(pool.map(lambda k: _scratch(Path(tmp), k), range(jobs)))
        except RuntimeError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(f"{len(chosen)} mutants on {jobs} worker(s) ({time.perf_counter() - start:.0f} s to clone and build)",
              flush=True)
        todo: queue.SimpleQueue = queue.SimpleQueue()
        for item in enumerate(chosen, 1):
            todo.put(item)
        survived, broken, catchers, lock = [], [], {}, threading.Lock()

        def work(scratch: Path) -> None:
            while True:
                try:
                    i, m = todo.get_nowait()
                except queue.Empty:
                    return
                t0 = time.perf_counter()
                verdict, detail, caught_by = _try(scratch, m)
                with lock:
                    (survived if verdict == "survived" else broken if verdict == "error" else []).append(m.name)
                    if verdict == "caught":
                        catchers[m.name] = caught_by
                    label = {"caught": "caught  ", "survived": "SURVIVED", "error": "ERROR"}[verdict]
                    print(f"[{i}/{len(chosen)}] {label} {m.name} ({time.perf_counter() - t0:.0f} s)"
                          f"{': ' + detail if detail else ''}", flush=True)

        with ThreadPoolExecutor(jobs) as pool:
            for f in [pool.submit(work, c) for c in clones]:
                f.result()
        broken += _unmutated_failures(clones, catchers)
        total = len(chosen) - len(broken)
        kills = total - len(survived)
        print(f"{kills} of {total} mutants caught ({kills / max(total, 1):.0%}); "
              f"survived: {survived or 'none'}; list errors: {broken or 'none'}; "
              f"{time.perf_counter() - start:.0f} s")
    return 0 if not survived and not broken else 1


def _unmutated_failures(clones: list[Path], catchers: dict[str, tuple[str, ...]]) -> list[str]:
    """The caught mutants whose catching tests fail on the unmutated tree too: no kill, a list error.

    Only the tests that caught a mutant run again (the node that failed first, dealt out over
    the clones, each once), not every selection: `make test` runs the whole suite, and a
    kill is judged by the test that made it.
    """
    units = sorted({t for tests in catchers.values() for t in tests})
    if not units:
        return []
    t0 = time.perf_counter()
    chunks = [tuple(units[k::len(clones)]) for k in range(len(clones))]
    with ThreadPoolExecutor(len(clones)) as pool:
        runs = list(pool.map(lambda k: _tests(clones[k], chunks[k], first_failure=False), range(len(clones))))
    failing: set[str] = set()
    for chunk, proc in zip(chunks, runs):
        nodes = _failures(proc)
        # A run that stopped without naming a failure (a crash, a timeout) vouches for none of its tests.
        failing |= set(chunk) if proc.returncode and not nodes else {u for u in chunk
                                                                     if any(n == u or n.startswith(u + "::") for n in nodes)}
    wrong = sorted(name for name, tests in catchers.items() if failing & set(tests))
    for name in wrong:
        print(f"ERROR    {name}: the tests that caught it fail without it too: {sorted(failing & set(catchers[name]))}",
              flush=True)
    print(f"the {len(units)} tests that caught the mutants pass unmutated, {len(failing)} excepted "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return wrong


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
