"""Kirchhoff plate theory for a thin sheet under its own weight, per unit width: the figures a bending model is checked on.

D = E t^3 / (12 (1 - nu^2)) is the bending stiffness and q = rho g t the load per area. The formulas are those
of a plate in cylindrical bending (a strip of a wide sheet, no curvature across it), small slopes, linear
elasticity: docs/physics.md and the worked numbers of ``shared/reference/glass-physics.md``.
"""

from __future__ import annotations

import math

G_M_S2 = 9.81
THICK_PLATE_RATIO = 1.724  # under this many thicknesses a contact's radius takes Timoshenko's correction
CANTILEVER_ROOT = 1.875104068711961  # first root of cos(x) cosh(x) = -1


def bending_stiffness_nm(youngs_modulus_pa: float, thickness_m: float, poisson: float) -> float:
    """D = E t^3 / (12 (1 - nu^2)), in N m."""
    return youngs_modulus_pa * thickness_m**3 / (12.0 * (1.0 - poisson**2))


def self_weight_pa(density_kg_m3: float, thickness_m: float) -> float:
    """q = rho g t, the sheet's weight per area in Pa."""
    return density_kg_m3 * G_M_S2 * thickness_m


def cantilever_sag_m(q_pa: float, length_m: float, d_nm: float) -> float:
    """Tip sag of an overhang of free length L past a clamped support: q L^4 / (8 D)."""
    return q_pa * length_m**4 / (8.0 * d_nm)


def cantilever_root_stress_pa(q_pa: float, length_m: float, thickness_m: float) -> float:
    """Surface bending stress at the support of an overhang: 6 M / t^2 with M = q L^2 / 2, so 3 q L^2 / t^2."""
    return 3.0 * q_pa * length_m**2 / thickness_m**2


def cantilever_first_frequency_hz(length_m: float, d_nm: float, density_kg_m3: float, thickness_m: float) -> float:
    """First natural frequency of an overhang: (1.875^2 / (2 pi L^2)) sqrt(D / (rho t))."""
    return CANTILEVER_ROOT**2 / (2.0 * math.pi * length_m**2) * math.sqrt(d_nm / (density_kg_m3 * thickness_m))


def clamped_span_sag_m(q_pa: float, span_m: float, d_nm: float) -> float:
    """Mid sag of a span clamped at both ends: q L^4 / (384 D)."""
    return q_pa * span_m**4 / (384.0 * d_nm)


def clamped_span_end_stress_pa(q_pa: float, span_m: float, thickness_m: float) -> float:
    """Surface stress at the clamps of a clamped span: 6 M / t^2 with M = q L^2 / 12, so q L^2 / (2 t^2)."""
    return q_pa * span_m**2 / (2.0 * thickness_m**2)


def simple_span_sag_m(q_pa: float, span_m: float, d_nm: float) -> float:
    """Mid sag of a span simply supported at both ends: 5 q L^4 / (384 D)."""
    return 5.0 * q_pa * span_m**4 / (384.0 * d_nm)


def flaw_strength_pa(toughness_pa_sqrt_m: float, flaw_m: float, geometry_factor: float = 1.12) -> float:
    """The stress at which a surface flaw of depth a grows: K_IC / (Y sqrt(pi a)) (linear elastic fracture mechanics)."""
    return toughness_pa_sqrt_m / (geometry_factor * math.sqrt(math.pi * flaw_m))


def equivalent_radius_m(contact_radius_m: float, thickness_m: float) -> float:
    """The radius the point-load stress is taken at: ``sqrt(1.6 c^2 + t^2) - 0.675 t`` for ``c < 1.724 t``
    (Timoshenko's thick-plate correction), else ``c``."""
    c, t = contact_radius_m, thickness_m
    if c >= THICK_PLATE_RATIO * t:
        return c
    return math.sqrt(1.6 * c * c + t * t) - 0.675 * t


def point_load_coefficient_pa_per_n(thickness_m: float, poisson: float) -> float:
    """``3 (1 + nu) / (2 pi t^2)``: the point-load field's stress per newton per unit of ``ln(r1 / r2)``."""
    return 3.0 * (1.0 + poisson) / (2.0 * math.pi * thickness_m**2)


def clamped_disc_centre_stress_pa(
    force_n: float, radius_m: float, contact_radius_m: float, thickness_m: float, poisson: float
) -> float:
    """Theory: the stress under a central load on a clamped circular plate, ``3 F (1 + nu) / (2 pi t^2) ln(a / r0)``
    (Timoshenko and Woinowsky-Krieger, section 19): the check of :data:`glasstwin.bending.contact.GRID_REACH`."""
    r0 = equivalent_radius_m(contact_radius_m, thickness_m)
    return force_n * point_load_coefficient_pa_per_n(thickness_m, poisson) * math.log(radius_m / r0)
