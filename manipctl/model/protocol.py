"""The arm protocol: what every arm model offers, whatever its kind.

The paper's 2-link arm (:class:`~manipctl.model.two_link.ArmParams`), the
planar n-link arms (:class:`~manipctl.model.planar.PlanarArm`) and the
spatial serial chains (:class:`~manipctl.model.serial.SerialArm`, from a DH
table or a URDF file) all satisfy :class:`ArmModel`.  Laws, engines and
analysis ask an arm only for these members.

==========================================  ==================================================
member                                      meaning
==========================================  ==================================================
``n``                                       number of joints (int)
``joint_names``                             tuple of ``n`` names
``mass(q)``                                 ``D(q)``, (n, n), symmetric positive definite
``coriolis(q, dq)``                         ``C(q, q')``, (n, n), Christoffel form:
                                            ``D' - 2C`` skew-symmetric
``gravity(q)``                              ``G(q)``, (n,); the gradient of the potential
``computed_torque(q, dq, w, v)``            ``D(q) v + C(q, q') w + G(q)`` in one call
                                            (inverse dynamics: ``w = q'``, ``v = q''``)
``acceleration(q, dq, f)``                  forward dynamics ``D^-1 (f - C q' - G)`` for the
                                            total torque ``f = u + d``
``forward_dynamics(q, dq, u, d=None)``      the same with argument checks
``inverse_dynamics(q, dq, ddq)``            ``D q'' + C q' + G`` with argument checks
``kinetic_energy(q, dq)``                   ``q'^T D q' / 2`` (J)
``potential_energy(q)``                     gravitational potential (J)
``total_energy(q, dq)``                     their sum (conserved by the free arm)
``payload``                                 point mass at the tip (kg)
``with_payload(mass)``                      a copy carrying a tip payload of ``mass`` kg
``position_limits``                         (2, n): lower and upper joint positions (-inf/inf:
                                            none)
``velocity_limits``                         (n,): largest joint speeds (inf: none)
``torque_limits``                           (n,): largest joint torques or forces (inf: none)
==========================================  ==================================================

An arm may also name its ``family`` (``"planar"`` or ``"serial"``): only
a law that declares ``arms=`` asks it (its own terms are written for that
structure, as the adaptive law's regressor is for the planar elbow).

A run refuses a reference that leaves ``position_limits`` or
``velocity_limits`` (:mod:`manipctl.model.limits`, which also builds the
default reference and start inside them); ``torque_limits`` are reported
against a run's torques (:func:`manipctl.linear.torque_demand`), not
enforced.

The members without argument checks (``mass`` to ``acceleration``) are the
hot path of every law and engine: they take float arrays of the right
length.  The others validate their arguments.  Units are SI; prismatic
joints have positions in m and forces in N.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

__all__ = ["ArmModel", "MEMBERS", "ENGINE_MEMBERS", "missing_members"]

#: The members a simulation calls (the arm's block, the laws' models).
ENGINE_MEMBERS = ("n", "mass", "coriolis", "gravity", "computed_torque",
                  "acceleration")


@runtime_checkable
class ArmModel(Protocol):
    """An arm model (the table of members is in the module docstring).

    ``isinstance(arm, ArmModel)`` checks that every member is present.  The
    hot-path methods (``mass`` to ``acceleration``) take float arrays of
    length ``n`` and do no argument checks.

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated: classes satisfy it.
    """

    n: int
    joint_names: tuple
    payload: float

    @property
    def position_limits(self):
        """Lower and upper joint positions, shape (2, n)."""

    @property
    def velocity_limits(self):
        """Largest joint speeds, shape (n,)."""

    @property
    def torque_limits(self):
        """Largest joint torques (forces), shape (n,)."""

    def mass(self, q):
        """The mass matrix D(q).

        Parameters
        ----------
        q : ndarray, shape (n,)
            Joint positions.
        """

    def coriolis(self, q, dq):
        """The Coriolis matrix C(q, dq), Christoffel form.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint positions and velocities.
        """

    def gravity(self, q):
        """The gravity torques G(q).

        Parameters
        ----------
        q : ndarray, shape (n,)
            Joint positions.
        """

    def computed_torque(self, q, dq, w, v):
        """``D(q) v + C(q, dq) w + G(q)``.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint positions and velocities in D and C.
        w, v : ndarray, shape (n,)
            The vectors C and D multiply.
        """

    def acceleration(self, q, dq, f):
        """``D^-1 (f - C dq - G)``.

        Parameters
        ----------
        q, dq, f : ndarray, shape (n,)
            Joint positions, velocities and the total torque ``u + d``.
        """

    def forward_dynamics(self, q, dq, u, d=None):
        """Joint accelerations, with argument checks.

        Parameters
        ----------
        q, dq, u : array_like, shape (n,)
            Joint positions, velocities and torques.
        d : array_like, shape (n,), optional
            Disturbance torque (default zero).
        """

    def inverse_dynamics(self, q, dq, ddq):
        """Joint torques ``D ddq + C dq + G``, with argument checks.

        Parameters
        ----------
        q, dq, ddq : array_like, shape (n,)
            Joint positions, velocities and accelerations.
        """

    def kinetic_energy(self, q, dq):
        """Kinetic energy (J).

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Joint positions and velocities.
        """

    def potential_energy(self, q):
        """Gravitational potential energy (J).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions.
        """

    def total_energy(self, q, dq):
        """Kinetic plus potential energy (J).

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Joint positions and velocities.
        """

    def with_payload(self, mass):
        """A copy carrying a tip payload.

        Parameters
        ----------
        mass : float
            Payload mass in kg.
        """


def missing_members(value, members=None):
    """The protocol members `value` lacks (empty: it is an arm model).

    Parameters
    ----------
    value : object
        A candidate arm model.
    members : sequence of str, optional
        The members to ask for (default: the whole protocol).

    Returns
    -------
    list of str
    """
    return [m for m in (MEMBERS if members is None else members)
            if not hasattr(value, m)]


#: Every member of :class:`ArmModel` (a test checks it against the class).
MEMBERS = ("n", "joint_names", "payload", "position_limits",
           "velocity_limits", "torque_limits", "mass", "coriolis", "gravity",
           "computed_torque", "acceleration", "forward_dynamics",
           "inverse_dynamics", "kinetic_energy", "potential_energy",
           "total_energy", "with_payload")
