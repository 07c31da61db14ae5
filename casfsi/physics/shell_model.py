"""The parts of a shell model for casfsi.model.assembly (docs/physics.md §1, §3.1, §4.1, §5.2, §6).

:func:`shell_model_parts` returns the modal basis (with the û auxiliary coordinates when the
axial correction is on), the energy terms of :mod:`shell`, :mod:`shell_fluid` and
:mod:`shell_loads` (plus the pulse-wave additions of :mod:`pulse_wave` for a finite wave
speed, docs/physics.md §7), and the callable a(q) giving the û amplitudes (z indices 2N + j).
"""
from __future__ import annotations

from ..model.basis import Shape, shell_basis
from ..model.quadrature import Profile
from . import pulse_wave, shell, shell_fluid, shell_loads


def _theta_profile(k: int, family: str) -> Profile:
    """cos kθ / sin kθ on [0, 2π] (J = 2k), 1 for k = 0."""
    if k == 0:
        return Profile.polynomial([1.0])
    return Profile.trig(family, 2 * k)


def axial_correction_shapes(modes, L: float) -> tuple:
    """Shapes g_e(x) Θ_k(θ) of the û modes (field u) for ``ModalBasis.with_auxiliary``."""
    out = []
    for md in modes:
        coefs = shell.g0_poly(L) if md.end == "0" else shell.gL_poly(L)
        out.append(Shape("u", Profile.polynomial(coefs), _theta_profile(md.k, md.family)))
    return tuple(out)


def shell_basis_of_case(case):
    """The modal basis of a shell case, without û (docs/physics.md §3.1)."""
    s = case.structure
    u_axial = "sin" if s.axial_end == "sine" else "cos"
    return shell_basis(float(s.L), case.basis.coordinates, imperfection=case.imperfection.w0,
                       u_axial=u_axial)


def shell_model_parts(case):
    """(basis, terms, aux) of a shell case for ``casfsi.model.assembly.build_model``.

    aux is None without û; else q -> SX amplitudes of the û modes
    (:func:`casfsi.physics.shell.axial_correction_amplitudes`), the basis carrying the
    matching auxiliary shapes. The axial correction assumes the cos basis of u
    (u,x = 0 at the ends); with ``axial_end = "sine"`` it is refused.
    """
    s = case.structure
    basis = shell_basis_of_case(case)
    aux = None
    if shell.uses_axial_correction(case):
        if s.axial_end == "sine":
            raise ValueError("structure.axial_correction: derived for the cos basis of u; "
                             "not available with axial_end = 'sine'")
        coords = tuple(case.basis.coordinates)
        imp = tuple(case.imperfection.w0)
        modes = shell.axial_correction_modes(coords, imp)
        basis = basis.with_auxiliary(axial_correction_shapes(modes, float(s.L)))
        L = float(s.L)

        def aux(q):
            return shell.axial_correction_amplitudes(coords, q, L, modes, imp)
    terms = (shell.shell_energy_terms(case) + shell_fluid.shell_fluid_terms(case)
             + shell_loads.shell_load_terms(case)
             + pulse_wave.pulse_wave_terms(case, basis, aux))
    return basis, terms, aux

