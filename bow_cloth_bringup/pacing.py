"""The real-time factors the main job and the fault suite ask of the fake BOW (sim seconds per wall second).

On 2 cores the whole graph cannot keep up with the simulation: free-running, the physics thread runs ahead
of the controllers' executor, and a run's result measures the machine (``docs/performance.md``).
"""

# below the ~0.4 the graph sustains in one process here: controller lag then stays what the robot would see
PACED_RTF = 0.3
# likewise, so that reaction times in sim time measure the nodes rather than the scheduler
FAULT_RTF = 0.25
