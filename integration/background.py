"""Work done in a second process while this one goes on: `reproduce`'s figures and its comparison.

:class:`Background` runs ``job(receive, *args)`` in a forked child (so the child starts with this
process's modules and data, nothing pickled on the way in), while the parent goes on; the parent
hands the job more data with :meth:`Background.send` (the job's ``receive()`` returns it, in order)
and collects the job's return value with :meth:`Background.result`. What the job prints is captured
and printed by the parent when it collects the result, so the output is one readable stream.

Errors propagate: an exception in the job is re-raised by :meth:`Background.result` (the same type
when it pickles, the child's traceback as its ``__cause__``), so the CLI reports it in one line as
if it had happened here; a child that dies without an answer (killed, out of memory) raises
:class:`BackgroundError`. The parent ends its child (by its pid) when it leaves the ``with`` block
early, so a failure on either side leaves no process behind.

``enabled=False`` (or where ``fork`` is not available) runs the same job in this process when the
result is asked for: the serial path, output and results identical.
"""

from __future__ import annotations

import contextlib
import gc
import io
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import traceback
from collections import deque

from flatbeam.common.errors import FlatbeamError

from .allocator import tune_allocator

_STOP = object()  # ends the sender thread


class BackgroundError(FlatbeamError, RuntimeError):
    """The second process ended without a result."""


class RemoteTraceback(Exception):
    """The child's traceback, chained to an exception re-raised in the parent."""

    def __str__(self):
        return self.args[0] if self.args else ""


def fork_available() -> bool:
    """Linux only: macOS lists fork, but its system libraries (Accelerate, Objective-C) are not safe
    in a forked child; there the job runs serially."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def _child(inbox, conn, job, args) -> None:
    """Body of the forked child: run the job, send ("ok", value, printed) or ("error", exc, printed)."""
    tune_allocator()  # a child forked from a young parent would mmap (and fault in) every large array
    # the parent ends a child it leaves early with SIGTERM: exit through the finally blocks, so an
    # atomic write in progress removes its hidden .part file
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    printed = io.StringIO()

    def receive():
        return inbox.recv()

    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):  # its progress too
            value = job(receive, *args)
        message = ("ok", value, printed.getvalue())
    except BaseException as exc:  # noqa: BLE001  (everything goes back to the parent)
        text = "".join(traceback.format_exception(exc))
        try:
            pickle.dumps(exc)
            payload = exc
        except Exception:  # an exception that does not pickle comes back as its type name and text
            payload = None
        message = ("error", (payload, f"{type(exc).__name__}: {exc}", text), printed.getvalue())
    try:
        conn.send(message)
    except Exception as exc:  # noqa: BLE001  (a result that does not pickle)
        conn.send(("error", (None, f"the background job's result cannot be sent: {exc}", ""), ""))
    finally:
        conn.close()


class Background:
    """``job(receive, *args)`` in a forked child process (see the module docstring)."""

    def __init__(self, job, *args, enabled: bool = True, name: str = "background job"):
        self.job, self.args, self.name = job, args, name
        self.enabled = enabled and fork_available()
        self._process = None
        self._pid = None
        self._conn = None
        self._sent: deque = deque()  # sent and not yet written (or, disabled, not yet received)
        self._sender: threading.Thread | None = None
        self._wake = threading.Semaphore(0)
        self._outbox = None
        self._done = False
        self._early = None  # what check() received before result() was asked for
        self.printed = ""

    def __enter__(self) -> Background:
        if self.enabled:
            sys.stdout.flush()
            sys.stderr.flush()
            ctx = multiprocessing.get_context("fork")
            inbox, self._outbox = ctx.Pipe(duplex=False)  # parent -> child: what send() hands the job
            parent, child = ctx.Pipe(duplex=False)  # child -> parent: the result
            self._process = ctx.Process(target=_child, args=(inbox, child, self.job, self.args), daemon=True)
            # what exists now stays out of the child's garbage collections, so they do not write to (and
            # copy) the pages they share with the parent (the gc module's recipe for fork without exec)
            gc.freeze()
            try:
                self._process.start()
            finally:
                gc.unfreeze()
            self._pid = self._process.pid
            child.close()
            inbox.close()
            self._conn = parent
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def pid(self) -> int | None:
        return self._pid

    def send(self, obj) -> None:
        """Hand the job its next input (what its ``receive()`` returns). Does not wait for the job to take
        it: a thread of this process writes it into the pipe (which holds only 64 KiB) in order."""
        if not self.enabled:
            self._sent.append(obj)
            return
        if self._sender is None:
            self._sender = threading.Thread(target=self._send_all, name=f"{self.name}: sender", daemon=True)
            self._sender.start()
        self._sent.append(obj)
        self._wake.release()

    def _send_all(self) -> None:
        while True:
            self._wake.acquire()
            obj = self._sent.popleft()
            if obj is _STOP:
                return
            try:
                self._outbox.send(obj)
            except (BrokenPipeError, ConnectionResetError, EOFError, OSError):
                return  # the child has ended: result() tells why

    def check(self) -> None:
        """Raise now if the job has already failed (so the parent stops early); returns otherwise."""
        if not self.enabled or self._done or self._early is not None:
            return
        try:
            if not self._conn.poll():
                if self._process.is_alive():
                    return
        except (OSError, EOFError):
            pass
        try:
            self._early = self._conn.recv()
        except (EOFError, OSError):
            self._early = ("died", None, "")
        if self._early[0] != "ok":
            self.result(echo=True)

    def result(self, echo: bool = True):
        """The job's return value (waits for it); re-raises the job's exception. What the job printed
        is in :attr:`printed`, and printed here with ``echo``."""
        if self._done:
            raise RuntimeError(f"{self.name}: the result was already collected")
        self._done = True
        if not self.enabled:
            return self.job(self._sent.popleft, *self.args)
        try:
            status, value, printed = self._early if self._early is not None else self._conn.recv()
            if status == "died":
                raise EOFError
        except (EOFError, ConnectionResetError, OSError):
            self._process.join(5)
            code = self._process.exitcode
            raise BackgroundError(f"{self.name}: its process (pid {self._process.pid}) ended with exit "
                                  f"code {code} and no result") from None
        finally:
            self._conn.close()
        self._process.join(5)
        self.printed = printed
        if echo and printed:
            print(printed, end="", flush=True)
        if status == "ok":
            return value
        exc, line, text = value
        if exc is None:
            exc = RuntimeError(line)
        raise exc from RemoteTraceback(text)

    def close(self) -> None:
        """End the child if it still runs (an early exit of the parent), and release the pipe."""
        process, self._process = self._process, None
        if process is not None and process.is_alive():
            process.terminate()
            process.join(5)
            if process.is_alive():
                os.kill(process.pid, 9)
                process.join(1)
        if self._sender is not None:
            self._sent.append(_STOP)
            self._wake.release()
            self._sender.join(5)
            self._sender = None
        for conn in (self._conn, self._outbox):
            if conn is not None:
                conn.close()
