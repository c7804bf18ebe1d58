"""The experimenter's console in the terminal (``rich``): one screen, single-key commands.

:func:`render` draws a :class:`Screen` (pure: text in, a rich renderable out); :class:`Keys`
reads single keys from the terminal without Enter (``termios`` cbreak; nothing when stdin is
not a terminal); :class:`Console` puts both together, redrawing at most 10 times a second.
Without a terminal (``--auto`` in CI, a pipe) it writes a plain progress line every 5 s.

Keys: ``s`` start the trial (or skip the rest), ``p`` pause / resume, ``a`` abort the
trial, ``space`` or ``x`` EMERGENCY STOP, ``d`` the task is done (trials that stop on the
task), ``q`` quit (a running trial is aborted first).
"""
from __future__ import annotations

import math
import os
import select
import sys
import time
from dataclasses import dataclass, field

from rich.console import Console as RichConsole
from rich.console import Group
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from bento_control.study.trials import TrialStatus

KEYS_HELP = {"wait": "[s] start trial   [q] quit",
             "rest": "[s] end the rest and go on   [q] quit",
             "run": "[p] pause/resume   [a] abort trial   [space] or [x] EMERGENCY STOP   [q] quit",
             "run_task": "[p] pause/resume   [d] task done   [a] abort trial   "
                         "[space] or [x] EMERGENCY STOP   [q] quit",
             "done": ""}


@dataclass
class Screen:
    """What the console shows."""

    title: str
    subject: str
    phase: str  #: WAITING, RUNNING, PAUSED, E-STOPPED, REST, DONE
    trial: str = ""  #: "trial 3 of 16 (block 1): adaptive"
    instruction: str = ""
    status: TrialStatus | None = None
    message: str = ""  #: the last thing that happened
    keys: str = "wait"
    rest_left_s: float | None = None
    history: list[str] = field(default_factory=list)  #: finished trials, one line each


def bar(value: float | None, threshold: float, width: int = 30) -> Text:
    """The switch prediction as a bar with the threshold marked (``|``)."""
    if value is None:
        return Text("(no autonomous switching in this method)", style="dim")
    if not math.isfinite(value):
        return Text("(no prediction: stale)", style="yellow")
    v = min(max(value, 0.0), 1.0)
    filled, mark = round(v * width), min(width - 1, round(threshold * width))
    cells = ["#" if i < filled else "." for i in range(width)]
    cells[mark] = "|"
    style = "bold red" if value >= threshold else "green"
    return Text.assemble(("[" + "".join(cells) + "]", style),
                         f" {value:.2f} / threshold {threshold:.2f}")


def render(s: Screen) -> Group:
    """The console's one screen."""
    phase_style = {"RUNNING": "bold green", "PAUSED": "bold yellow", "E-STOPPED": "bold white on "
                                                                                  "red",
                   "REST": "bold cyan", "DONE": "bold"}.get(s.phase, "bold")
    head = Text.assemble((f" {s.phase} ", phase_style), f"  {s.title} — subject {s.subject}")
    parts: list = [head]
    if s.trial:
        parts.append(Text(s.trial, style="bold"))
    if s.instruction:
        parts.append(Panel(s.instruction, title="instruction", expand=True))
    st = s.status
    if st is not None:
        left = max(0.0, st.duration_s - st.t_s)
        t = Table.grid(padding=(0, 2))
        t.add_row("time", f"{st.t_s:6.1f} s of {st.duration_s:g} s", f"left {left:6.1f} s")
        t.add_row("switches", f"{st.manual} manual", f"{st.auto} automatic")
        t.add_row("sequences", str(st.sequences),
                  f"completions {'-' if st.completions is None else st.completions}")
        t.add_row("joint", st.selected or "-", f"hold: {st.held}" if st.held else "")
        parts += [t, Text.assemble("prediction ", bar(st.prediction, st.threshold))]
    if s.rest_left_s is not None:
        parts.append(Text(f"rest: {s.rest_left_s:.0f} s left", style="cyan"))
    if s.message:
        parts.append(Text(s.message, style="yellow"))
    if s.history:
        parts.append(Text("\n".join(s.history[-6:]), style="dim"))
    if KEYS_HELP.get(s.keys):
        parts.append(Text(KEYS_HELP[s.keys], style="reverse"))
    return Group(*parts)


class Keys:
    """Single keys from the terminal (a context manager: cbreak on, restored on exit)."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdin
        self.fd: int | None = None
        self._saved = None

    def __enter__(self) -> Keys:
        try:
            fd = self.stream.fileno()
        except (AttributeError, ValueError, OSError):
            return self
        if os.isatty(fd):
            import termios
            import tty
            self.fd, self._saved = fd, termios.tcgetattr(fd)
            tty.setcbreak(fd)  # keys without Enter; Ctrl-C still interrupts
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None and self._saved is not None:
            import termios
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def read(self, timeout_s: float = 0.0) -> str:
        """The keys pressed (lower case; space as " "), waiting up to ``timeout_s``."""
        if self.fd is None:
            if timeout_s:
                time.sleep(timeout_s)
            return ""
        ready, _, _ = select.select([self.fd], [], [], timeout_s)
        return os.read(self.fd, 64).decode(errors="ignore").lower() if ready else ""


class Console:
    """The screen and the keys; ``interactive`` False: progress lines on stderr instead."""

    def __init__(self, interactive: bool) -> None:
        self.interactive = interactive
        self.keys = Keys()
        self._live: Live | None = None
        self._last_draw = 0.0
        self._last_line = 0.0

    def __enter__(self) -> Console:
        if self.interactive:
            self.keys.__enter__()
            self._live = Live(Text(""), console=RichConsole(), auto_refresh=False,
                              transient=False, redirect_stderr=False)
            self._live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._live is not None:
            self._live.__exit__(*exc)
            self._live = None
        self.keys.__exit__(*exc)

    def show(self, screen: Screen, force: bool = False) -> None:
        """Redraw (at most 10 times a second unless ``force``)."""
        now = time.monotonic()
        if self._live is not None:
            if force or now - self._last_draw >= 0.1:
                self._live.update(render(screen), refresh=True)
                self._last_draw = now
        elif screen.status is not None and (force or now - self._last_line >= 5.0):
            self._last_line = now
            st = screen.status
            print(f"{screen.trial}: t = {st.t_s:.1f} / {st.duration_s:g} s, {st.manual} manual / "
                  f"{st.auto} automatic switches, {st.sequences} sequences", file=sys.stderr)
        elif force and screen.message:
            print(screen.message, file=sys.stderr)
