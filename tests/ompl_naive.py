"""OMPL's RRTConnect set up the way most users set it up: a state validity checker only, so its
default DiscreteMotionValidator samples each motion (at 1 % of the space's extent). Test helper."""
import numpy as np


def naive_rrtconnect_path(world_map, start, goal, time_s=2.0):
    """(K, 3) path or None; the validity checker is the exact point test on the map's boxes."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    from planners.collision import points_free

    ou.setLogLevel(ou.LogLevel.LOG_NONE if hasattr(ou, "LogLevel") else ou.LOG_NONE)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(world_map.boundary[i]))
        bounds.setHigh(i, float(world_map.boundary[i + 3]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: bool(points_free(world_map, [[s[0], s[1], s[2]]])[0]))
    si.setup()
    pdef = ob.ProblemDefinition(si)
    a, b = space.allocState(), space.allocState()
    for i in range(3):
        a[i], b[i] = float(start[i]), float(goal[i])
    pdef.setStartAndGoalStates(a, b)
    planner = og.RRTConnect(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    planner.solve(float(time_s))
    if not pdef.hasExactSolution():
        return None
    path = pdef.getSolutionPath()
    return np.array([[path.getState(k)[i] for i in range(3)] for k in range(path.getStateCount())])
