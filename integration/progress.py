"""Progress of long work on stderr, the one display of the command line and the sweep.

Two kinds of work: stages (``progress("stage")``: silent for quick runs, one line per slow stage) and
counted cases (``progress.cases(total, skipped)``, then ``progress.count(...)``: cases done, failed,
rate and ETA at most once a second, and at the end).
"""

from __future__ import annotations

import math
import sys
import threading
import time


class Progress:
    """Tells stderr what is being computed.

    A stage is shown once it has run for more than ``after`` seconds (a quick run, or a quick error,
    stays silent); on a terminal the line updates in place with the elapsed time, otherwise one line
    per stage that became slow, and its duration. Counted work (:meth:`cases`, :meth:`count`) is
    reported as ``<command>: done/total cases done, failed, cases/s, ETA``.

    Parameters
    ----------
    command : str
        What the lines name (``flatbeam <command>: ...`` for stages).
    after : float, optional
        Seconds a stage runs before it is shown (default 2).
    stream : file, optional
        Where the lines go (default ``sys.stderr``).
    enabled : bool, optional
        False: nothing is shown (a caller that reports its own way, or a test).
    """

    def __init__(self, command: str, after: float = 2.0, stream=None, enabled: bool = True):
        self.command = command
        self.after = after
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._stage = None
        self._t0 = 0.0
        self._shown = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None  # started by the first stage: counted work needs no clock thread
        self.total = self.skipped = self.done = self.failed = 0
        self._start = self._last = 0.0

    # -- stages ----------------------------------------------------------------------------------------
    def __call__(self, message: str) -> None:
        with self._lock:
            self._finish_stage()
            self._stage, self._t0, self._shown = message, time.monotonic(), False
            if self._thread is None and self.enabled and not self._stop.is_set():
                self._thread = threading.Thread(target=self._run, daemon=True)
                self._thread.start()

    def _finish_stage(self):
        if self._stage is not None and self._shown:
            dt = time.monotonic() - self._t0
            end = "\r" if self.tty else ""
            self.stream.write(f"{end}flatbeam {self.command}: {self._stage} ... done in {dt:.1f} s\n")
            self.stream.flush()
        self._stage = None

    def _run(self):
        while not self._stop.wait(0.5):
            with self._lock:
                if self._stage is None:
                    continue
                dt = time.monotonic() - self._t0
                if dt < self.after:
                    continue
                if self.tty:
                    self.stream.write(f"\rflatbeam {self.command}: {self._stage} ... {dt:.0f} s")
                    self.stream.flush()
                elif not self._shown:
                    self.stream.write(f"flatbeam {self.command}: {self._stage} ...\n")
                    self.stream.flush()
                self._shown = True

    # -- counted work ----------------------------------------------------------------------------------
    def cases(self, total: int, skipped: int = 0) -> None:
        """Start counting ``total`` cases to run (``skipped`` more were done before: said once)."""
        self.total, self.skipped, self.done, self.failed = total, skipped, 0, 0
        self._start = self._last = time.perf_counter()
        if self.enabled and skipped:
            print(f"{self.command}: {skipped} of {total + skipped} cases already done, {total} to run",
                  file=self.stream)

    def count(self, cases: int, failed: int, final: bool = False) -> None:
        """``cases`` more done, ``failed`` of them failed; a line at most once a second, and the ``final`` one."""
        self.done += cases
        self.failed += failed
        now = time.perf_counter()
        if not self.enabled or (not final and (now - self._last < 1.0 or self.done == self.total)):
            return
        self._last = now
        elapsed = now - self._start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_text = f"ETA {eta:.0f} s" if math.isfinite(eta) else "ETA ?"
        print(f"{self.command}: {self.done}/{self.total} cases done, {self.failed} failed, {rate:.1f} cases/s, "
              f"{'elapsed ' + format(elapsed, '.1f') + ' s' if final else eta_text}", file=self.stream, flush=True)

    def close(self, ok: bool = True) -> None:
        """End the display: a slow stage's last line (``ok``), or the terminal line ended (a failure)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with self._lock:
            if ok:
                self._finish_stage()
            elif self._shown and self.tty:
                self.stream.write("\n")
            self._stage = None
