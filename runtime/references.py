"""Desired trajectories q^d_alpha(t) with derivatives, and lambda^d(t)."""

from __future__ import annotations

from functools import lru_cache, partial

import casadi as ca
import numpy as np

from codegen.config import Config, Sinusoid, driver_motion
from codegen.dynamics import constraint_jacobian
from codegen.motion import desired_motion
from codegen.robot import Robot


@lru_cache(maxsize=4)
def _motion_on_plant(robot: Robot, plant: tuple[float, ...], q_d: tuple[Sinusoid, ...],
                     guess: tuple[float, ...], t_bytes: bytes) -> tuple[np.ndarray, ...]:
    """The desired motion, computed once per process for the same config and times: it
    depends on neither the model draw nor the controller, and a sweep reuses it every draw."""
    motion = desired_motion(robot, np.array(plant), tuple(s.joint for s in q_d), partial(driver_motion, q_d),
                            guess, np.frombuffer(t_bytes))
    for a in motion:
        a.setflags(write=False)
    return motion


def reference_array(config: Config, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows [qd (alpha); dqd; ddqd; lambda_d] at the sample times ``t``, and a start guess for q_sigma.

    When the reference names the alpha joints, q^d is a sinusoid per joint and its
    derivatives are exact. When ``sigma = "auto"`` chose alpha joints the reference
    does not name, their q^d, q'^d and q''^d come from the desired motion on the
    contact surface of the config's [plant] parameters
    (:func:`codegen.motion.desired_motion`): the nominal geometry the driving
    references were designed on, and the motion ``select-joints`` scored. A
    model draw 10 % off in link lengths and wall offset often cannot reach the
    nominal motion's surface at all. lambda^d is piecewise linear (its
    derivatives are not needed by the control law).
    """
    a, s = list(config.alpha), list(config.sigma)
    if config.drivers == config.alpha:
        qd, dqd, ddqd = config.driver_motion(t)
        guess = np.array(config.q_sigma_guess)
    else:
        q, dq, ddq = _motion_on_plant(config.robot, config.plant, config.q_d, config.q_sigma_guess,
                                      np.asarray(t, dtype=float).tobytes())
        qd, dqd, ddqd = q[:, a].T, dq[:, a].T, ddq[:, a].T
        guess = q[0, s]
    lam = np.array([np.interp(t, p.t, p.value) for p in config.lambda_d])
    rows = np.vstack([qd, dqd, ddqd, lam]).T
    if config.approach is not None:
        rows = np.hstack([rows, free_space_reference(config, t)])
    return rows, guess


def free_space_reference(config: Config, t: np.ndarray) -> np.ndarray:
    """Rows [qf; dqf; ddqf] of all n joints for a task that approaches its surface from free space.

    The desired motion on the surface (:func:`codegen.motion.desired_motion`, the [plant]
    geometry) moved off it by s(t) = distance - (the :func:`approach_profile` from hold on)
    along :func:`away_from_surface`, which changes every phi by -s to first order: the tool
    follows the task's motion ``distance`` off the surface while the free-space law starts,
    then closes in at ``speed`` along the normal, and s < 0 aims past it, until the contact
    detector hands over to the constrained law. The tool touches down where the task's
    motion is at that moment, moving as it moves, so the constrained law takes over with
    next to no error to fade out, and a rubbing surface meets the tool already sliding.
    """
    a = config.approach
    t = np.asarray(t, dtype=float)
    q, dq, ddq = _motion_on_plant(config.robot, config.plant, config.q_d, config.q_sigma_guess, t.tobytes())
    # The direction turns with the pose: its rates by forward-mode AD along the motion, exact and
    # sample by sample, so a reference does not depend on how many samples were asked for.
    f = _normal_motion(config.robot).map(len(t))
    away, d_away, dd_away = (np.array(v).T for v in f(q.T, dq.T, ddq.T, np.array(config.plant)))
    travelled, speed, accel = approach_profile(t - a.hold, a.speed, APPROACH_RAMP)
    s, ds, dds = (a.distance - travelled)[:, None], -speed[:, None], -accel[:, None]
    return np.hstack([q + s * away, dq + ds * away + s * d_away,
                      ddq + dds * away + 2 * ds * d_away + s * dd_away])


@lru_cache(maxsize=8)
def _normal_motion(robot: Robot) -> ca.Function:
    """(q, q', q'', p) -> the :func:`away_from_surface` direction at q and its first two time
    rates along the motion (q, q', q'')."""
    q, dq, ddq = (ca.SX.sym(k, robot.n) for k in ("q", "dq", "ddq"))
    p = ca.SX.sym("p", robot.n_p)
    direction = ca.pinv(ca.jacobian(robot.contact_point(q, p), q)) @ robot.surface_normals(q, p)
    away = direction @ ca.solve(constraint_jacobian(robot, q, p).T @ direction, -ca.DM.ones(robot.m))
    d_away = ca.jtimes(away, q, dq)
    dd_away = ca.jtimes(d_away, ca.vertcat(q, dq), ca.vertcat(dq, ddq))
    return ca.Function("normal_motion", [q, dq, ddq, p], [away, d_away, dd_away])


def away_from_surface(robot: Robot, q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """dq that moves the contact point straight out along the surfaces' normals, scaled so that
    every phi changes by -1: dq = J_p^+ N c with J^T J_p^+ N c = -1 (N the normals, d x m).
    Moving along it changes the tool's distance to the surfaces, not its place along them."""
    zero = np.zeros(robot.n)
    return np.array(_normal_motion(robot)(q, zero, zero, p)[0]).ravel()


# s over which the approach speeds up, as a quintic smoothstep: the reference's velocity is C2,
# so the free-space law meets no step in e2 (a step of 5 mm/s gave a 40 N m spike on the paper arm).
APPROACH_RAMP = 0.5


def approach_profile(tau: np.ndarray, speed: float, ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance, speed and acceleration at time ``tau`` after the start of an approach at ``speed``
    reached over ``ramp`` seconds by the smoothstep S(x) = 10 x^3 - 15 x^4 + 6 x^5 (0 before it)."""
    x = np.clip(tau / ramp, 0.0, 1.0)
    travelled = speed * ramp * (2.5 * x**4 - 3 * x**5 + x**6) + speed * np.maximum(tau - ramp, 0.0)
    return (travelled, speed * (10 * x**3 - 15 * x**4 + 6 * x**5),
            speed / ramp * 30 * x**2 * (1 - x) ** 2)
