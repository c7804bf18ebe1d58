"""The Bento Arm: its joints (``joints``), the PyBullet model (``arm``, ``urdf/``) and the
simulated user (``user``). ROS-free; imports nothing of the other two packages."""
