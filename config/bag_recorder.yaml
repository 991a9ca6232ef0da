# rosbag2 recorder (quad_control/nodes/bag_recorder.py): the serialized CDR of every message as
# received, MCAP (metadata version 9, Jazzy type store) or sqlite3.
# output: bag folder to create (must not exist; "" = bag_<UTC date-time> in the working folder).
# topics: topics to record ([] = every topic discovered, minus exclude_topics).
# Log time of a message = its header stamp (simulated time of the sample) when the type starts
# with a std_msgs/Header (and the /clock value for rosgraph_msgs/Clock); otherwise the /clock
# value last received; before any /clock message, the wall clock. No wall time is used for a
# stamped message, so a lockstep run gives the same bag content run after run.
# Units: discovery_period_s, flush_period_s [s] of wall time.
bag_recorder:
  ros__parameters:
    output: ""
    storage: mcap
    topics: []
    exclude_topics: ["/rosout", "/parameter_events"]
    discovery_period_s: 0.1
    flush_period_s: 0.5
    queue_depth: 10000
