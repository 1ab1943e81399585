"""Chapter 6: the simulated hippocampus on ARNE (sections 6.1-6.3, figures 6.1-6.4).

- :mod:`.frames` -- the coordinate conversion of 6.1.3 (map-maker's map to robot-centred
  coordinates rotated by the head-direction angle, and back) and the overhead camera of
  6.1.2 that detects the goal.
- :mod:`.place` -- place units (6.2.1): naive or trained, the free-space and line scores
  built on the overlap function of figure 6.1, firing above 0.6, and the head-direction
  search over 32 angles (6.3).
- :mod:`.recall` -- recalled maps merged into the map-maker's map as *provisional*
  elements, deleted when sonar contradicts them (6.2.1).
- :mod:`.modes` -- the behavioural modes of 6.3 and figure 6.4 and their running averages.
- :mod:`.control` -- ARNE's control system (figure 6.2) driving a robot in closed loop.
"""

from thesis_lib.hippocampus.frames import LocalMap, egocentric_map, room_map
from thesis_lib.hippocampus.modes import EXPLORATION, ORIENTATION, RECALL, ModeParams, next_mode
from thesis_lib.hippocampus.place import Hippocampus, HippocampusParams, PlaceUnit

__all__ = ["LocalMap", "egocentric_map", "room_map", "Hippocampus", "HippocampusParams",
           "PlaceUnit", "ModeParams", "next_mode", "ORIENTATION", "EXPLORATION", "RECALL"]
