"""``ros2 launch csad_bringup four_corner.launch.py profile:=lab2 controller:=l1 handling:=mrs``

The 4-corner graph of ``csad_bringup.pipeline`` (the same nodes, parameters and remaps as
``scripts/run_4corner.sh`` starts with ``ros2 run``). Arguments: ``profile`` (name or .yaml
file), ``mode`` (lockstep / realtime), ``controller``, ``handling``, ``seed``, ``run_dir``
(adds the recorder and the metrics' files), ``live_port`` (adds the live view). Needs a full
Jazzy install (``launch``, ``launch_ros``); the run script is the supported way here and also
checks the domain, stops the graph at the end and evaluates the bag.
"""
import launch.actions
import launch.substitutions
import launch_ros.actions

from csad_bringup.pipeline import launch_description


def generate_launch_description():
    return launch_description(launch, launch_ros)
