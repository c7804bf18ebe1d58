"""Node ``live`` (``bento-live``): the live view alone, without a bag.

The recorder node without its recorder (:func:`bento_control.bag.ros.recorder_node.live_main`):
it subscribes raw to every ``/bento`` topic and ``/diagnostics`` and relays them to a Foxglove
WebSocket server (:class:`bento_control.live.server.LiveServer`). Parameters: ``live_port``
(default 8765), ``live_host`` (default 127.0.0.1), ``prefixes``, ``topics``, ``exclude``,
``depth`` (default 100), ``use_sim_time``. ``bento launch --live`` serves the view from the
recorder instead, and starts this node only for a session that is not recorded.
"""
from bento_control.bag.ros.recorder_node import live_main as main

if __name__ == "__main__":
    main()
