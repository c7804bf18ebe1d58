"""The switching system around the learners: the controller and its signals (``core``,
``devices``), the graph (``graph``: topics, the step, the codec, plan, lockstep), its roles
(``roles``) and their two drivers — the ROS nodes (``ros``) and the in-process engine
(``engine``) — bags (``bag``), the launcher (``launch``), evaluation (``evaluation``),
introspection (``introspect``), benchmarks (``bench``) and the ``bento`` command (``cli``).
See docs/architecture.md."""
