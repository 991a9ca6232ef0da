"""Running ROS graphs from Python: node processes on an isolated, localhost-only domain
(:class:`RosGraph`), the experiment pipeline (:mod:`quad_control.ros.pipeline`) and the bare
ring of the benchmark (:mod:`quad_control.ros.ring`). The experiment runner and the
topic-level tests use the same :class:`RosGraph`.

Example (pytest)::

    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from quad_control.ros import RosGraph

    def test_mixer_hover():
        with RosGraph() as g:                      # unique ROS_DOMAIN_ID, localhost only
            g.start("mixer")                       # a node process, as `ros2 run` would
            motors = g.subscribe("/motors/command", JointState)
            g.wait_for_subscriber("/control/wrench_demand")
            msg = WrenchStamped(); msg.wrench.force.z = 19.62
            g.publish("/control/wrench_demand", msg)
            out = motors.wait_for(1, timeout=10.0)
            assert max(abs(e - 4.905) for e in out[0].effort) < 1e-12
        # every process is stopped (SIGINT, then SIGKILL) even if the test failed
"""

from quad_control.ros.graph import NodeProcess, RosGraph, Subscription, free_domain_id

__all__ = ["NodeProcess", "RosGraph", "Subscription", "free_domain_id"]
