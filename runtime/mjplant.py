"""MuJoCo as the true plant: ``simulate --plant mujoco``.

The controller is the generated ``P_step``, once per control period, as on a robot. Between
two steps the config's sensors and actuators are the generated ``P_sense`` and ``P_actuate``
(the same code as ``P_simulate``'s, on MuJoCo's state instead of the library's plant), and
MuJoCo advances its model of the plant (:mod:`runtime.mjcf`) by ``substeps`` steps of its RK4
integrator with the applied torque held. The true lambda is MuJoCo's contact normal force; phi is
the surface's own function of MuJoCo's q.

A run is a :class:`runtime.loop.SimulationResult` like ``simulate``'s, so the metrics, the
verdict, the CSV and the figure are the same code. The loop is Python: one ``P_step``, one
``P_sense``, one ``P_actuate`` and ``substeps`` ``mj_step`` per sample (``make bench`` times it).
"""

from __future__ import annotations

import ctypes
import dataclasses
from typing import Callable

import numpy as np

from codegen.config import Config
from codegen.status import Status
from runtime import interrupts, mjcf
from runtime.controller import Controller
from runtime.errors import ControllerFault
from runtime.library import Library, load
from runtime.loop import SimulationInterrupted, SimulationResult, initial_controller_state, run_start, start_metrics
from runtime.realtime import SimulatedRobot
from runtime.resolve import resolve

PROGRESS_EVERY = 2000  # samples between progress calls


class MujocoPlant:
    """A MuJoCo model of the config's plant, with its state in the library's layout
    [q; q'; theta; theta'], the normal force on each surface and each surface's phi at the tip."""

    def __init__(self, model, desc: mjcf.Chain | mjcf.ArmPlant):
        mujoco = mjcf.require_mujoco()
        self._mj = mujoco
        # MuJoCo's own warnings (an unstable step, which it answers by resetting the state) would go to
        # MUJOCO_LOG.TXT in the working directory; the warning counters below say it instead.
        mujoco.set_mju_user_warning(lambda message: None)
        self._bad = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                      mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)]
        self.model = model
        self.data = mujoco.MjData(self.model)
        self.n, self.m = len(desc.joints), len(desc.surfaces)
        links, rotors = (mjcf.joint_ids(model, names) for names in
                         (desc.joints, [f"theta{j}" for j in range(1, self.n + 1)]))
        self._q, self._theta = model.jnt_qposadr[links], model.jnt_qposadr[rotors]
        self._dq, self._dtheta = model.jnt_dofadr[links], model.jnt_dofadr[rotors]
        # phi_k = n_k . tip - offset_k, with MuJoCo's tip.
        self._normals = np.array([s.normal for s in desc.surfaces])
        self._offsets = np.array([s.offset for s in desc.surfaces])
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tip")
        self._tool = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "tool")
        self._surfaces = {mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"surface{k}"): k - 1
                          for k in range(1, self.m + 1)}
        self._f6 = np.zeros(6)

    def set_state(self, x: np.ndarray) -> None:
        n, d = self.n, self.data
        d.qpos[self._q], d.qvel[self._dq], d.qpos[self._theta], d.qvel[self._dtheta] = \
            x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        self._mj.mj_forward(self.model, d)

    def state(self, out: np.ndarray) -> None:
        n, d = self.n, self.data
        out[:n], out[n:2 * n] = d.qpos[self._q], d.qvel[self._dq]
        out[2 * n:3 * n], out[3 * n:4 * n] = d.qpos[self._theta], d.qvel[self._dtheta]

    @property
    def diverged(self) -> bool:
        """Whether MuJoCo found a NaN, an infinity or a huge value in its state (and reset it)."""
        return any(self.data.warning[w].number for w in self._bad)

    def phi(self, out: np.ndarray) -> None:
        """Each surface's phi at MuJoCo's tip (m, > 0 into the surface)."""
        out[:] = self._normals @ self.data.site_xpos[self._site] - self._offsets

    def normal_forces(self, out: np.ndarray) -> None:
        """Each surface's normal force on the tool (N, a push > 0) at the current state."""
        out[:] = 0.0
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            other = c.geom2 if c.geom1 == self._tool else c.geom1 if c.geom2 == self._tool else -1
            k = self._surfaces.get(int(other))
            if k is not None:
                self._mj.mj_contactForce(self.model, d, i, self._f6)
                out[k] += self._f6[0]

    def step(self, applied: np.ndarray, substeps: int) -> None:
        """``substeps`` MuJoCo steps with the motor torques ``applied`` held; then the contacts at the new state."""
        self.data.ctrl[:] = applied
        for _ in range(substeps):
            self._mj.mj_step(self.model, self.data)
        self._mj.mj_forward(self.model, self.data)


class MujocoRobot(SimulatedRobot):
    """:class:`runtime.realtime.SimulatedRobot` with MuJoCo's plant: the logging, the status and
    the result are the parent's; the truth is MuJoCo's, seen through ``P_sense`` and driven
    through ``P_actuate``."""

    def __init__(self, config: Config, lib: Library, resolved, controller: Controller, x0: np.ndarray,
                 reference: np.ndarray, seed: int, plant: MujocoPlant, depth: tuple[float, ...] | None):
        super().__init__(config, lib, resolved, controller, x0, reference, seed)
        self.plant, self._seed, self._depth = plant, seed, None if depth is None else np.array(depth)
        self._lambda = np.zeros(config.robot.m)
        self._period = config.simulation.control_period
        f = lib._lib
        self._sense, self._actuate = getattr(f, f"{lib.name}_sense"), getattr(f, f"{lib.name}_actuate")
        vp = ctypes.c_void_p
        self._sense.argtypes = [ctypes.c_longlong, ctypes.c_ulonglong, vp, vp, vp, vp, ctypes.POINTER(ctypes.c_int)]
        self._sense.restype = ctypes.c_int
        self._actuate.argtypes = [ctypes.c_double, ctypes.c_int, vp, vp, vp, vp]
        self._actuate.restype = None
        self._ptr = {k: a.ctypes.data for k, a in (("truth", self.truth), ("hw", self.hw), ("meas", self.meas),
                                                  ("p_hw", resolved.p_hw), ("applied", self.applied))}
        self._first_ref = ctypes.pointer(self.first)
        plant.set_state(x0)

    def _plant_read(self) -> int:
        n_x = self.x.size
        self.plant.state(self.x)
        self.plant.normal_forces(self._lambda)
        self.truth[:n_x] = self.x
        self.truth[n_x:] = self._lambda
        self.plant.phi(self.phi)
        p = self._ptr
        status = self._sense(self.k, self._seed, p["truth"], p["hw"], p["p_hw"], p["meas"], self._first_ref)
        if self.plant.diverged or not np.all(np.isfinite(self.x)):
            return status | int(Status.NONFINITE_INPUT)
        return status | (int(Status.CONTACT_LOST) if np.any(self._lambda <= 0.0) else 0)

    def _start_metrics(self) -> dict[str, float]:
        """Off MuJoCo's static depth, not the library's compliant one."""
        return start_metrics(self.config, self.lib, self.res.p_plant, self.x0, self.reference[0], self._depth)

    def _plant_write(self, tau: np.ndarray) -> None:
        p = self._ptr
        self._actuate(self._period, self.first.value, tau.ctypes.data, p["hw"], p["p_hw"], p["applied"])
        self.plant.step(self.applied, self._substeps)


def start(config: Config, lib: Library) -> tuple[np.ndarray, np.ndarray, mjcf.Model]:
    """The reference rows, the plant's start and the MJCF: as ``simulate``'s (:func:`runtime.loop.run_start`),
    but a start on its surface pressed to the depth that gives lambda^d(0) at MuJoCo's stiffness."""
    p_plant = np.array(config.plant, dtype=float)
    _, reference, x0 = run_start(config, lib, p_plant)
    model = mjcf.build(config, x0[:config.robot.n])
    if config.approach is None:
        x0 = run_start(config, lib, p_plant, np.zeros(1), penetration=np.array(model.depth))[2]
    return reference, x0, model


def simulate(config: Config, lib: Library | None = None, progress: Callable[[int, int], None] | None = None,
             decimate: int = 1) -> SimulationResult:
    """The config's task with MuJoCo as the true plant (the MJCF of :func:`runtime.mjcf.build`).

    ``decimate`` keeps every N-th sample and the last in the result; its metrics use every sample.

    Raises
    ------
    ControllerFault
        On a fatal status, with the samples run so far in its ``result``.
    SimulationInterrupted
        On Ctrl-C, with the samples run so far.
    runtime.mjcf.UnsupportedPlant
        For a robot or a surface the MuJoCo model does not express.
    """
    mjcf.describe(config)  # refused before any work
    mjcf.require_mujoco()
    lib = lib or load(config.structure)
    p_plant = np.array(config.plant, dtype=float)
    reference, x0, model = start(config, lib)
    res = resolve(config, lib, x0[:config.robot.n])
    controller = Controller(lib, res.p_model, res.p_ctrl)
    controller.state[:] = initial_controller_state(config, lib, x0, p_plant)
    robot = MujocoRobot(config, lib, res, controller, x0, reference, config.sensors.seed,
                        MujocoPlant(model.model, mjcf.describe(config)), model.depth)
    n = len(reference)
    with interrupts.deferred() as stop:
        try:
            for k in range(n):
                robot.write(controller.step(robot.read(), reference[k]))
                if progress and (k + 1) % PROGRESS_EVERY == 0:
                    progress(k + 1, n)
                if stop.requested:
                    raise SimulationInterrupted(robot.result())
        except ControllerFault as fault:
            fault.result = _kept(robot.result(), decimate)
            raise
    if progress:
        progress(n, n)
    return _kept(robot.result(), decimate)


def _kept(result: SimulationResult, decimate: int) -> SimulationResult:
    """Every ``decimate``-th sample and the last, the metrics of all of them."""
    if decimate == 1 or not len(result.t):
        return result
    keep = np.arange(len(result.t)) % decimate == 0
    keep[-1] = True
    return dataclasses.replace(result, t=result.t[keep], signals={k: v[keep] for k, v in result.signals.items()},
                               row_status=result.row_status[keep], metrics=dict(result.metrics))
