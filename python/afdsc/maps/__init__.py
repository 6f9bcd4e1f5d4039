"""Map formats: Moving AI benchmarks, ROS map_server occupancy maps, Nav2-style inflated costmaps."""

from afdsc.maps.movingai import MovingAIMap, Scenario, read_map, read_scenarios

__all__ = ["MovingAIMap", "Scenario", "read_map", "read_scenarios"]
