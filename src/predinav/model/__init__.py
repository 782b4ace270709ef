"""The navigation model of Sec. 3-4: head direction, place and grid cells, the graph.

It never imports the simulator: contexts are its only input.
"""

from predinav.model.fusion import FilterState, SelfMotionFilter
from predinav.model.graph import GraphError, NavigationGraph, Reach
from predinav.model.grid_module import GridModule, ModuleMatch
from predinav.model.head_direction import HeadDirectionCells
from predinav.model.navigator import Estimate, Event, LostState, Navigator
from predinav.model.params import (
    FusionParams,
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    ParameterError,
    PlaceCellParams,
    RelocalisationParams,
)
from predinav.model.place_cell import PlaceCell

__all__ = [
    "Estimate",
    "Event",
    "FusionParams",
    "GraphError",
    "GraphParams",
    "RelocalisationParams",
    "GridModule",
    "GridModuleParams",
    "HeadDirectionCells",
    "HeadDirectionParams",
    "ModuleMatch",
    "NavigationGraph",
    "FilterState",
    "SelfMotionFilter",
    "LostState",
    "Navigator",
    "NavigatorParams",
    "ParameterError",
    "PlaceCell",
    "PlaceCellParams",
    "Reach",
]
