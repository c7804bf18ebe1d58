"""A subject of a study, without identity (ROS-free): a code and what the lab records.

No name, birth date, initials or other identifying field is asked for or stored: the
subject is a code (``S01``), and the fields are the ones the analysis needs — handedness,
the arm used, the input device, the limb status (as the lab records it: ``able-bodied``,
``amputee``, or the lab's own term), the date of the session and the experimenter's notes.
They go into every trial's bag (custom data, ``subject.*``) and into the study manifest.
"""
from __future__ import annotations

import datetime as _dt
import re
from dataclasses import asdict, dataclass

CODE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")
HANDEDNESS = ("right", "left", "ambidextrous", "unrecorded")
ARMS = ("right", "left", "unrecorded")
#: suggestions; a lab may record its own term (short text)
LIMB_STATUS = ("able-bodied", "amputee", "unrecorded")
UNRECORDED = "unrecorded"


class SubjectError(ValueError):
    """A subject field that cannot be used (one line naming the field)."""


def check_code(code: str) -> str:
    """The subject code, or SubjectError: letters, digits, - and _ (no names)."""
    if not isinstance(code, str) or not CODE.match(code):
        raise SubjectError(f"--subject: {code!r} is not a subject code: use a code such as "
                           "S01 (letters, digits, - and _, at most 32), never a name")
    return code


@dataclass(frozen=True)
class Subject:
    """What a study keeps of a subject (every field text)."""

    code: str
    handedness: str = UNRECORDED
    arm_used: str = UNRECORDED
    input_device: str = UNRECORDED
    limb_status: str = UNRECORDED
    date: str = ""  #: ISO date of the session (the day it was run or resumed)
    notes: str = ""  #: the experimenter's notes

    def __post_init__(self) -> None:
        check_code(self.code)
        for name, options in (("handedness", HANDEDNESS), ("arm_used", ARMS)):
            if getattr(self, name) not in options:
                raise SubjectError(f"--{name.replace('_', '-')}: one of {', '.join(options)}, "
                                   f"got {getattr(self, name)!r}")
        status = self.limb_status
        if not status or len(status) > 40 or "\n" in status:
            raise SubjectError(f"--limb-status: a short term such as {' or '.join(LIMB_STATUS[:2])}"
                               f", got {status!r}")
        if len(self.notes) > 2000:
            raise SubjectError(f"--notes: at most 2000 characters, got {len(self.notes)}")

    def metadata(self) -> dict[str, str]:
        """The bag's custom data (``subject.<field>``)."""
        return {f"subject.{k}": str(v) for k, v in asdict(self).items()}

    def as_dict(self) -> dict[str, str]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Subject:
        fields = cls.__dataclass_fields__
        return cls(**{k: str(v) for k, v in d.items() if k in fields})


def today() -> str:
    return _dt.date.today().isoformat()
