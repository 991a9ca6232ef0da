# rosbag2 player (quad_control/nodes/bag_player.py): any rosbag2 bag (MCAP or sqlite3,
# metadata versions 4-9, see quad_control/bag/README.md) replayed onto its topics as recorded
# (raw CDR, publisher QoS = the first offered profile stored in the bag).
# bag: bag folder, metadata.yaml, .mcap or .db3 (required).
# topics: topics to play ([] = all); remap: ["from:=to", ...] (bag topic -> published topic).
# rate: playback speed factor (1.0 = original timing); as_fast_as_possible ignores it.
# publish_clock: publish /clock with the bag time of each message (unless the bag's own /clock
# is played). wait_for_subscribers: before playing, wait until every played topic has at least
# this many matched subscriptions (0: start at once). start_delay_s: wall time [s] to wait
# after that. exit_when_done: stop the node (exit 0) when the bag is played out.
bag_player:
  ros__parameters:
    bag: ""
    topics: []
    remap: []
    rate: 1.0
    as_fast_as_possible: false
    publish_clock: true
    wait_for_subscribers: 0
    start_delay_s: 0.0
    exit_when_done: true
