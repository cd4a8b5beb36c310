"""csad_bringup: The closed loop: the graph's description (pipeline: the run script's
commands, the in-process graph, the launch file and the twin's order of calls), profiles, the
offline twin, the thesis campaign."""
