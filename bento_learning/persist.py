"""Periodic checkpoints written off the control tick (ROS-free).

The tick thread calls :meth:`CheckpointWriter.tick` every step; about every ``period_s``
wall-clock seconds it takes a :func:`~bento_learning.checkpoint.snapshot` over the features
the learner has touched (O(touched), well under a millisecond for a session's few thousand
features) and hands it to a background thread, which writes it atomically. A slow disk
therefore never stalls a step; if a write is still running, the newer snapshot replaces the
waiting one. :meth:`close` writes a final snapshot synchronously (on shutdown).
"""
from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bento_learning import checkpoint
from bento_learning.errors import CheckpointError

log = logging.getLogger(__name__)


class CheckpointWriter:
    """Background writer of one learner's checkpoints to ``path``."""

    def __init__(self, path: str | Path, features_config: Mapping[str, Any], period_s: float,
                 on_error: Callable[[str], None] | None = None) -> None:
        self.path, self.features_config, self.period_s = Path(path), dict(features_config), period_s
        self.on_error = on_error or log.error
        self._pending: tuple[checkpoint.Snapshot, dict] | None = None
        self._cv = threading.Condition()
        self._stop = False
        self._next = time.monotonic() + period_s
        self._thread = threading.Thread(target=self._run, name=f"checkpoint:{self.path.name}",
                                        daemon=True)
        self._thread.start()

    def tick(self, learner, touched: set[int], extra: Mapping[str, Any]) -> bool:
        """Snapshot if a period has passed; returns whether it did."""
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period_s
        snap = checkpoint.snapshot(learner, np.fromiter(sorted(touched), dtype=np.int64))
        with self._cv:
            self._pending = (snap, dict(extra))
            self._cv.notify()
        return True

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._pending is None and not self._stop:
                    self._cv.wait()
                if self._pending is None:
                    return
                snap, extra = self._pending
                self._pending = None
            self._write(snap, extra)

    def _write(self, snap, extra) -> None:
        try:
            checkpoint.save(self.path, snap, self.features_config, extra)
        except CheckpointError as err:
            self.on_error(f"checkpoint not written: {err}")

    def close(self, learner=None, touched: set[int] | None = None,
              extra: Mapping[str, Any] | None = None) -> None:
        """Stop the thread; with ``learner``, write its final state first (synchronously)."""
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join()
        if learner is not None:
            snap = checkpoint.snapshot(learner, np.fromiter(sorted(touched or ()), dtype=np.int64))
            self._write(snap, dict(extra or {}))
