"""Smooth sphere–half-space contact force (planar), as OpenSim's ``SmoothSphereHalfSpaceForce``.

The force law is Simbody's ``SmoothSphereHalfSpaceForce`` (used by OpenSim 4.6), from

    Serrancolí G, Falisse A, Dembia C, Vantilt J, Tanghe K, Lefeber D, Jonkers I,
    De Schutter J, De Groote F (2019). Subject-exoskeleton contact model calibration
    leads to accurate interaction force predictions. IEEE Trans Neural Syst Rehabil Eng
    27(8):1597–1605. doi:10.1109/TNSRE.2019.2924536

a smooth approximation of a Hertz normal force with Hunt–Crossley dissipation and a
Stribeck-like friction law. The ground is the plane y = 0 with normal +y (the ``floor``
of ``2D_gait.osim``); everything is in the ground frame, x anterior, y up.

Where the force acts
--------------------
OpenSim does not apply the force at the sphere centre. It applies it, with no extra
couple, at the *contact point* P on the line through the centre along the normal,
midway between the lowest point of the (undeformed) sphere and the plane::

    P = (x, y − r + δ/2) = (x, (y − r)/2),      δ = r − y (indentation)

and it evaluates the slip velocity at the sphere-body point coincident with P, which
includes the body's rotation: ``v_P = v_c + ω × (P − c)``, i.e. in the plane
``v_Px = v_x + ω (r − δ/2)`` and ``v_Py = v_y``. So the force depends on the angular
velocity of the segment that carries the sphere, not only on the centre's velocity.
To apply it in inverse dynamics, apply (fx, fy) at P to the sphere's segment (its moment
about the segment origin O is ``(P − O) × F``); that is what Simbody's
``applyForceToBodyPoint`` does.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from solver import backend as bk
from solver.model import ContactSphere


class ContactForce(NamedTuple):
    """Force of the ground on a contact sphere, in ground, and where it acts."""

    fx: Any
    """Friction (tangential) force [N]."""
    fy: Any
    """Normal force [N]."""
    px: Any
    """Application point P, x [m]: the sphere centre's x."""
    py: Any
    """Application point P, y [m]: (y_c − r)/2, midway between sphere bottom and ground."""

    def moment_about(self, ox: Any, oy: Any) -> Any:
        """Moment of the force about the point (ox, oy), z component [N·m]."""
        return (self.px - ox) * self.fy - (self.py - oy) * self.fx


def indentation(y: Any, radius: float) -> Any:
    """Indentation δ = r − y [m] of a sphere of centre height y [m] into the plane y = 0."""
    return radius - y


def smooth_contact_force(
    y: Any,
    vx: Any,
    vy: Any,
    omega: Any,
    *,
    radius: float,
    stiffness: float,
    dissipation: float,
    static_friction: float,
    dynamic_friction: float,
    viscous_friction: float,
    transition_velocity: float,
    constant_contact_force: float,
    hertz_smoothing: float,
    hunt_crossley_smoothing: float,
) -> tuple[Any, Any, Any]:
    """Smoothed Hunt–Crossley + friction force on a sphere from the plane y = 0.

    With δ = r − y, the penetration rate v_n = −v_y and the slip velocity
    v_t = v_x + ω (r − δ/2) of the sphere point at the contact point (see the module
    docstring), following Simbody/OpenSim exactly:

    * Hertz: ``k = ½ E^(2/3)``,
      ``F_H = (4/3) k sqrt(r k) (sqrt(δ² + c_f))^(3/2) · (½ + ½ tanh(b_d δ))``;
      E = ``stiffness`` (plain strain modulus), c_f = ``constant_contact_force``, which
      keeps the force and its derivative non-zero at δ = 0, b_d = ``hertz_smoothing``.
    * Hunt–Crossley: ``F_n = F_H (1 + 1.5 c v_n) · (½ + ½ tanh(b_v (v_n + 2/(3c))))``;
      c = ``dissipation``, b_v = ``hunt_crossley_smoothing``; the tanh switches the
      force off where the dissipative term would make it pull (v_n < −2/(3c)).
    * Friction: ``v_s = sqrt(v_t² + c_f)``, ``v_r = v_s / v_trans``,
      ``μ = min(v_r, 1) (μ_d + 2 (μ_s − μ_d)/(1 + v_r²)) + μ_v v_s``,
      ``F_t = −F_n μ v_t / v_s`` (opposing slip). Note ``min(v_r, 1)`` is OpenSim's: the
      friction coefficient has a kink (continuous, not differentiable) at v_s = v_trans.
      Serrancolí et al. (2019) present the same law; c_f smooths sqrt at zero slip.

    Parameters
    ----------
    y : sphere centre height above the plane [m].
    vx, vy : sphere centre velocity in ground [m/s].
    omega : angular velocity of the segment carrying the sphere [rad/s], counter-clockwise.
    radius : [m]. Other keywords: the ``ContactSphere`` parameters (OpenSim's names).

    Returns
    -------
    (fx [N], fy [N], py [m]): the force on the sphere in ground and the height of its
    application point P.
    """
    depth = indentation(y, radius)
    # Centre-to-contact-point lever arm along −y: the contact point sits halfway into the
    # indentation, which is where OpenSim evaluates the slip velocity.
    lever = radius - 0.5 * depth
    v_slip_x = vx + omega * lever
    v_normal = -vy

    k = 0.5 * stiffness ** (2.0 / 3.0)
    hertz = (
        (4.0 / 3.0)
        * k
        * np.sqrt(radius * k)
        * bk.sqrt(depth**2 + constant_contact_force) ** 1.5
        * (0.5 + 0.5 * bk.tanh(hertz_smoothing * depth))
    )
    normal = (
        hertz
        * (1.0 + 1.5 * dissipation * v_normal)
        * (0.5 + 0.5 * bk.tanh(hunt_crossley_smoothing * (v_normal + 2.0 / (3.0 * dissipation))))
    )
    v_slip = bk.sqrt(v_slip_x**2 + constant_contact_force)
    v_rel = v_slip / transition_velocity
    mu = (
        bk.fmin(v_rel, 1.0)
        * (dynamic_friction + 2.0 * (static_friction - dynamic_friction) / (1.0 + v_rel**2))
        + viscous_friction * v_slip
    )
    friction = -normal * mu * v_slip_x / v_slip
    return friction, normal, y - lever


def contact_force(
    sphere: ContactSphere, x: Any, y: Any, vx: Any, vy: Any, omega: Any
) -> ContactForce:
    """Force of the ground on a contact sphere and its application point, in ground.

    See :func:`smooth_contact_force` for the force law and the module docstring for
    the application point.

    Parameters
    ----------
    sphere : the contact sphere's parameters.
    x, y : sphere centre position in ground [m].
    vx, vy : sphere centre velocity in ground [m/s].
    omega : angular velocity of ``sphere.segment`` [rad/s].

    Returns
    -------
    :class:`ContactForce` (fx, fy [N]; px, py [m]).
    """
    fx, fy, py = smooth_contact_force(
        y,
        vx,
        vy,
        omega,
        radius=sphere.radius,
        stiffness=sphere.stiffness,
        dissipation=sphere.dissipation,
        static_friction=sphere.static_friction,
        dynamic_friction=sphere.dynamic_friction,
        viscous_friction=sphere.viscous_friction,
        transition_velocity=sphere.transition_velocity,
        constant_contact_force=sphere.constant_contact_force,
        hertz_smoothing=sphere.hertz_smoothing,
        hunt_crossley_smoothing=sphere.hunt_crossley_smoothing,
    )
    return ContactForce(fx, fy, x, py)
