"""The stages of a run, each typed in and a frozen result out (as ruckig's InputParameter and
OutputParameter), serialised once into the report at the end:

``load`` (options, map, problem or path, limits, robot, outputs: all checked before any work)
-> ``plan`` (a planner's ``Result``, or someone's path) -> ``verify`` (both checkers' verdict on
every segment) -> ``execute`` (ruckig timing and the rollout) -> ``fly`` (a vehicle in
PyBullet's physics, for a flown robot) -> ``render`` (frames, animations, plot, viewer) ->
``report`` (the JSON, the CSVs). ``sim.pipeline`` runs them in that order for ``sim.run``
(a planner) and ``sim.validate`` (a path from a file).
"""

__all__ = ["load", "plan", "verify", "execute", "fly", "render", "report"]
