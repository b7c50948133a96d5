"""The MuJoCo bridge: a simulated JACO arm, forque, wrist camera and plate that speak the
real drivers' ROS 2 topics, so the feeding graph runs end to end without a robot.

Modules: ``ros2_types`` (ROS 2 messages for Cyclone DDS, shared with the tests), ``foods``
(the 16 food kinds), ``scene`` (scene files and the random plate generator), ``sim`` (the
MuJoCo model, trajectory following, F/T sensing, skewering), ``transport`` (DDS topics and
the tare service), ``__main__`` (the node).
"""
