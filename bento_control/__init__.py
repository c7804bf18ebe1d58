"""The switching system around the learners: the controller and its signals (``core``,
``devices``), the graph (``graph``: topics, plan, lockstep), its ROS nodes (``ros``), bags
(``bag``), the launcher (``launch``), evaluation (``evaluation``), introspection
(``introspect``), benchmarks (``bench``), the ROS-free loop (``engine``) and the ``bento``
command (``cli``). See docs/architecture.md."""
