"""The true plant as a MuJoCo model (MJCF), built from a config: MuJoCo's own dynamics, integrator
and contact solver as a second opinion on the generated controller.

The flexible joint of (1)-(2) is two hinges: the link joint ``q_j`` (with the link friction c_j as
joint damping) and a motor rotor ``theta_j`` on a body of its own (the motor inertia T_j as
armature, the motor friction F_j as damping), coupled by a fixed tendon theta_j - q_j of
stiffness K_j, whose spring gives -K_j (theta_j - q_j) on the rotor and +K_j (theta_j - q_j) on
the link. The motor torque is a ``motor`` actuator on the rotor. The rotor's kinetic energy is
T_j theta_j'^2 / 2 alone, as in Spong's reduced model, which (1)-(2) are. Gravity is along -z.

Planar chains and the paper arm swing about y in the x-z plane, angles from the upward
vertical as in Fig. 3. A URDF arm's links are MuJoCo's own import of the URDF, with the tool
body, the payload and the TCP added to the tool frame. A surface n.p = offset (a chain's line,
an arm's plane) is a plane geom whose normal points to the free side (phi < 0), touched by a
small sphere at the tip. The model is compiled from MuJoCo's spec (:func:`spec`), with every
digit; its MJCF text, for MuJoCo's viewer, has six.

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
from codegen.robots.urdf import Arm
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
class Plane:
    """The surface n.p = offset, n the unit normal into it (3-vector), touched at the tip."""

    normal: tuple[float, float, float]
    offset: float
    contact: SurfaceContact


@dataclass(frozen=True)
class Chain:
    """A planar chain's true parameters, as MJCF needs them."""

    links: tuple[Link, ...]
    drives: tuple[Drive, ...]
    g: float
    surfaces: tuple[Plane, ...]

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(f"q{j}" for j in range(1, len(self.links) + 1))


@dataclass(frozen=True)
class ArmPlant:
    """A URDF arm's true parameters: the URDF itself (MuJoCo reads it), and the config's joints."""

    arm: Arm
    c: tuple[float, ...]  # link friction per joint, N m s/rad
    drives: tuple[Drive, ...]
    g: float
    payload: float  # kg, a point mass at the TCP
    surfaces: tuple[Plane, ...]

    @property
    def joints(self) -> tuple[str, ...]:
        return self.arm.joints


def _line(angle: float, offset: float, contact: SurfaceContact) -> Plane:
    return Plane((float(np.cos(angle)), 0.0, float(np.sin(angle))), offset, contact)


def describe(config: Config, p_plant: Sequence[float] | None = None) -> Chain | ArmPlant:
    """The true plant's parameters from ``p_plant`` (default the config's plant), as MJCF needs them.

    Raises
    ------
    UnsupportedPlant
        For a surface that is no plane (a circle's inside, a sphere, a cylinder, an orientation),
        or a URDF arm with locked joints.
    """
    v = dict(zip(config.robot.param_names, config.plant if p_plant is None else p_plant))
    n = config.robot.n
    contact = config.contact or tuple(SurfaceContact() for _ in range(config.robot.m))
    if config.robot.name == "paper_two_link":
        links = tuple(Link(v[f"m{j}"], v[f"l{j}"], v[f"lc{j}"], v[f"i{j}"], v[f"c{j + 4}"]) for j in (1, 2))
        return Chain(links, tuple(Drive(v[f"k{j}"], v[f"t{j}"], v[f"f{j}"]) for j in (1, 2)), v["g"],
                     (_line(0.0, v["a"], contact[0]),))
    kind = "line" if config.robot.name == "planar" else "plane"
    for k, name in enumerate(config.surfaces):
        if name != kind:
            raise UnsupportedPlant(f"[plant] surfaces[{k}] is a {name!r}: the MuJoCo plant has {kind} surfaces "
                                   f"only{_NO_GEOM.get(name, '')}")
    drives = tuple(Drive(*(v[f"{p}{j}"] for p in ("k", "t", "f"))) for j in range(1, n + 1))
    if kind == "line":
        surfaces = tuple(_line(v[f"s{k}_angle"], v[f"s{k}_offset"], contact[k - 1])
                         for k in range(1, len(config.surfaces) + 1))
        links = tuple(Link(*(v[f"{p}{j}"] for p in ("m", "l", "lc", "i", "c"))) for j in range(1, n + 1))
        return Chain(links, drives, v["g"], surfaces)
    if config.arm.locked:
        raise UnsupportedPlant(f"[plant] locks {[name for name, _ in config.arm.locked]}: the MuJoCo plant takes "
                               "URDF arms with every movable joint in [plant] joints")
    planes = []
    for k in range(1, len(config.surfaces) + 1):
        normal = np.array([v[f"s{k}_n{a}"] for a in "xyz"])
        normal = normal / np.linalg.norm(normal)
        planes.append(Plane(tuple(map(float, normal)), float(normal @ [v[f"s{k}_p{a}"] for a in "xyz"]),
                            contact[k - 1]))
    return ArmPlant(config.arm, tuple(v[f"c{j}"] for j in range(1, n + 1)), drives, v["g"], v["payload"],
                    tuple(planes))


_NO_GEOM = {"circle": " (a circle's inside is no MuJoCo geom)", "orientation": " (a held orientation is no contact)",
            "normal": " (a held orientation is no contact)", "sphere": "", "cylinder": ""}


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
    """A config's MuJoCo model (``model``, compiled with every digit), its MJCF text (MuJoCo's six
    digits: for its viewer), and what its contacts are: per surface the normal stiffness at rest
    (N/m) and the depth of the start's lambda^d(0) at it (m)."""

    model: object  # mujoco.MjModel
    xml: str
    stiffness: tuple[float, ...]
    depth: tuple[float, ...]


def _f(x: float) -> str:
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _chain_links(c: Chain, timestep: float, name: str) -> str:
    """The MJCF of a planar chain's links, each a body with its hinge about y, the tip's site and sphere."""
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
    for _ in c.links:
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "</mujoco>"]
    return "\n".join(lines) + "\n"


def _arm_links(a: ArmPlant, timestep: float, name: str):
    """MuJoCo's own import of the URDF as a spec, with the config's link friction as joint damping,
    no joint limits (the plant has none), the tool body, the payload at the TCP, the TCP's site and
    sphere."""
    mujoco = require_mujoco()
    spec = mujoco.MjSpec.from_string(a.arm.urdf)
    spec.modelname = name
    spec.compiler.fusestatic = False  # the tool frame stays a body of its own
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -a.g]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    for joint, c in zip(a.arm.joints, a.c):
        j = spec.joint(joint)
        j.damping, j.armature, j.limited = [c, 0.0, 0.0], 0.0, mujoco.mjtLimited.mjLIMITED_FALSE
    tool = spec.body(a.arm.tool)
    if a.arm.tool_body is not None:
        tool.add_body(name="tool_body", explicitinertial=True, mass=a.arm.tool_body.mass,
                      ipos=list(a.arm.tool_body.com), iquat=[1.0, 0.0, 0.0, 0.0], inertia=list(a.arm.tool_body.inertia))
    if a.payload > 0.0:
        tool.add_body(name="payload", pos=list(a.arm.tcp), explicitinertial=True, mass=a.payload,
                      ipos=[0.0, 0.0, 0.0], iquat=[1.0, 0.0, 0.0, 0.0], inertia=[ROTOR_INERTIA] * 3)
    tool.add_site(name="tip", pos=list(a.arm.tcp))
    tool.add_geom(name="tool", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TIP_RADIUS, 0.0, 0.0], pos=list(a.arm.tcp),
                  mass=0.0, contype=1, conaffinity=0, condim=1)
    return spec


def _quat_z_to(v: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) turning +z onto the unit vector ``v``."""
    z = np.array([0.0, 0.0, 1.0])
    axis, w = np.cross(z, v), 1.0 + float(z @ v)
    if w < 1e-12:  # v = -z: half a turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    q = np.r_[w, axis]
    return q / np.linalg.norm(q)


def spec(desc: Chain | ArmPlant, timestep: float, name: str,
         solrefs: Sequence[tuple[float, float]] | None = None):
    """The plant as a MuJoCo spec: its links, a rotor per joint coupled by a tendon spring, a motor
    per rotor, and the surfaces with their ``solrefs`` (None: MuJoCo's default, for a first compile).
    Compiled, it keeps every digit; its MJCF text (``to_xml``) has MuJoCo's six."""
    mujoco = require_mujoco()
    if isinstance(desc, Chain):
        s = mujoco.MjSpec.from_string(_chain_links(desc, timestep, name))
    else:
        s = _arm_links(desc, timestep, name)
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    for j, drive in enumerate(desc.drives, 1):
        rotor = s.worldbody.add_body(name=f"rotor{j}", pos=[0.0, -0.1 * j, -1.0], explicitinertial=True,
                                     mass=ROTOR_MASS, ipos=[0.0, 0.0, 0.0], iquat=[1.0, 0.0, 0.0, 0.0],
                                     inertia=[ROTOR_INERTIA] * 3)
        rotor.add_joint(name=f"theta{j}", type=hinge, axis=[0.0, 1.0, 0.0], armature=drive.t - ROTOR_INERTIA,
                        damping=[drive.f, 0.0, 0.0])
    for k, surface in enumerate(desc.surfaces, 1):
        normal = np.array(surface.normal)
        friction = surface.contact.mu > 0
        # The plane through n.p = offset + the tip's radius, facing the free side: the sphere's centre, the
        # tip, touches at n.p = offset. Its priority makes its contact parameters the contact's (MuJoCo would
        # otherwise mix the tool's in).
        s.worldbody.add_geom(name=f"surface{k}", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5.0, 5.0, 0.1],
                             pos=list((surface.offset + TIP_RADIUS) * normal), quat=list(_quat_z_to(-normal)),
                             contype=0, conaffinity=1, priority=1, condim=3 if friction else 1,
                             friction=[surface.contact.mu, 0.005, 0.0001],
                             solref=list(solrefs[k - 1] if solrefs is not None else (0.02, 1.0)),
                             solimp=[IMPEDANCE, IMPEDANCE, 0.001, 0.5, 2.0])
    for j, (joint, drive) in enumerate(zip(desc.joints, desc.drives), 1):
        tendon = s.add_tendon(name=f"spring{j}", stiffness=[drive.k, 0.0, 0.0], springlength=[0.0, 0.0])
        tendon.wrap_joint(f"theta{j}", 1.0)
        tendon.wrap_joint(joint, -1.0)
        s.add_actuator(name=f"tau{j}", target=f"theta{j}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    return s


def normal_mass(model, joints: Sequence[str], q0: Sequence[float], normals: np.ndarray) -> np.ndarray:
    """1 / (n J M^-1 J^T n) of the tip along each surface's normal at the angles ``q0`` of the link
    ``joints``, by MuJoCo's own J and M (the rotors' rows of J are zero)."""
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[qpos_addresses(model, joints)] = q0
    mujoco.mj_forward(model, data)
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip"))
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    jn = normals @ jac
    return 1.0 / np.einsum("ij,ij->i", jn, np.linalg.solve(M, jn.T).T)


def joint_ids(model, joints: Sequence[str]) -> np.ndarray:
    """MuJoCo's ids of the named joints."""
    import mujoco

    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints])


def qpos_addresses(model, joints: Sequence[str]) -> np.ndarray:
    """Where each named hinge's angle sits in MuJoCo's qpos (and its rate in qvel: a hinge has one of each)."""
    return model.jnt_qposadr[joint_ids(model, joints)]


def build(config: Config, q0: Sequence[float], p_plant: Sequence[float] | None = None) -> Model:
    """The config's true plant as MJCF, its compliant surfaces' solref mapped from N/m (Hunt-Crossley
    damping taken at the static depth of lambda^d(0)), a rigid surface's spring set on the tip's
    normal mass at the link angles ``q0`` (the start's)."""
    mujoco = require_mujoco()

    c = describe(config, p_plant)
    sim = config.simulation
    h = sim.control_period / sim.substeps
    name = config.path.stem
    first = spec(c, h, name).compile()
    tool = first.geom_bodyid[mujoco.mj_name2id(first, mujoco.mjtObj.mjOBJ_GEOM, "tool")]
    # The contact's diagonal inverse inertia: the tool body's translational weight at the reference
    # pose (a plane is the world's, of weight 0), as MuJoCo's efc_diagA takes it.
    diag_approx = float(first.body_invweight0[tool, 0])
    mass = normal_mass(first, c.joints, q0, np.array([s.normal for s in c.surfaces]))
    # Hunt-Crossley's damping is taken at the static depth, which its stiffness alone sets.
    k = tuple(spring(s.contact, h, mass[i], 0.0)[0] for i, s in enumerate(c.surfaces))
    depth = tuple(p.value[0] / ki for p, ki in zip(config.lambda_d, k))
    springs = [spring(s.contact, h, mass[i], depth[i]) for i, s in enumerate(c.surfaces)]
    refs = [solref(ks, bs, diag_approx) for ks, bs in springs]
    final = spec(c, h, name, refs)
    return Model(final.compile(), final.to_xml(), k, depth)
