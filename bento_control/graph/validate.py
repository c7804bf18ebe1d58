"""What a consumer may use of a topic's value and stamp (ROS-free): the graph's input rules.

Every input of a ROS node goes bytes -> :func:`bento_control.graph.codec.decode` ->
:func:`value` (through its role's :meth:`~bento_control.roles.base.Role.check`) -> in real
time :func:`stamp`; evaluation (:func:`bento_control.evaluation.recording.load`) and the
launcher's monitor read what they keep of a bag or a session the same way. A broken rule
raises :class:`~bento_control.graph.errors.InputError`; its ``kind`` (one of
:data:`~bento_control.graph.errors.KINDS`) names the rule, and the node drops the message and
counts it by (topic, kind). One defect is *tolerated*: a non-finite stick on the user
command, which the controller answers by stopping (velocity 0) at once; :func:`value` returns
its kind, the node counts it and uses the message.

The rules, topic by topic, are in docs/topics.md ("Bad input"). Limits come from the arm's
description (:mod:`bento_sim.joints`): a value is **out of range** when it lies further
outside its range than the range is wide (:func:`widened`: a position beyond
[low - (high - low), high + (high - low)], a velocity or effort beyond 3 x its limit, a
proportional command beyond +-3, a 0..1 quantity outside [-1, 2]): more than the physics can
overshoot, so a unit or encoding error. What lies within is a command the arm clamps to its
limits (:meth:`bento_sim.arm.ArmSim.command_vector`) or a measurement its consumers take as
it is. NaN is allowed only where a topic defines it: a velocity command's position and
effort (not commanded), a stale prediction (joint predictions' position, the
autonomous-switch request's axes).
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from bento_control.graph import topics
from bento_control.graph.errors import (EMPTY, FUTURE_STAMP, JOINT_ORDER, MALFORMED, NON_FINITE,
                                        OLD_STAMP, OUT_OF_ORDER, OUT_OF_RANGE, REPEATED_JOINT,
                                        UNKNOWN_JOINT, WRONG_LENGTH, InputError)
from bento_control.graph.codec import decode as codec_decode
from bento_control.graph.values import Axes, Named, Status, parse_switches
from bento_control.units import NS_PER_S
from bento_sim.joints import EFFORT_LIMIT, JOINTS, POSITION_HIGH, POSITION_LOW, VELOCITY_LIMIT
from bento_control.graph.nodes import NODE_OF

#: How far a stamp may be ahead of the reader's clock where the reader has no maximum input
#: age of its own (the launcher's monitor, evaluation): the nodes' default one, 0.25 s.
AHEAD_NS = 250_000_000
#: The switching state's keys that are counts or seconds (the launcher adds them up).
COUNT_KEYS = ("manual_switches", "autonomous_switches", "sequences", "time_switching_s")
SWITCH_KINDS = ("manual", "auto")


def widened(low, high) -> tuple[np.ndarray, np.ndarray]:
    """The range ``[low, high]`` widened by its own width on each side: beyond it a value
    is out of range."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    return low - (high - low), high + (high - low)


_V = np.asarray(VELOCITY_LIMIT, float)
_E = np.asarray(EFFORT_LIMIT, float)
POSITION_BOUNDS = widened(POSITION_LOW, POSITION_HIGH)
VELOCITY_BOUNDS = widened(-_V, _V)
EFFORT_BOUNDS = widened(-_E, _E)
PROPORTIONAL_BOUNDS = widened(-1.0, 1.0)
UNIT_BOUNDS = widened(0.0, 1.0)  #: envelopes, vibration, LED
_PLURAL = {"position": "positions", "velocity": "velocities", "effort": "efforts"}


# -- pieces -------------------------------------------------------------------------------
def _names(v: Named, every_joint: bool, order: bool = False) -> list[int]:
    """The joint index of each name; every_joint: all of the arm's joints; order: in order."""
    names = list(v.names)
    if not names:
        raise InputError(EMPTY, "no joint names")
    unknown = [n for n in names if n not in JOINTS]
    if unknown:
        raise InputError(UNKNOWN_JOINT, f"unknown joints {unknown} (joints: {', '.join(JOINTS)})")
    if len(set(names)) != len(names):
        raise InputError(REPEATED_JOINT, f"repeated joint names {names}")
    if every_joint and len(names) != len(JOINTS):
        raise InputError(WRONG_LENGTH, f"{len(names)} joints {names}, not the arm's {len(JOINTS)}")
    if order and tuple(names) != JOINTS:
        raise InputError(JOINT_ORDER, f"joints {names}, not in the arm's order {list(JOINTS)}")
    return [JOINTS.index(n) for n in names]


def _column(v: Named, field: str, required: bool) -> np.ndarray:
    """A column of a named array: one entry per name (``required``), or none at all."""
    col = getattr(v, field)
    if len(col) != len(v.names) and (required or len(col)):
        raise InputError(WRONG_LENGTH, f"{len(v.names)} names but {len(col)} {_PLURAL[field]}")
    return col


def _finite(x, what: str, nan_ok: bool = False) -> None:
    x = np.asarray(x, float)
    if (np.isinf(x) if nan_ok else ~np.isfinite(x)).any():
        raise InputError(NON_FINITE, f"non-finite {what} {x.tolist()}")


def _within(x, bounds: tuple, what: str) -> None:
    x = np.asarray(x, float)
    low, high = bounds
    if ((x < low) | (x > high)).any():
        raise InputError(OUT_OF_RANGE, f"{what} {x.tolist()} out of range "
                                       f"({np.round(low, 4).tolist()} .. "
                                       f"{np.round(high, 4).tolist()})")


def _lengths(v: Axes, axes: int, buttons: int) -> None:
    if not v.axes and not v.buttons:
        raise InputError(EMPTY, "no axes, no buttons")
    if len(v.axes) != axes or len(v.buttons) != buttons:
        raise InputError(WRONG_LENGTH, f"{len(v.axes)} axes and {len(v.buttons)} buttons, "
                                       f"not {axes} and {buttons}")


def _flags(buttons, what: str) -> None:
    if any(b not in (0, 1) for b in buttons):
        raise InputError(OUT_OF_RANGE, f"{what} {list(buttons)}: buttons are 0 or 1")


# -- the topics ---------------------------------------------------------------------------
def joint_states(v: Named) -> None:
    """The arm's measurement: every joint, in order, every column, finite, in range."""
    _names(v, every_joint=True, order=True)
    for field, bounds in (("position", POSITION_BOUNDS), ("velocity", VELOCITY_BOUNDS),
                          ("effort", EFFORT_BOUNDS)):
        col = _column(v, field, True)
        _finite(col, field)
        _within(col, bounds, field)


def velocity_command(v: Named) -> None:
    """Known joints once each, a finite velocity each (within 3 x the limit: the arm clamps
    it to the limit); position and effort are not commanded (one per name or none)."""
    idx = _names(v, every_joint=False)
    velocity = _column(v, "velocity", True)
    for field in ("position", "effort"):
        _column(v, field, False)
    _finite(velocity, "velocity")
    _within(velocity, (VELOCITY_BOUNDS[0][idx], VELOCITY_BOUNDS[1][idx]), "velocity")


def joint_predictions(v: Named) -> None:
    """A prediction per joint, any order; NaN: stale (the controller keeps its ranking)."""
    _names(v, every_joint=True)
    _finite(_column(v, "position", True), "prediction", nan_ok=True)
    for field in ("velocity", "effort"):
        _column(v, field, False)


def user_command(v: Axes) -> str | None:
    """axes[0] proportional, buttons[0] switch; a non-finite stick is tolerated (the
    controller stops), so its kind is returned."""
    _lengths(v, 1, 1)
    _flags(v.buttons, "switch")
    if not math.isfinite(v.axes[0]):
        return NON_FINITE
    _within(v.axes, PROPORTIONAL_BOUNDS, "proportional")
    return None


def _unit_axes(what: str, n: int) -> Callable[[Axes], None]:
    def rule(v: Axes) -> None:
        _lengths(v, n, 0)
        _finite(v.axes, what)
        _within(v.axes, UNIT_BOUNDS, what)
    rule.__doc__ = f"{n} finite {what} values in 0..1, no buttons."
    return rule


def autonomous_switch(v: Axes) -> None:
    """axes = [prediction, threshold] (NaN: stale), buttons = [request, stale]."""
    _lengths(v, 2, 2)
    _finite(v.axes, "prediction and threshold", nan_ok=True)
    _flags(v.buttons, "request and stale")


def switching_state(v: Status) -> None:
    """The controller's status: its joints, switches and counts as the controller writes them."""
    if not v.name and not v.values:
        raise InputError(EMPTY, "no status")
    if v.name != NODE_OF["controller"]:
        raise InputError(MALFORMED, f"status {v.name!r}, not 'switching_controller'")
    for key in ("selected", "cue"):
        if v.get(key) not in JOINTS + ("",):
            raise InputError(UNKNOWN_JOINT, f"{key} {v.get(key)!r} is not a joint")
    if v.get("cue_kind") not in SWITCH_KINDS + ("",):
        raise InputError(MALFORMED, f"cue_kind {v.get('cue_kind')!r}")
    text = v.get("step_switches")
    for kind, a, b in parse_switches(text):
        if kind not in SWITCH_KINDS or not a or not b:
            raise InputError(MALFORMED, f"step_switches {text!r}: not kind:from>to")
        if a not in JOINTS or b not in JOINTS:
            raise InputError(UNKNOWN_JOINT, f"step_switches {text!r}: unknown joint")
    for key in COUNT_KEYS:
        if key in v.values:
            try:
                n = float(v.values[key])
            except ValueError:
                raise InputError(MALFORMED, f"{key} {v.values[key]!r} is not a number") from None
            if not math.isfinite(n):
                raise InputError(NON_FINITE, f"{key} {v.values[key]!r}")
            if n < 0:
                raise InputError(OUT_OF_RANGE, f"{key} {v.values[key]!r} < 0")


#: topic -> (the value's type, its rule); topics without one: any decodable value
RULES: dict[str, tuple[type, Callable]] = {
    topics.JOINT_STATES: (Named, joint_states), topics.VELOCITY_COMMAND: (Named, velocity_command),
    topics.JOINT_PREDICTIONS: (Named, joint_predictions), topics.USER_COMMAND: (Axes, user_command),
    topics.EMG_ENVELOPE: (Axes, _unit_axes("envelope", 2)),
    topics.VIBRATION: (Axes, _unit_axes("vibration and LED", 2)),
    topics.AUTONOMOUS_SWITCH: (Axes, autonomous_switch),
    topics.SWITCHING_STATE: (Status, switching_state),
}


def decoded(topic: str, data: bytes):
    """(stamp ns, value) of a message that decodes and keeps its topic's rules;
    :class:`InputError` (a ValueError) otherwise (tolerated defects pass)."""
    t, v = codec_decode(topic, data)
    value(topic, v)
    return t, v


def value(topic: str, v) -> str | None:
    """None if ``v`` is a good value of ``topic``; the kind of a tolerated defect (use it,
    count it); :class:`InputError` if it must not be used."""
    if topic not in RULES:
        return None
    kind, rule = RULES[topic]
    if not isinstance(v, kind):
        raise InputError(MALFORMED, f"a {type(v).__name__}, not a {kind.__name__}")
    return rule(v)


# -- stamps (real time) -------------------------------------------------------------------
def stamp(t_ns: int, now_ns: int, born_ns: int, newest_ns: int | None, max_age_ns: int) -> None:
    """Real time: :class:`InputError` unless ``t_ns`` may be used by a reader born at
    ``born_ns`` whose clock reads ``now_ns``, whose last accepted stamp of this topic is
    ``newest_ns`` and whose maximum input age is ``max_age_ns``. In this order: ahead of the
    clock by more than the maximum age (future stamp); before the reader started (old
    stamp: e.g. a transient-local publisher's history); not newer than the last accepted
    one (out of order: a duplicate or a late arrival); older than the maximum age (old
    stamp)."""
    if t_ns > now_ns + max_age_ns:
        raise InputError(FUTURE_STAMP, f"stamped {(t_ns - now_ns) / NS_PER_S:.3f} s ahead of "
                                       f"this node's clock (at most {max_age_ns / NS_PER_S:g} s)")
    if t_ns < born_ns:
        raise InputError(OLD_STAMP, f"stamped {(born_ns - t_ns) / NS_PER_S:.3f} s before this "
                                    f"node started")
    if newest_ns is not None and t_ns <= newest_ns:
        raise InputError(OUT_OF_ORDER, f"stamped {t_ns} ns, not after the last one used "
                                       f"({newest_ns} ns)")
    if now_ns - t_ns > max_age_ns:
        raise InputError(OLD_STAMP, f"{(now_ns - t_ns) / NS_PER_S:.3f} s old (at most "
                                    f"{max_age_ns / NS_PER_S:g} s)")
