"""An identification experiment as ``simulate`` runs it: a config whose [reference] is an excitation.

The robot (:func:`runtime.excitation.experiment`) follows the exciting trajectory in free
space under its drives' loop. The run's targets are the limits the robot itself has, which
an experiment on it must keep: each joint inside the position range and under the speed its
URDF gives, no motor at [actuators] tau_max (a clipped drive no longer follows the trajectory
the design checked), and the tool off every surface. The ranges ``fjr excite`` makes up for
joints without a URDF limit are its design's, not the robot's, and are not checked. The
log's columns are ``run-excitation``'s, beside the true states, so ``fjr identify`` reads
the run's trajectory.csv as it is.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from codegen.config import Config
from runtime.excitation import (Fourier, Log, experiment_gains, plant_step, read_sensor, robot_limits,
                                surface_distance, torque_limits)
from runtime.verdict import Check


def metrics(config: Config, log: Log, truth: dict[str, np.ndarray]) -> dict[str, float]:
    """Per joint its range and largest speed, its commanded torque's largest size and share of
    samples at the limit, and the tracking error; the tool's closest distance to a surface."""
    q_d = Fourier.of(config.excitation).evaluate(log.t, 0)[0]
    torque = torque_limits(config)
    out: dict[str, float] = {"samples": float(len(log.t))}
    for j in range(config.robot.n):
        q, k = truth["q"][:, j], f"q{j + 1}"
        out.update({f"position_min_{k}": float(q.min()), f"position_max_{k}": float(q.max()),
                    f"speed_max_{k}": float(np.abs(truth["dq"][:, j]).max()),
                    f"tau_max_{j + 1}": float(np.abs(log.tau[:, j]).max()),
                    f"tau_clipped_share_{j + 1}": float(np.mean(np.abs(log.tau[:, j]) >= torque[j])),
                    f"tracking_error_max_{k}": float(np.abs(q - q_d[:, j]).max())})
    out["surface_distance_min"] = float(surface_distance(config, truth["q"]).min())
    return out


def checks(config: Config, m: dict[str, float]) -> list[Check]:
    """The experiment's targets on its :func:`metrics`: the robot's own limits, where it has them."""
    out = []
    lower, upper, speed, torque = robot_limits(config)
    for j in range(config.robot.n):
        k = f"q{j + 1}"
        if np.isfinite(lower[j]):
            out += [Check(f"position_min_{k}", f"{k} min (URDF lower limit)", m[f"position_min_{k}"], lower[j],
                          "rad", above=True),
                    Check(f"position_max_{k}", f"{k} max (URDF upper limit)", m[f"position_max_{k}"], upper[j],
                          "rad")]
        if np.isfinite(speed[j]):
            out.append(Check(f"speed_max_{k}", f"speed {k}' max (URDF)", m[f"speed_max_{k}"], speed[j], "rad/s"))
    for j, limit in enumerate(torque):
        if np.isfinite(limit):
            out.append(Check(f"tau_clipped_share_{j + 1}", f"tau{j + 1} at its limit, share", m[f"tau_clipped_share_{j + 1}"],
                             0.0, "%"))
    out.append(Check("surface_distance_min", "tool off its surfaces, min", m["surface_distance_min"], 0.0, "m",
                     above=True))
    return out


def columns(log: Log, truth: dict[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """The log's columns (what the sensors read, the commanded torque), then the true states."""
    cols = log.columns()
    for name in ("q", "dq", "theta", "dtheta"):
        cols += [(f"{name}{i + 1}", truth[name][:, i]) for i in range(truth[name].shape[1])]
    return cols


def write_table(cols: list[tuple[str, np.ndarray]], path: Path, every: int = 1, digits: int | None = None) -> None:
    """``cols`` as CSV (with ``digits`` significant digits; all 17 by default) or, for a path
    ending .npz, one array per column; every ``every``-th row."""
    if path.suffix == ".npz":
        with open(path, "wb") as f:
            np.savez(f, **{k: v[::every] for k, v in cols})
        return
    np.savetxt(path, np.column_stack([c[::every] for _, c in cols]), delimiter=",",
               header=",".join(k for k, _ in cols), comments="", fmt=f"%.{digits or 17}g")


class Drive:
    """The experiment's drives as a controller for the real-time loop (:func:`runtime.realtime.run`):
    each cycle, the PD of :func:`runtime.excitation.experiment_gains` on what the sensors read,
    its rates a difference of the readings filtered at the [estimator] bandwidth (a drive's own
    velocity estimate; unfiltered without one), clipped to [actuators] tau_max. A reference row
    is [q^d, q'^d, theta^d, theta'^d, tau_ff] (:func:`runtime.excitation.setpoints`)."""

    def __init__(self, config: Config, p_plant: np.ndarray):
        n, h = config.robot.n, config.simulation.control_period
        self.n, self.h = n, h
        self.kp, self.kd, self.kq, self.kqd = experiment_gains(config, p_plant)
        self.tmax = torque_limits(config)
        bandwidth = config.estimator.omega if config.estimator is not None else np.inf
        self.alpha = 1.0 - np.exp(-bandwidth * h)  # the filter's step: 1 without one
        self.tau = np.zeros(n)
        self.rate = np.zeros(2 * n)
        self.last: np.ndarray | None = None

    def step(self, meas: np.ndarray, ref: np.ndarray) -> np.ndarray:
        n = self.n
        if self.last is None:
            self.last = meas.copy()  # it starts at rest
        self.rate += self.alpha * ((meas - self.last) / self.h - self.rate)
        self.last[:] = meas
        q, th, dq, dth = meas[:n], meas[n:], self.rate[:n], self.rate[n:]
        qd, dqd, thd, dthd, tff = (ref[k * n:(k + 1) * n] for k in range(5))
        goal = thd + self.kq * (qd - q) + self.kqd * (dqd - dq)
        np.clip(tff + self.kp * (goal - th) + self.kd * (dthd - dth), -self.tmax, self.tmax, out=self.tau)
        return self.tau


class ExperimentRobot:
    """The config's true plant in free space for the real-time loop: ``read`` gives what its q and
    theta sensors read (quantised, noisy, late, as :func:`runtime.excitation.read_sensor`), ``write``
    applies tau and the drives' own noise over one control period. Each cycle is logged."""

    def __init__(self, config: Config, x0: np.ndarray, p_plant: np.ndarray, cycles: int, seed: int):
        n, m = config.robot.n, config.robot.m
        self.config, self.n, self.p = config, n, p_plant
        self.step = plant_step(config.robot, config.simulation.substeps, config.simulation.control_period)
        self.rng = np.random.default_rng(seed)
        self.noise = self.rng.normal(size=(cycles, n)) * np.array(config.excitation.torque_noise)
        self.x = np.array(x0, dtype=float)
        # Each read now, and delayed here: a buffer per sensor holds its last delay + 1 readings.
        self.sensors = tuple(dataclasses.replace(s, delay=0) for s in (config.sensors.q, config.sensors.theta,
                                                                       config.sensors.lam))
        delays = (config.sensors.q.delay, config.sensors.theta.delay, config.sensors.lam.delay)
        self.delayed = [np.zeros((d + 1, k)) for d, k in zip(delays, (n, n, m))]
        self.X, self.read_rows = np.zeros((cycles, 4 * n)), np.zeros((cycles, 2 * n + m))
        self.tau = np.zeros((cycles, n))
        self.k = 0

    def read(self) -> np.ndarray:
        n, k = self.n, self.k
        self.X[k] = self.x
        rows = []
        for buffer, sensor, true in zip(self.delayed, self.sensors, (self.x[:n], self.x[2 * n:3 * n],
                                                                    np.zeros(self.delayed[2].shape[1]))):
            now = read_sensor(true[None, :], sensor, self.rng)[0]
            if k == 0:
                buffer[:] = now  # the first reading held before, as read_sensor's
            buffer[1:], buffer[0] = buffer[:-1].copy(), now
            rows.append(buffer[-1])
        self.read_rows[k] = np.concatenate(rows)
        return self.read_rows[k, :2 * n].copy()

    def write(self, tau: np.ndarray) -> None:
        self.tau[self.k] = tau
        self.x = np.array(self.step(self.x, tau + self.noise[self.k], self.p)).ravel()
        self.k += 1

    def log(self) -> tuple[Log, dict[str, np.ndarray]]:
        """The cycles run so far: the log and the true states, as :func:`runtime.excitation.run`'s."""
        n, k = self.n, self.k
        X, r = self.X[:k], self.read_rows[:k]
        truth = dict(q=X[:, :n], dq=X[:, n:2 * n], theta=X[:, 2 * n:3 * n], dtheta=X[:, 3 * n:])
        t = np.arange(k) * self.config.simulation.control_period
        return Log(t, r[:, :n], r[:, n:2 * n], r[:, 2 * n:], self.tau[:k]), truth
