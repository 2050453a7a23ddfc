"""Analytical and published reference solutions used by the validation suites.

``tape_spring``: Calladine's fold moments and Wuest's uniform-bending
moment-curvature curve with its Maxwell propagation moment (spec appendix C).
"""

from . import tape_spring

__all__ = ["tape_spring"]
