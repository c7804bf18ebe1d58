"""ros2-style introspection of the live graph (bento topic, bento node)."""
