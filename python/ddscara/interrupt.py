"""Ctrl-C for the command line: a prompt stop with exit status 130 and no temporary files left.

SIGINT raises ``KeyboardInterrupt`` in the main thread as usual; the CLI catches it, the atomic
writers (:mod:`ddscara.io`) and the report's staging folder (:mod:`ddscara.reproduce`) remove
their temporaries on the way out, and the status is 130. Python runs signal handlers only when the
main thread executes Python code, so a long call into the extension that released the GIL and does
not poll for signals would hold the interrupt back until it returns. For that case
:func:`cli_guard` also watches SIGINT from a helper thread (``signal.set_wakeup_fd``): when the main
thread has not taken the interrupt within :data:`GRACE_S`, the helper removes the temporaries
registered with :func:`track` and ends the process with status 130 (nothing of the interrupted
computation is kept, and no output file is half-written, since files are only ever renamed into
place complete).

:func:`deferred` holds an interrupt back over a few renames (e.g. the swap of the report folder) so
that they complete or do not start.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import sys
import threading
from typing import Iterator, Optional

#: Time the main thread gets to take an interrupt before the helper thread stops the process [s].
GRACE_S = 0.5
#: Exit status after an interrupt (128 + SIGINT, the shell convention).
EXIT_INTERRUPTED = 130

_lock = threading.Lock()
_tracked: dict[str, bool] = {}  # path -> is a directory
_taken = threading.Event()  # set by the handler: the main thread took the interrupt
_state = {"defer": 0, "pending": False, "label": "ddscara"}


def track(path: str, is_dir: bool = False) -> None:
    """Registers a temporary file (or directory) to remove if the process is stopped by Ctrl-C."""
    with _lock:
        _tracked[str(path)] = is_dir


def untrack(path: str) -> None:
    """Forgets a temporary registered with :func:`track` (renamed into place or removed)."""
    with _lock:
        _tracked.pop(str(path), None)


def remove_tracked() -> None:
    """Removes every registered temporary (errors ignored: best effort on the way out)."""
    with _lock:
        items = list(_tracked.items())
        _tracked.clear()
    for p, is_dir in items:
        try:
            if is_dir:
                shutil.rmtree(p, ignore_errors=True)
            else:
                os.unlink(p)
        except OSError:
            pass


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Holds a Ctrl-C back until the block ends (then raises KeyboardInterrupt): for short steps
    that must complete or not start, such as a few renames. Only effective under :func:`cli_guard`,
    in the main thread (the one signal handlers run in; elsewhere it does nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
    if _state["defer"] == 0 and _state["pending"]:
        _state["pending"] = False
        raise KeyboardInterrupt


def _handler(signum: int, frame: object) -> None:
    _taken.set()
    if _state["defer"] > 0:
        _state["pending"] = True
        return
    raise KeyboardInterrupt


def _watch(sock: socket.socket) -> None:
    """Helper thread: woken by every signal's byte on the wakeup socket; hard stop on an untaken SIGINT."""
    with sock:
        while True:
            try:
                data = sock.recv(64)
            except OSError:
                return
            if not data:  # the guard ended
                return
            if signal.SIGINT not in data:
                continue
            # Event.wait reports a timeout even if the handler ran while this thread waited for the
            # GIL (the main thread was in a call holding it): look again; never stop during deferred().
            if _taken.wait(GRACE_S) or _taken.is_set() or _state["defer"] > 0:
                _taken.clear()
                continue
            # The main thread is inside native code that does not look at signals.
            remove_tracked()
            try:
                sys.stderr.write(f"{_state['label']}: interrupted\n")
                sys.stderr.flush()
            except Exception:  # noqa: BLE001 - on the way out
                pass
            os._exit(EXIT_INTERRUPTED)


def set_label(label: str) -> None:
    """The program name printed by the helper thread (``ddscara <command>``)."""
    _state["label"] = label


@contextlib.contextmanager
def cli_guard() -> Iterator[None]:
    """Installs the SIGINT handler and the helper thread for the duration of a CLI command (main
    thread only; elsewhere, e.g. ``main()`` called from a worker thread, it does nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    old_handler = signal.signal(signal.SIGINT, _handler)
    old_fd: Optional[int] = None
    try:
        old_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        thread = threading.Thread(target=_watch, args=(reader,), name="ddscara-sigint", daemon=True)
        thread.start()
        yield
    finally:
        if old_fd is not None:
            signal.set_wakeup_fd(old_fd)
        signal.signal(signal.SIGINT, old_handler)
        writer.close()  # the helper's recv returns b"" and it ends
        _taken.clear()
        _state["pending"] = False
