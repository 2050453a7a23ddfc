"""Illumination: light direction (spec eq. 3.3) and the intensity scale (section 3.3, appendix B).

Non-dimensionalization (spec section 3.3): lengths are measured in units of
the film radius ``r`` (1 cm in the thesis), so the disc has radius 1 and the
30 um film has thickness ``3e-3``.  The spontaneous curvature induced by an
intensity ``I_tilde`` (W/m^2) is ``alpha I_tilde`` (1/m); in units of ``1/r``
it is ``alpha I_tilde r = I_tilde / I_ref = I``, the non-dimensional intensity
used throughout chapter 3, with ``I_ref = 1 / (r alpha) = 515 W/m^2`` (eq. B.3).
"""

from __future__ import annotations

import numpy as np

#: Photo-mechanical coupling constant alpha of the thesis's film (m/W), eq. B.2.
ALPHA = 0.194
#: Reference intensity I_ref = 1 / (r alpha) for r = 1 cm (W/m^2), eq. B.3.
I_REF = 515.0


def light_direction(psi: float, theta: float = 0.0) -> np.ndarray:
    """Unit propagation direction ``m = (sin psi cos theta, sin psi sin theta, -cos psi)`` (eq. 3.3).

    ``psi`` (radians) is the angle from the vertical z axis, ``theta`` (radians)
    the in-plane direction from the x axis.  ``psi = 0`` is light travelling
    straight down (source above the x-y plane).
    """
    return np.array([np.sin(psi) * np.cos(theta), np.sin(psi) * np.sin(theta), -np.cos(psi)])


def coupling_constant(photocompliance: float, penetration_depth: float, thickness: float) -> float:
    """Magnitude of alpha = -12 c_p / t^3 * int_{-t/2}^{t/2} exp(-(t/2 - z)/d) z dz (spec eq. B.1), in m/W.

    ``photocompliance`` c_p in m^2/W (the *contractile* strain per unit
    intensity), ``penetration_depth`` d and ``thickness`` t in m; the lit face
    is at ``z = t/2``.  The integral is evaluated in closed form.  It is
    positive, so eq. B.1's minus sign only records that the lit side contracts;
    the curvature it produces bends the film toward the light, which is the
    sign convention of ``PhotoactiveShell``.  Returns the positive magnitude:
    the thesis's values (c_p = 5.4e-5 m^2/W, d = 0.56 um, t = 30 um) give 0.194 m/W.
    """
    c_p, d, t = float(photocompliance), float(penetration_depth), float(thickness)
    # int_{-t/2}^{t/2} z exp((z - t/2)/d) dz = d (t/2 - d) - d (-t/2 - d) exp(-t/d)
    integral = d * (t / 2 - d) + d * (t / 2 + d) * np.exp(-t / d)
    return 12.0 * c_p / t**3 * integral


def reference_intensity(length: float = 0.01, alpha: float = ALPHA) -> float:
    """I_ref = 1 / (length * alpha) in W/m^2 (spec eq. B.3); 515 W/m^2 for the 1 cm radius."""
    return 1.0 / (float(length) * float(alpha))


def nondimensional_intensity(intensity_w_per_m2: float, length: float = 0.01, alpha: float = ALPHA) -> float:
    """Non-dimensional intensity ``I = I_tilde / I_ref`` of a physical intensity (W/m^2)."""
    return float(intensity_w_per_m2) / reference_intensity(length, alpha)
