"""A study's tables from its bags alone: per subject and over subjects (ROS-free).

``bento study run`` writes one bag per trial attempt under ``DIR/<subject>/``; each bag's
custom data says whose trial it was (``subject.*``) and which (``study.*``), and its study
marks say how it ended (:func:`~bento_control.evaluation.marks.outcome_of`).
:func:`find` collects the trial bags of a subject folder or a study folder (subject folders),
:func:`trial_row` is one bag's row (its ``bento evaluate`` metrics, outcome, study and
subject fields), :func:`report` groups rows by ``subject.code`` and method:

* per subject and method: the mean of :data:`~bento_control.experiments.tables.COMPARE_KEYS`
  over the subject's ``done`` trials, with the 95 % t interval over those trials; attempts
  that were aborted, e-stopped or never finished are listed, never averaged;
* over the study, per method: the mean of the subjects' means, with the 95 % t interval over
  subjects.

:func:`text` prints both as the experiments print their tables.
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from bento_control.evaluation.plots import METHOD_ORDER
from bento_control.evaluation.recording import Recording, seed_of
from bento_control.experiments.tables import COMPARE_KEYS, entry, markdown

#: ``study.*`` fields that are numbers
INT_FIELDS = ("trial", "trials", "block", "attempt")


class StudyEvalError(ValueError):
    """A folder that cannot be evaluated as a study (one line, naming the folder)."""


@dataclass
class Found:
    """What :func:`find` saw in one folder."""

    path: Path
    kind: str  #: "subject" (it holds bags) or "study" (it holds subject folders)
    trials: list[Path] = field(default_factory=list)  #: bags with ``subject.code``
    ordinary: list[Path] = field(default_factory=list)  #: bags without: not study trials
    errors: list[str] = field(default_factory=list)  #: bags whose metadata is unreadable


def is_bag(path: Path) -> bool:
    """A bag as :func:`bento_control.bag.reader.open_bag` reads one: an ``.mcap`` file, or a
    folder with ``metadata.yaml`` or ``.mcap`` files."""
    path = Path(path)
    if path.is_file():
        return path.suffix == ".mcap"
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap")))


def find(path: str | Path) -> Found:
    """The trial bags in a subject folder (bags) or a study folder (folders of bags): at
    most two levels down; bags are not looked into. StudyEvalError if ``path`` is no folder."""
    from mcap.exceptions import McapError

    from bento_control.bag.errors import BagError
    from bento_control.bag.reader import open_bag
    path = Path(path)
    if not path.is_dir():
        raise StudyEvalError(f"{path}: not a folder")
    direct, nested = [], []
    for child in sorted(path.iterdir()):
        if is_bag(child):
            direct.append(child)
        elif child.is_dir():
            nested += [g for g in sorted(child.iterdir()) if is_bag(g)]
    out = Found(path, "study" if nested else "subject")
    for bag in direct + nested:
        try:
            custom = open_bag(bag).custom_data
        except (BagError, McapError, OSError, ValueError) as err:
            out.errors.append(str(err) if isinstance(err, BagError)
                              else f"{bag}: {type(err).__name__}: {err}")
            continue
        (out.trials if custom.get("subject.code") else out.ordinary).append(bag)
    return out


def _prefixed(custom: dict[str, str], prefix: str) -> dict:
    out: dict = {k[len(prefix):]: v for k, v in custom.items() if k.startswith(prefix)}
    return out


def trial_row(s: Recording) -> dict:
    """One trial bag's row: its ``bento evaluate`` metrics, ``outcome`` (done, aborted,
    estopped, unfinished: from its study marks), ``input``, ``study`` and ``subject`` (the
    bag's custom data)."""
    from bento_control.evaluation.marks import outcome_of
    from bento_control.evaluation.metrics import metrics
    return metrics(s) | _fields(s.custom, outcome_of(s.launch_events))


def _fields(custom: dict[str, str], outcome: str) -> dict:
    study = _prefixed(custom, "study.")
    for k in INT_FIELDS:
        if str(study.get(k, "")).isdigit():
            study[k] = int(study[k])
    return {"outcome": outcome, "input": custom.get("input"), "study": study,
            "subject": _prefixed(custom, "subject.")}


def unstepped_row(path: str | Path) -> dict | None:
    """The row of a trial attempt that ended before its first step (its bag has the study's
    marks and no joint states: stopped as it started): ``outcome``, ``method``, ``bag`` and
    the fields, no metrics, so the tables list it with the attempts left out of the means.
    None if the bag has joint states or its marks say the trial was done."""
    import collections

    from bento_control.bag.reader import open_bag
    from bento_control.evaluation.marks import outcome_of
    from bento_control.evaluation.recording import usable
    from bento_control.graph import topics
    bag = open_bag(path)
    if bag.topics.get(topics.JOINT_STATES) and bag.topics[topics.JOINT_STATES].count:
        return None
    marks = [topics.LAUNCH_EVENT] if topics.LAUNCH_EVENT in bag.topics else []
    events = [dict(v.values) for _, _, v in usable(bag, marks, collections.Counter())]
    outcome = outcome_of(events)
    if outcome == "done":
        return None
    return {"method": bag.custom_data.get("method"), "seed": seed_of(bag.custom_data),
            "bag": str(bag.path)} | _fields(bag.custom_data, outcome)


def folder_name(code: str) -> str:
    """A subject code as a folder name (figures: ``DIR/<subject>/``)."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", code)
    return name if name.strip(".") else "_" + name


def method_order(methods: Iterable[str]) -> list[str]:
    """The plots' order of methods; others after them, sorted."""
    ms = set(methods)
    return [m for m in METHOD_ORDER if m in ms] + sorted(ms - set(METHOD_ORDER))


def done_trials(rows: Sequence[dict]) -> tuple[list[dict], list[dict], list[str]]:
    """(the done attempt of each trial, the other attempts, warnings): a trial done twice
    (a copied bag?) counts its last attempt."""
    done: dict = {}
    other, warnings = [], []
    for r in sorted(rows, key=_order):
        if r["outcome"] != "done":
            other.append(r)
            continue
        key = r["study"].get("trial", r["bag"])
        if key in done:
            warnings.append(f"trial {key} was done more than once: {Path(done[key]['bag']).name} "
                            f"is left out, {Path(r['bag']).name} counts")
            other.append(done[key])
        done[key] = r
    return sorted(done.values(), key=_order), sorted(other, key=_order), warnings


def _order(r: dict) -> tuple:
    st = r["study"]
    return (str(st.get("trial", "")).zfill(6), str(st.get("attempt", "")).zfill(6), r["bag"])


def subject_entry(rows: Sequence[dict]) -> dict:
    """One subject's table: per method the means over its done trials, intervals over
    those trials (``trials``: how many); ``not_done``: the attempts left out."""
    done, other, warnings = done_trials(rows)
    last = sorted(rows, key=_order)[-1]
    shas = sorted({str(r["study"].get("protocol_sha256", "")) for r in rows})
    if len(shas) > 1:
        names = sorted({str(r["study"].get("protocol", "?")) for r in rows})
        warnings.insert(0, f"mixed protocols: the bags name {len(shas)} protocol versions "
                           f"({', '.join(names)}; sha256 {', '.join(s[:12] for s in shas)})")
    for k in sorted({k for r in rows for k in r["subject"]} - {"date", "notes"}):
        values = sorted({r["subject"].get(k, "") for r in rows})
        if len(values) > 1:
            warnings.append(f"subject.{k} differs between bags: {', '.join(values)}")
    expected = max((r["study"].get("trials") for r in rows
                    if isinstance(r["study"].get("trials"), int)), default=None)
    done_idx = {r["study"].get("trial") for r in done}
    methods = {}
    for m in method_order(r["method"] for r in rows):
        mine = [r for r in done if r["method"] == m]
        methods[m] = entry(mine, COMPARE_KEYS, True, group="bag") | {"trials": len(mine)}
    return {"subject": last["subject"].get("code", ""), "metadata": last["subject"],
            "dates": sorted({r["subject"].get("date", "") for r in rows} - {""}),
            "study": sorted({str(r["study"].get("name", "")) for r in rows}),
            "protocol_sha256": shas, "trials": expected, "done": len(done),
            "missing": [i for i in range(1, (expected or 0) + 1) if i not in done_idx],
            "methods": methods,
            "not_done": [_brief(r) for r in other], "warnings": warnings,
            "rows": sorted(rows, key=_order)}


def _brief(r: dict) -> dict:
    st = r["study"]
    return {"trial": st.get("trial"), "label": st.get("label"), "attempt": st.get("attempt"),
            "method": r["method"], "outcome": r["outcome"], "bag": r["bag"]}


def study_entry(subjects: Sequence[dict]) -> dict:
    """The study's table: per method the mean of the subjects' means, 95 % intervals over
    subjects (``subjects``: those with a done trial of the method)."""
    methods = {}
    for m in method_order(m for s in subjects for m in s["methods"]):
        per = [{"subject": s["subject"]} | {k: s["methods"][m][k] for k in COMPARE_KEYS}
               for s in subjects if s["methods"].get(m, {}).get("trials")]
        methods[m] = entry(per, COMPARE_KEYS, True, group="subject") | {
            "subjects": [p["subject"] for p in per]}
    warnings = []
    shas = sorted({sha for s in subjects for sha in s["protocol_sha256"]})
    if len(shas) > 1:
        warnings.append(f"mixed protocols: the subjects' bags name {len(shas)} protocol "
                        f"versions (sha256 {', '.join(s[:12] for s in shas)})")
    for m, e in methods.items():
        lacking = [s["subject"] for s in subjects if s["subject"] not in e["subjects"]]
        if lacking:
            warnings.append(f"{m}: no done trial of {', '.join(lacking)}")
    return {"subjects": [s["subject"] for s in subjects],
            "study": sorted({n for s in subjects for n in s["study"]}),
            "methods": methods, "warnings": warnings}


def report(rows: Sequence[dict], with_study: bool) -> dict:
    """The JSON document: ``subjects`` (by code, each :func:`subject_entry`) and, with
    ``with_study``, ``study`` (:func:`study_entry`)."""
    by_code: dict[str, list[dict]] = {}
    for r in rows:
        by_code.setdefault(r["subject"].get("code", ""), []).append(r)
    subjects = [subject_entry(by_code[c]) for c in sorted(by_code)]
    doc: dict = {"keys": list(COMPARE_KEYS), "subjects": {s["subject"]: s for s in subjects}}
    if with_study:
        doc["study"] = study_entry(subjects)
    return doc


def _subject_text(s: dict) -> str:
    meta = s["metadata"]
    trials = f"{s['done']} of {s['trials']}" if s["trials"] else str(s["done"])
    lines = [f"## Subject {s['subject']}: {', '.join(s['study'])}, {trials} trials done",
             "", ", ".join(f"{k.replace('_', ' ')} {meta[k]}" for k in
                           ("handedness", "arm_used", "input_device", "limb_status") if k in meta)
             + (f"; {', '.join(s['dates'])}" if s["dates"] else ""),
             "", "Means over the subject's done trials, 95 % intervals over those trials.", ""]
    methods = list(s["methods"])
    lines.append(markdown(["method", "trials"], [[m, str(s["methods"][m]["trials"])]
                                                 for m in methods],
                          [s["methods"][m] for m in methods], COMPARE_KEYS).rstrip("\n"))
    if s["not_done"]:
        lines += ["", "Not in the means:"]
        lines += [f"- trial {b['trial']} ({b['label']}) attempt {b['attempt']}: {b['outcome']} "
                  f"({Path(b['bag']).name})" for b in s["not_done"]]
    if s["missing"]:
        lines += ["", f"Not done: trial {', '.join(map(str, s['missing']))}"]
    lines += [f"\n**Warning: {w}**" for w in s["warnings"]]
    return "\n".join(lines) + "\n"


def text(doc: dict) -> str:
    """The tables as plain text (markdown): each subject's, then the study's (or a note
    that one subject folder gives the per-subject table only)."""
    parts = [_subject_text(s) for s in doc["subjects"].values()]
    st = doc.get("study")
    if st is None:
        parts.append("One subject folder: the per-subject table only (evaluate the study "
                     "folder for the study table over subjects).\n")
        return "\n".join(parts)
    n = len(st["subjects"])
    lines = [f"## Study {', '.join(st['study'])}: {n} subject{'s' if n != 1 else ''} "
             f"({', '.join(st['subjects'])})", "",
             "Means of the subjects' means, 95 % intervals over subjects"
             + (" (one subject: no interval)." if n == 1 else "."), ""]
    methods = list(st["methods"])
    lines.append(markdown(["method", "subjects"],
                          [[m, str(len(st["methods"][m]["subjects"]))] for m in methods],
                          [st["methods"][m] for m in methods], COMPARE_KEYS).rstrip("\n"))
    lines += [f"\n**Warning: {w}**" for w in st["warnings"]]
    parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)
