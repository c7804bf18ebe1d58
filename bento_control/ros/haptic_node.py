"""Haptic feedback node ``haptic_feedback`` (entry point ``bento-haptic``).

In:  /bento/learning/autonomous_switch (sensor_msgs/Joy: axes[0] = the switch prediction
     of the last-moved joint's GVF — the one that decides), /bento/switching/state (its
     ``step_switches`` tell an automatic switch).
Out: /bento/feedback/haptic (sensor_msgs/JoyFeedbackArray: RUMBLE id 0 with the vibration
     intensity, LED id 0 on after an automatic switch), /bento/feedback/vibration (its
     stamped twin, sensor_msgs/Joy: axes = [vibration, led], which lockstep consumers such
     as the simulated user wait on), /joy/set_feedback (sensor_msgs/JoyFeedback RUMBLE, for
     the ROS ``joy`` driver to rumble a real gamepad), and with ``serial_port`` set, one
     protocol line per step to a vibration-motor board (see ``bento_control.core.haptic``).

``enabled: false`` is the paper's without-feedback condition (everything 0). Lockstep:
step k is answered when the prediction of k and the switching state of k-1 are in. Real
time: each prediction is answered at once, an automatic switch lights the LED at once, and
no prediction for ``stale_after`` s turns vibration and LED off.
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import Joy, JoyFeedback, JoyFeedbackArray

from bento_control.core.haptic import HapticMapper, HapticSettings, serial_line
from bento_control.graph import topics
from bento_control.graph.lockstep import StepInputs
from bento_control.ros.common import (NS_PER_S, STEP_QOS, SubscriptionPump, key_values, main_for,
                                      set_stamp, stamp_ns, steady_timer)


class HapticNode(Node):
    def __init__(self) -> None:
        super().__init__("haptic_feedback")
        d = self.declare_parameter
        self.mapper = HapticMapper(HapticSettings(
            enabled=bool(d("enabled", True).value), gain=d("gain", 1.0).value,
            floor=d("floor", 0.05).value, led_hold=d("led_hold", 0.5).value))
        self.lockstep = bool(d("lockstep", True).value)
        self.serial_port = d("serial_port", "").value
        self.baudrate = d("baudrate", 115200).value
        self.serial = None
        self._serial_retry = 0.0
        self.inputs = StepInputs(["prediction"], ["state"], round(d("dt", 0.05).value * NS_PER_S))
        self.haptic_pub = self.create_publisher(JoyFeedbackArray, topics.HAPTIC, STEP_QOS)
        self.vib_pub = self.create_publisher(Joy, topics.VIBRATION, STEP_QOS)
        self.joy_pub = self.create_publisher(JoyFeedback, "/joy/set_feedback", 10)
        subs = [self.create_subscription(Joy, topics.AUTONOMOUS_SWITCH, self.on_prediction, STEP_QOS),
                self.create_subscription(DiagnosticArray, topics.SWITCHING_STATE, self.on_state,
                                         STEP_QOS)]
        self._last_prediction = float("nan")
        self.stale_after = d("stale_after", 0.25).value
        self._last_input, self._stale = time.monotonic(), False
        if self.lockstep:
            self.pump = SubscriptionPump(self, subs)
        else:
            self.stale_timer = steady_timer(self, 0.05, self.check_stale)

    def on_prediction(self, msg: Joy) -> None:
        p = float(msg.axes[0]) if msg.axes else float("nan")
        if self.lockstep:
            self._put("prediction", msg, p)
        else:
            self._last_prediction, self._last_input, self._stale = p, time.monotonic(), False
            self.run(stamp_ns(msg.header.stamp), p, False)

    def on_state(self, msg: DiagnosticArray) -> None:
        auto = "auto:" in key_values(msg).get("step_switches", "")  # any automatic switch
        if self.lockstep:
            self._put("state", msg, auto)
        elif auto:  # real time: light the LED now, with the last prediction's vibration
            t_ns = stamp_ns(msg.header.stamp)
            self.mapper.auto_switch(t_ns / NS_PER_S)
            self.run(t_ns, self._last_prediction, False)

    def check_stale(self) -> None:
        """Real time: no prediction for stale_after s -> vibration and LED off (once)."""
        if not self._stale and time.monotonic() - self._last_input > self.stale_after:
            self._stale = True
            self._last_prediction = float("nan")
            self.mapper.auto_switch(-float("inf"))  # LED off
            self.get_logger().warning(f"haptic: no prediction for {self.stale_after} s: off")
            self.run(self.get_clock().now().nanoseconds, float("nan"), False)

    def _put(self, name, msg, value) -> None:
        for t_ns, v in self.inputs.feed(name, stamp_ns(msg.header.stamp), value):
            self.run(t_ns, v["prediction"], bool(v["state"]))

    def run(self, t_ns: int, prediction: float, auto: bool) -> None:
        vibration, led = self.mapper.step(t_ns / NS_PER_S, prediction, auto)
        msg = JoyFeedbackArray(array=[
            JoyFeedback(type=JoyFeedback.TYPE_RUMBLE, id=0, intensity=float(vibration)),
            JoyFeedback(type=JoyFeedback.TYPE_LED, id=0, intensity=float(led))])
        self.haptic_pub.publish(msg)
        twin = Joy(axes=[float(vibration), float(led)])
        set_stamp(twin.header.stamp, t_ns)
        self.vib_pub.publish(twin)
        self.joy_pub.publish(JoyFeedback(type=JoyFeedback.TYPE_RUMBLE, id=0,
                                         intensity=float(vibration)))
        if self.serial_port:
            self.write_serial(serial_line(vibration, led))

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
