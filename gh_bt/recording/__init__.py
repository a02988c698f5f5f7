"""Recordings and the live view: what the robot saw and did, as ROS 2 messages.

* :mod:`gh_bt.recording.schemas` -- the ``ros2msg`` definitions of the recorded types;
* :mod:`gh_bt.recording.messages` -- ROS 2 messages as dicts, built from gh-bt's types;
* :mod:`gh_bt.recording.channels` -- the channels, and ticks and events turned into messages;
* :mod:`gh_bt.recording.tree_text` -- the tree as text, captured cheaply on the tick;
* :mod:`gh_bt.recording.recorder` -- the tick observer and its writer thread;
* :mod:`gh_bt.recording.mcap_file` -- the MCAP file (ROS 2 profile, zstd chunks);
* :mod:`gh_bt.recording.live` -- the Foxglove WebSocket server;
* :mod:`gh_bt.recording.replay` -- perception run again on a recording's depth frames.

Nothing is imported here: the command line loads what a command needs when it runs.
"""

__all__: list[str] = []
