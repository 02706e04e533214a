"""Desired trajectories q^d_alpha(t) with derivatives, and lambda^d(t)."""

from __future__ import annotations

from functools import lru_cache, partial

import numpy as np

from codegen.config import Config, Sinusoid, driver_motion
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
    return np.vstack([qd, dqd, ddqd, lam]).T, guess
