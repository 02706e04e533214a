"""The true plant as a MuJoCo model (MJCF), built from a config: MuJoCo's own dynamics, integrator
and contact solver as a second opinion on the generated controller.

The flexible joint of (1)-(2) is two hinges: the link joint ``q_j`` (with the link friction c_j as
joint damping) and a motor rotor ``theta_j`` on a body of its own (the motor inertia T_j as
armature, the motor friction F_j as damping), coupled by a fixed tendon theta_j - q_j of
stiffness K_j, whose spring gives -K_j (theta_j - q_j) on the rotor and +K_j (theta_j - q_j) on
the link. The motor torque is a ``motor`` actuator on the rotor. The rotor's kinetic energy is
T_j theta_j'^2 / 2 alone, as in Spong's reduced model, which (1)-(2) are. Gravity is along -z;
qpos is [q_1..q_n, theta_1..theta_n].

Planar chains and the paper arm swing about y in the x-z plane, angles from the upward
vertical as in Fig. 3. A line surface n.p = offset is a plane geom whose normal points to the
free side (phi < 0), touched by a small sphere at the tip.

Contact, from the config's ``[plant.wall]`` / ``[plant.surfaces]`` keys (:func:`spring`, :func:`solref`):

- MuJoCo's soft contact takes a reference acceleration a_ref = -b v - d k r of the penetration r
  (< 0 inside) and its rate v, with impedance d (``solimp``), and a regulariser
  R = (1 - d) / d * A0, A0 the contact's diagonal inverse inertia at the model's reference pose
  (``efc_diagA``); it reads ``solref = (s0, s1) < 0`` as k = -s0 / d^2 and b = -s1 / d. Its normal
  force is f = (a_ref - a0) / (A + R), A the exact inverse inertia and a0 the acceleration
  without contact. With d = 0.001, R is some 200 to 1,000 times A, and f is a spring-damper
  K r + B v with K = d k / R and B = b / R, within A / R dynamically and exactly at rest. So a
  compliant surface of ``stiffness`` K (N/m) and ``damping`` B (N s/m) is
  ``solref = (-K (1 - d) A0, -B (1 - d) A0)``; Hunt-Crossley damping (B times the depth) is taken
  at the static depth lambda^d(0) / K, where the task spends its time.
- A rigid surface is the stiffest such spring MuJoCo's RK4 step h resolves: the tip's normal mode
  at omega = 0.5 / h on the tip's normal mass at the start, critically damped. MuJoCo's
  time-constant form with d near 1 makes the contact force follow the accelerations instead; at
  a time constant of 2 to 100 steps it lets the three-link task's tool bounce off its wall.
- Coulomb friction ``mu`` is MuJoCo's sliding friction on an elliptic cone (``condim = 3``); a
  frictionless surface has ``condim = 1``. Stribeck, viscous and the smoothed sign have no MuJoCo
  counterpart: MuJoCo's friction is a soft constraint of its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np

from codegen.config import Config, SurfaceContact
from runtime.errors import InputError

TIP_RADIUS = 0.005  # m: the sphere at the tip that touches a surface
IMPEDANCE = 0.001  # d of every surface's solimp, constant over the penetration: a spring-damper (see above)
RIGID_OMEGA_H = 0.5  # a rigid surface: the normal mode's frequency times the step, damped critically
ROTOR_INERTIA = 1e-9  # kg m^2 on a rotor's body (MuJoCo needs one); the armature is T_j less it
ROTOR_MASS = 1e-6  # kg, on the rotor's axis


class UnsupportedPlant(InputError):
    """A config MuJoCo's model here cannot express (the message names the key, and why)."""


def require_mujoco():
    """The ``mujoco`` package, or one line saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise InputError("the MuJoCo plant needs the mujoco package: pip install 'fjr-codegen[mujoco]'") from None
    return mujoco


@dataclass(frozen=True)
class Link:
    m: float
    l: float  # noqa: E741 (the paper's symbol)
    lc: float
    i: float
    c: float


@dataclass(frozen=True)
class Drive:
    k: float
    t: float
    f: float


@dataclass(frozen=True)
class Line:
    """The surface n.p = offset, n = (cos angle, sin angle) in (x, z)."""

    angle: float
    offset: float
    contact: SurfaceContact


@dataclass(frozen=True)
class Chain:
    """A planar chain's true parameters, as MJCF needs them."""

    links: tuple[Link, ...]
    drives: tuple[Drive, ...]
    g: float
    surfaces: tuple[Line, ...]


def chain(config: Config, p_plant: Sequence[float] | None = None) -> Chain:
    """The paper arm's or a planar chain's parameters from ``p_plant`` (default the config's plant).

    Raises
    ------
    UnsupportedPlant
        For a URDF arm, or a surface that is not a line (a circle's inside or an orientation).
    """
    v = dict(zip(config.robot.param_names, config.plant if p_plant is None else p_plant))
    n = config.robot.n
    contact = config.contact or tuple(SurfaceContact() for _ in range(config.robot.m))
    if config.robot.name == "paper_two_link":
        links = tuple(Link(v[f"m{j}"], v[f"l{j}"], v[f"lc{j}"], v[f"i{j}"], v[f"c{j + 4}"]) for j in (1, 2))
        return Chain(links, tuple(Drive(v[f"k{j}"], v[f"t{j}"], v[f"f{j}"]) for j in (1, 2)), v["g"],
                     (Line(0.0, v["a"], contact[0]),))
    if config.robot.name != "planar":
        raise UnsupportedPlant(f"robot = {config.robot.name!r}: the MuJoCo plant is built for the paper arm and "
                               "planar chains")
    surfaces = []
    for k, name in enumerate(config.surfaces, 1):
        if name != "line":
            raise UnsupportedPlant(f"[plant] surfaces[{k - 1}] is a {name!r}: the MuJoCo plant has line surfaces "
                                   "only (a circle's inside and a held orientation are no MuJoCo geom)")
        surfaces.append(Line(v[f"s{k}_angle"], v[f"s{k}_offset"], contact[k - 1]))
    links = tuple(Link(*(v[f"{p}{j}"] for p in ("m", "l", "lc", "i", "c"))) for j in range(1, n + 1))
    drives = tuple(Drive(*(v[f"{p}{j}"] for p in ("k", "t", "f"))) for j in range(1, n + 1))
    return Chain(links, drives, v["g"], tuple(surfaces))


def spring(surface: SurfaceContact, timestep: float, mass: float, depth: float) -> tuple[float, float]:
    """The normal stiffness (N/m) and damping (N s/m) MuJoCo's contact of ``surface`` is given: a
    compliant surface's own (Hunt-Crossley's at the static ``depth``); a rigid one's, the stiffest
    spring the step resolves, critically damped, on the tip's normal ``mass`` (kg) at the start."""
    if surface.compliant:
        return surface.stiffness, surface.damping * depth if surface.hunt_crossley else surface.damping
    omega = RIGID_OMEGA_H / timestep
    return mass * omega**2, 2.0 * mass * omega


def solref(stiffness: float, damping: float, diag_approx: float) -> tuple[float, float]:
    """MuJoCo's direct solref for a normal force of ``stiffness`` (N/m) and ``damping`` (N s/m):
    (-K (1 - d) A0, -B (1 - d) A0), see the module's text."""
    return -stiffness * (1.0 - IMPEDANCE) * diag_approx, -damping * (1.0 - IMPEDANCE) * diag_approx


@dataclass(frozen=True)
class Model:
    """A config's MJCF and what its contacts are: per surface the normal stiffness at rest (N/m)
    and the depth of the start's lambda^d(0) at it (m)."""

    xml: str
    stiffness: tuple[float, ...]
    depth: tuple[float, ...]


def _f(x: float) -> str:
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def xml(c: Chain, timestep: float, name: str, solrefs: Sequence[tuple[float, float]] | None = None) -> str:
    """The MJCF of chain ``c``; ``solrefs`` per surface (None: rigid ones, for a first compile)."""
    n = len(c.links)
    lines = [f"<mujoco model={quoteattr(name)}>",
             '  <compiler angle="radian" autolimits="true"/>',
             f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-c.g)}" integrator="RK4" cone="elliptic"/>',
             "  <worldbody>"]
    indent = "    "
    for j, link in enumerate(c.links, 1):
        pos = "0 0 0" if j == 1 else f"0 0 {_f(c.links[j - 2].l)}"
        lines += [f'{indent}<body name="link{j}" pos="{pos}">',
                  f'{indent}  <joint name="q{j}" type="hinge" axis="0 1 0" damping="{_f(link.c)}"/>',
                  f'{indent}  <inertial pos="0 0 {_f(link.lc)}" mass="{_f(link.m)}" '
                  f'diaginertia="{_vec(link.i, link.i, link.i)}"/>',
                  f'{indent}  <geom type="capsule" fromto="0 0 0 0 0 {_f(link.l)}" size="0.02" mass="0" '
                  'contype="0" conaffinity="0"/>']
        indent += "  "
    last = c.links[-1].l
    lines += [f'{indent}<site name="tip" pos="0 0 {_f(last)}"/>',
              f'{indent}<geom name="tool" type="sphere" pos="0 0 {_f(last)}" size="{_f(TIP_RADIUS)}" mass="0" '
              'contype="1" conaffinity="0" condim="1"/>']
    for j in range(n, 0, -1):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    for j, drive in enumerate(c.drives, 1):
        lines += [f'    <body name="rotor{j}" pos="0 {_f(-0.1 * j)} 0">',
                  f'      <joint name="theta{j}" type="hinge" axis="0 1 0" armature="{_f(drive.t - ROTOR_INERTIA)}" '
                  f'damping="{_f(drive.f)}"/>',
                  f'      <inertial pos="0 0 0" mass="{_f(ROTOR_MASS)}" '
                  f'diaginertia="{_vec(ROTOR_INERTIA, ROTOR_INERTIA, ROTOR_INERTIA)}"/>',
                  "    </body>"]
    for k, s in enumerate(c.surfaces, 1):
        normal = np.array([np.cos(s.angle), 0.0, np.sin(s.angle)])
        ref = solrefs[k - 1] if solrefs is not None else (0.02, 1.0)  # MuJoCo's default, for the first compile
        d = IMPEDANCE
        friction = f'condim="3" friction="{_f(s.contact.mu)} 0.005 0.0001"' if s.contact.mu > 0 else 'condim="1"'
        # The plane through n.p = offset + the tip's radius: the sphere's centre, the tip, touches at n.p = offset.
        # Its priority makes its contact parameters the contact's (MuJoCo would otherwise mix the tool's in).
        lines.append(f'    <geom name="surface{k}" type="plane" size="5 5 0.1" pos="{_vec(*((s.offset + TIP_RADIUS) * normal))}" '
                     f'zaxis="{_vec(*-normal)}" contype="0" conaffinity="1" priority="1" {friction} solref="{_vec(*ref)}" '
                     f'solimp="{_vec(d, d, 0.001, 0.5, 2)}"/>')
    lines.append("  </worldbody>")
    lines.append("  <tendon>")
    for j, drive in enumerate(c.drives, 1):
        lines += [f'    <fixed name="spring{j}" stiffness="{_f(drive.k)}" springlength="0">',
                  f'      <joint joint="theta{j}" coef="1"/>', f'      <joint joint="q{j}" coef="-1"/>', "    </fixed>"]
    lines.append("  </tendon>")
    lines.append("  <actuator>")
    lines += [f'    <motor name="tau{j}" joint="theta{j}" gear="1"/>' for j in range(1, n + 1)]
    lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


def normal_mass(model, q0: Sequence[float], normals: np.ndarray) -> np.ndarray:
    """1 / (n J M^-1 J^T n) of the tip along each surface's normal at the link angles ``q0``, by
    MuJoCo's own J and M (the rotors' rows of J are zero)."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:len(q0)] = q0
    mujoco.mj_forward(model, data)
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip"))
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    jn = normals @ jac
    return 1.0 / np.einsum("ij,ij->i", jn, np.linalg.solve(M, jn.T).T)


def build(config: Config, q0: Sequence[float], p_plant: Sequence[float] | None = None) -> Model:
    """The config's true plant as MJCF, its compliant surfaces' solref mapped from N/m (Hunt-Crossley
    damping taken at the static depth of lambda^d(0)), a rigid surface's spring set on the tip's
    normal mass at the link angles ``q0`` (the start's)."""
    mujoco = require_mujoco()

    c = chain(config, p_plant)
    sim = config.simulation
    h = sim.control_period / sim.substeps
    name = config.path.stem
    first = mujoco.MjModel.from_xml_string(xml(c, h, name))
    tool = mujoco.mj_name2id(first, mujoco.mjtObj.mjOBJ_BODY, f"link{len(c.links)}")
    # The contact's diagonal inverse inertia: the tool body's translational weight at the reference
    # pose (a plane is the world's, of weight 0), as MuJoCo's efc_diagA takes it.
    diag_approx = float(first.body_invweight0[tool, 0])
    mass = normal_mass(first, q0, np.array([[np.cos(s.angle), 0.0, np.sin(s.angle)] for s in c.surfaces]))
    # Hunt-Crossley's damping is taken at the static depth, which its stiffness alone sets.
    k = tuple(spring(s.contact, h, mass[i], 0.0)[0] for i, s in enumerate(c.surfaces))
    depth = tuple(p.value[0] / ki for p, ki in zip(config.lambda_d, k))
    springs = [spring(s.contact, h, mass[i], depth[i]) for i, s in enumerate(c.surfaces)]
    refs = [solref(ks, bs, diag_approx) for ks, bs in springs]
    return Model(xml(c, h, name, refs), k, depth)
