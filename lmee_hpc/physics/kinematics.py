"""Kinematics and the constitutive law, as UFL expressions (dimensionless: lengths / R, stress / μ).

Elastomer and (soft-solid model of the) liquid metal are incompressible neo-Hookean,

    W(F) = μ/2 (Ī₁ − 3),   Ī₁ = J^(−2/3) tr(FᵀF),   J = det F,

with the constraint J = 1 imposed by a pressure multiplier p (positive in compression):

    Π(u, p) = ∫ W(F) dV − ∫ p (J − 1) dV.

The first Piola–Kirchhoff stress is P = ∂W/∂F − p J F⁻ᵀ; its Cauchy stress is μ·dev(B̄) − p·I.
"""

from __future__ import annotations

import ufl


def deformation_gradient(u):
    """F = I + ∇u (∇ with respect to reference coordinates)."""
    return ufl.Identity(len(u)) + ufl.grad(u)


def isochoric_neo_hookean(F, mu):
    """Strain energy density μ/2 (J^(−2/3) tr C − 3), in units of the mesh's μ."""
    J = ufl.det(F)
    return 0.5 * mu * (J ** (-2.0 / 3.0) * ufl.tr(F.T * F) - 3.0)


def pulled_back_conductivity(F):
    """σ_ref/σ = J F⁻¹F⁻ᵀ: the conductivity of the deformed body seen on the reference mesh.

    With it, ∫_Ω0 (J F⁻¹F⁻ᵀ ∇_X φ)·∇_X φ dV equals ∫_Ω (∇_x φ)·(∇_x φ) dv on the deformed body,
    so electrostatics runs on the undeformed mesh with no mesh motion.
    """
    J = ufl.det(F)
    Finv = ufl.inv(F)
    return J * Finv * Finv.T
