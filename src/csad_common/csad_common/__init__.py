"""csad_common: ROS 2 helpers shared by the csad-dp nodes: parameters from config dataclasses, diagnostics, QoS, executors, message conversion."""
