"""OMPL's RRTConnect set up the way most users set it up (planners.peers.ompl_as_usually_set_up)."""
from planners.peers import ompl_as_usually_set_up


def naive_rrtconnect_path(world_map, start, goal, time_s=2.0):
    return ompl_as_usually_set_up(world_map, start, goal, time_s=time_s)
