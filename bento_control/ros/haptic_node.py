"""Haptic feedback node ``haptic_feedback`` (entry point ``bento-haptic``).

The haptic role (:mod:`bento_control.roles.haptic`) under the generic driver
(:mod:`bento_control.ros.driver`), and with ``serial_port`` set, one protocol line per step
to a vibration-motor board (see ``bento_control.core.haptic``).

In:  /bento/learning/autonomous_switch (sensor_msgs/Joy: axes[0] = the switch prediction
     of the last-moved joint's GVF — the one that decides), /bento/switching/state (its
     ``step_switches`` tell an automatic switch).
Out: /bento/feedback/haptic (sensor_msgs/JoyFeedbackArray: RUMBLE id 0 with the vibration
     intensity, LED id 0 on after an automatic switch), /bento/feedback/vibration (its
     stamped twin, sensor_msgs/Joy: axes = [vibration, led], which lockstep consumers such
     as the simulated user wait on), /joy/set_feedback (sensor_msgs/JoyFeedback RUMBLE, for
     the ROS ``joy`` driver to rumble a real gamepad).

``enabled: false`` is the paper's without-feedback condition (everything 0). Lockstep: as
:mod:`bento_control.graph.step` defines the step. Real time: each prediction is answered at
once, an automatic switch lights the LED at once, and no prediction for ``stale_after`` s
turns vibration and LED off.
"""
from __future__ import annotations

import time

from bento_control.core.haptic import serial_line
from bento_control.graph import topics
from bento_control.ros.common import main_for
from bento_control.ros.driver import RoleNode


class HapticNode(RoleNode):
    ROLE = "haptic"

    def __init__(self) -> None:
        super().__init__()
        self.serial_port, self.baudrate = self.p["serial_port"], self.p["baudrate"]
        self.serial = None
        self._serial_retry = 0.0

    def publish(self, t_ns: int, outputs) -> None:
        super().publish(t_ns, outputs)
        if self.serial_port:
            for topic, value in outputs:
                if topic == topics.VIBRATION:
                    self.write_serial(serial_line(*value.axes))

    def write_serial(self, line: bytes) -> None:
        now = time.monotonic()
        if self.serial is None:
            if now < self._serial_retry:
                return
            try:
                import serial
                self.serial = serial.serial_for_url(self.serial_port, baudrate=self.baudrate,
                                                    timeout=0, write_timeout=0)
                self.get_logger().info(f"haptic: writing to {self.serial_port}")
            except (OSError, ValueError) as err:  # serial.SerialException is an OSError
                self.get_logger().error(f"haptic: cannot open {self.serial_port}: {err}; "
                                        "retrying every 1 s")
                self._serial_retry = now + 1.0
                return
        try:
            self.serial.write(line)
        except OSError as err:
            self.get_logger().error(f"haptic: {self.serial_port} failed ({err}); reopening")
            self.serial.close()
            self.serial = None
            self._serial_retry = now + 1.0


main = main_for(HapticNode)

if __name__ == "__main__":
    main()
