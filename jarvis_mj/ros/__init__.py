"""ROS 2 bags in and out: ``jarvis-mj perceive BAG`` runs perception on a recording (a real
robot's or an exported episode's), and ``episode --mcap PATH`` writes an episode as the MCAP bag a
real robot of this kind would record. Pure Python (``rosbags``): no ROS installation.

* :mod:`jarvis_mj.ros.names`: the topics, frames and joints;
* :mod:`jarvis_mj.ros.messages`: depth images, camera info, transforms and stamps;
* :mod:`jarvis_mj.ros.tf`: a tf2-like transform buffer;
* :mod:`jarvis_mj.ros.bag`: a bag's depth frames with the skeleton and joint state at each;
* :mod:`jarvis_mj.ros.perceive`: the Perceiver over them, JSON lines and a Rerun recording;
* :mod:`jarvis_mj.ros.export`: an episode observer writing the MCAP bag.
"""

from __future__ import annotations

from jarvis_mj.ros.bag import BagFrame, BagOptions, BagTruncated, read_frames
from jarvis_mj.ros.export import BagWriter, McapRecorder
from jarvis_mj.ros.messages import BagError
from jarvis_mj.ros.perceive import BagPerception, PerceiveSummary, perceive_bag
from jarvis_mj.ros.tf import TfBuffer, TfError

__all__ = [
    "BagError",
    "BagFrame",
    "BagOptions",
    "BagPerception",
    "BagTruncated",
    "BagWriter",
    "McapRecorder",
    "PerceiveSummary",
    "TfBuffer",
    "TfError",
    "perceive_bag",
    "read_frames",
]
