"""urdfdyn: coordinate-invariant rigid-body dynamics of URDF robots.

The product-of-exponentials model of Murray, Li and Sastry, loaded from a URDF, and the
Newton–Euler and Lagrangian algorithms of their chapter 4, vectorized over trajectories::

    import urdfdyn
    model = urdfdyn.load("robots/panda.urdf")       # model.joint_names: the order of q
    tau = urdfdyn.inverse_dynamics(model, q, qd, qdd)  # (nq,) or (N, nq)

Pinocchio serves as the reference oracle (``urdfdyn.compare``, the ``pin`` extra); the core
never imports it.
"""

from .closed_chain import (
    ClosedChain,
    ClosedChainError,
    ConstraintFileError,
    closed_chain_inverse_dynamics,
    load_closed_chain,
)
from .constraints import (
    ConstrainedTrajectory,
    Constraint,
    Holonomic,
    LoopClosure,
    Pfaffian,
    PointContact,
    SingularConstraintError,
    Weld,
    constrained_forward_dynamics,
    projections,
    simulate_constrained,
    stack,
)
from .dynamics import (
    GRAVITY,
    forward_dynamics,
    gravity_forces,
    inverse_dynamics,
    nonlinear_effects,
)
from .errors import (
    SingularMassMatrixError,
    TrajectoryError,
    UnknownFrameError,
    UnsupportedUrdfError,
    UrdfdynError,
    UrdfError,
    UrdfStructureError,
    UrdfSyntaxError,
    UrdfValueError,
    UrdfWarning,
)
from .kinematics import (
    body_jacobian,
    frame_acceleration,
    frame_pose,
    frame_poses,
    frame_velocity,
    jacobians,
    joint_poses,
    spatial_jacobian,
)
from .lagrangian import (
    christoffel_symbols,
    coriolis_matrix,
    kinetic_energy,
    mass_matrix,
    mass_matrix_derivative,
    potential_energy,
)
from .model import Joint, Link, Mimic, Model
from .reduction import (
    ReducedDynamics,
    distribution_brackets,
    lagrange_dalembert_residual,
    reduced_dynamics,
)
from .urdf import load, load_string

__version__ = "0.1.0"

__all__ = [
    "GRAVITY",
    "ClosedChain",
    "ClosedChainError",
    "ConstrainedTrajectory",
    "Constraint",
    "ConstraintFileError",
    "Holonomic",
    "Joint",
    "Link",
    "LoopClosure",
    "Mimic",
    "Model",
    "Pfaffian",
    "PointContact",
    "ReducedDynamics",
    "SingularConstraintError",
    "SingularMassMatrixError",
    "TrajectoryError",
    "UnknownFrameError",
    "UnsupportedUrdfError",
    "UrdfError",
    "UrdfStructureError",
    "UrdfSyntaxError",
    "UrdfValueError",
    "UrdfWarning",
    "UrdfdynError",
    "Weld",
    "__version__",
    "body_jacobian",
    "christoffel_symbols",
    "closed_chain_inverse_dynamics",
    "constrained_forward_dynamics",
    "coriolis_matrix",
    "distribution_brackets",
    "forward_dynamics",
    "frame_acceleration",
    "frame_pose",
    "frame_poses",
    "frame_velocity",
    "gravity_forces",
    "inverse_dynamics",
    "jacobians",
    "joint_poses",
    "kinetic_energy",
    "lagrange_dalembert_residual",
    "load",
    "load_closed_chain",
    "load_string",
    "mass_matrix",
    "mass_matrix_derivative",
    "nonlinear_effects",
    "potential_energy",
    "projections",
    "reduced_dynamics",
    "simulate_constrained",
    "spatial_jacobian",
    "stack",
]
