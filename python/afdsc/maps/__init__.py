"""Map formats: Moving AI benchmarks, ROS map_server occupancy maps, Nav2-style inflated costmaps."""

from afdsc.maps.costmap import Costmap, InflationConfig, costs_from_occupancy, inflate, inflate_occupancy
from afdsc.maps.frame import MapFrame
from afdsc.maps.movingai import MovingAIMap, Scenario, read_map, read_scenarios
from afdsc.maps.rosmap import MapMetadata, OccupancyMap, read_rosmap, write_rosmap

__all__ = [
    "Costmap",
    "InflationConfig",
    "MapFrame",
    "MapMetadata",
    "MovingAIMap",
    "OccupancyMap",
    "Scenario",
    "costs_from_occupancy",
    "inflate",
    "inflate_occupancy",
    "read_map",
    "read_rosmap",
    "read_scenarios",
    "write_rosmap",
]
