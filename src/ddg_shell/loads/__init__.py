"""Loads beyond dead nodal forces: follower pressure, body and line loads, follower end moments.

Every load is a ``Form`` (energy, exact gradient and symmetric Hessian) with a
``scale`` attribute, the load factor a continuation sets.  ``solve_at_volume``
traces pressure-volume curves past limit points (volume control).
"""

from .distributed import BodyLoad, LineLoad, edges_of
from .moment import FollowerMoment
from .pressure import Pressure
from .supports import sphere_supports
from .volume_control import VolumeControlResult, solve_at_volume

__all__ = ["Pressure", "BodyLoad", "LineLoad", "FollowerMoment", "edges_of", "solve_at_volume",
           "VolumeControlResult", "sphere_supports"]
