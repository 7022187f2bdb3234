"""The error family of urdfdyn.

Every error raised while reading user input is one of these classes, and its message is
one line that names the file and the element (or the CSV row/column) at fault, e.g.::

    robot.urdf: joint 'elbow': child link 'forearm' does not exist

All are ``ValueError`` subclasses, so ``except ValueError`` also catches them
(:class:`UnknownFrameError` is a ``KeyError`` as well).
"""

from __future__ import annotations


class UrdfdynError(ValueError):
    """Base class of every input error raised by urdfdyn."""


class UrdfError(UrdfdynError):
    """A URDF could not be turned into a model."""


class UrdfSyntaxError(UrdfError):
    """Not well-formed XML, a root element other than <robot>, or an unexpanded xacro file."""


class UrdfStructureError(UrdfError):
    """The kinematic tree is wrong: missing links, cycles, two parents, several roots,
    duplicate names, a mimic joint whose driving joint does not exist."""


class UrdfValueError(UrdfError):
    """A number or attribute is invalid: NaN/inf, negative mass, an inertia tensor that is not
    positive semidefinite, a zero joint axis, an unknown joint type, unparsable numbers."""


class UnsupportedUrdfError(UrdfError):
    """A valid URDF feature urdfdyn does not model yet (floating and planar joints)."""


class TrajectoryError(UrdfdynError):
    """A trajectory (CSV or arrays) is malformed: missing/duplicate columns, bad cells, NaN,
    wrong shapes, non-increasing time."""


class UnknownFrameError(UrdfdynError, KeyError):
    """A frame (link) name that the model does not have; the message suggests the closest
    name. Also a ``KeyError``, so ``except KeyError`` catches it as before."""

    def __str__(self) -> str:
        # KeyError would quote the message; this is a one-line message like the others.
        return str(self.args[0]) if self.args else ""


class SingularMassMatrixError(UrdfdynError):
    """The mass matrix is singular (joints that move no mass), so forward dynamics is
    undefined; the message names the joints."""


class ConstraintFileError(UrdfdynError):
    """A closed-chain constraint file (JSON, :mod:`urdfdyn.closed_chain`) is malformed: the
    one-line message names the file and the key."""


class ClosedChainError(UrdfdynError):
    """A closed chain cannot be solved at a sample: Newton's method does not converge, the
    dependent coordinates' Jacobian is singular, the actuators cannot produce the motion, or
    the mechanism description is inconsistent. ``sample`` is the 0-based sample index (None
    when the problem is not tied to a sample)."""

    def __init__(self, message: str, sample: int | None = None):
        super().__init__(message)
        self.sample = sample


class UrdfWarning(UserWarning):
    """Loading succeeded but something is physically doubtful (e.g. an inertia tensor that
    violates the triangle inequality). Also recorded in ``Model.warnings``."""
