"""Initialisation from the images alone: the pose of a frame without any prior (``init=auto``,
:func:`~suittrack.initialize.auto.auto_init`, whose module docstring has the method).

Modules, one per step: :mod:`.hull` (the visual hull), :mod:`.chamfer` (the chain fitted to the hull),
:mod:`.grid_score` (refinement by the tracker, crosses explained), :mod:`.limb_search` (limb by limb on the grid),
:mod:`.limbs` (a chain's limbs and angle grids), :mod:`.config` (options and result).
"""

from suittrack.initialize.auto import auto_init
from suittrack.initialize.chamfer import fit_chain_to_points
from suittrack.initialize.config import InitConfig, InitResult
from suittrack.initialize.hull import visual_hull

__all__ = ["InitConfig", "InitResult", "auto_init", "fit_chain_to_points", "visual_hull"]
