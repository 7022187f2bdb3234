"""urdfdyn: coordinate-invariant rigid-body dynamics of URDF robots.

The product-of-exponentials model of Murray, Li and Sastry, loaded from a URDF, and the
Newton–Euler and Lagrangian algorithms of their chapter 4, vectorized over trajectories::

    import urdfdyn
    model = urdfdyn.load("robots/panda.urdf")       # model.joint_names: the order of q
    tau = urdfdyn.inverse_dynamics(model, q, qd, qdd)  # (nq,) or (N, nq)

Pinocchio serves as the reference oracle (``urdfdyn.compare``, the ``pin`` extra); the core
never imports it.
"""

from .dynamics import GRAVITY, inverse_dynamics
from .errors import (
    TrajectoryError,
    UnsupportedUrdfError,
    UrdfdynError,
    UrdfError,
    UrdfStructureError,
    UrdfSyntaxError,
    UrdfValueError,
    UrdfWarning,
)
from .model import Joint, Link, Mimic, Model
from .urdf import load, load_string

__version__ = "0.1.0"

__all__ = [
    "GRAVITY",
    "Joint",
    "Link",
    "Mimic",
    "Model",
    "TrajectoryError",
    "UnsupportedUrdfError",
    "UrdfError",
    "UrdfStructureError",
    "UrdfSyntaxError",
    "UrdfValueError",
    "UrdfWarning",
    "UrdfdynError",
    "__version__",
    "inverse_dynamics",
    "load",
    "load_string",
]
