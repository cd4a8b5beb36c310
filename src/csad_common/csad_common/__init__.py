"""csad_common: the ROS 2 helpers shared by the csad-dp nodes: parameters from config
dataclasses, diagnostics, QoS, executors, message and stamp conversion, the start barrier."""
