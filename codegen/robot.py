"""The robot description that the model (1)-(3) is built from.

A robot is plain data plus symbolic functions of its parameter vector ``p``.
Everything numeric enters through ``p``, so one generated library serves any
parameter draw: the true plant and the controller's model are the same robot
evaluated at two parameter vectors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca

MassMatrix = Callable[[ca.SX, ca.SX], ca.SX]
Bias = Callable[[ca.SX, ca.SX, ca.SX], ca.SX]
Diagonal = Callable[[ca.SX], ca.SX]
Constraint = Callable[[ca.SX, ca.SX], ca.SX]


@dataclass(frozen=True)
class Robot:
    """A constrained flexible-joint robot, eqs. (1)-(3).

    Parameters
    ----------
    name : str
        Identifier used in configs and generated symbol names.
    n, m : int
        Number of joints and of independent constraints, ``m < n``.
    param_names : tuple of str
        Names of the entries of the parameter vector ``p``, in order.
    uncertain : tuple of str
        The subset of ``param_names`` the model may get wrong.
    link_friction : tuple of str
        The link viscous-friction coefficients among ``param_names``, which a
        campaign may raise in the plant alone (unmodelled friction).
    mass_matrix : callable ``(q, p) -> M``
        Link mass matrix M(q), n x n, symmetric positive definite.
    bias : callable ``(q, dq, p) -> h``
        Centrifugal, Coriolis, gravity and link friction torques h(q, q'), n x 1.
    stiffness, motor_inertia, motor_friction : callable ``p -> vector``
        Diagonals of K, T and F, each n x 1.
    constraint : callable ``(q, p) -> phi``
        Contact constraint phi(q), m x 1; J = (dphi/dq)^T is derived by AD.
    tool_pose : callable ``q -> T``, optional
        The tool frame's 4 x 4 homogeneous transform in the base frame, for an
        arm whose surfaces act on it (a URDF arm); the library then exports it.
    contact_point : callable ``(q, p) -> x``, optional
        The point the surfaces act on (the tip or the TCP), d x 1 in the base
        frame (d = 2 for a planar arm, 3 for a spatial one): where friction acts.
    surface_normals : callable ``(q, p) -> N``, optional
        d x m: column k is the gradient of phi_k in the contact point at q, the
        surface's normal there (zero for a row that holds an orientation).
    constraint_gradient : callable ``(q, p) -> J``, optional
        J = (dphi/dq)^T, n x m, where the robot has a cheaper form than AD of
        phi (a serial arm's joint axes); None: by AD.
    constraint_bias : callable ``(q, q', p) -> J'^T q'``, optional
        The velocity term of phi'' (10), m x 1, where the robot has a cheaper
        form than AD of J (a serial arm's recursion); None: by AD.
    """

    name: str
    n: int
    m: int
    param_names: tuple[str, ...]
    uncertain: tuple[str, ...]
    link_friction: tuple[str, ...]
    mass_matrix: MassMatrix
    bias: Bias
    stiffness: Diagonal
    motor_inertia: Diagonal
    motor_friction: Diagonal
    constraint: Constraint
    tool_pose: Callable[[ca.SX], ca.SX] | None = None
    contact_point: Constraint | None = None
    surface_normals: Constraint | None = None
    constraint_gradient: Constraint | None = None
    constraint_bias: Bias | None = None

    def __post_init__(self) -> None:
        if not 0 < self.m < self.n:
            raise ValueError(f"robot {self.name}: need 0 < m < n, got n={self.n}, m={self.m}")
        for what in ("uncertain", "link_friction"):
            unknown = set(getattr(self, what)) - set(self.param_names)
            if unknown:
                raise ValueError(f"robot {self.name}: {what} parameters not in param_names: {sorted(unknown)}")

    @property
    def n_p(self) -> int:
        """Length of the parameter vector."""
        return len(self.param_names)
