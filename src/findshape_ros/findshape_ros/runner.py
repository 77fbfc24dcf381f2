"""The node runner: executors, SIGINT/SIGTERM handling, ``run_node`` (init, build, spin until
stopped, clean up) and ``init_node_process`` for a node's ``__main__``. Every node process
runs through it."""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any


def make_executor():
    """rclpy's events executor where it exists (several times less overhead per message than
    the single-threaded one: a Python recorder keeps up with a fast sim), else that one.
    Drive it with ``spin_once`` and your own signal handling: on Jazzy it does not stop
    ``spin()`` when rclpy's signal handler shuts the context down (``run_node`` therefore
    uses the single-threaded executor)."""
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()


EXECUTORS = ("events", "single")


def executor_named(kind: str):
    """``events`` (``make_executor``) or ``single`` (rclpy's SingleThreadedExecutor)."""
    from rclpy.executors import SingleThreadedExecutor

    if kind not in EXECUTORS:
        raise ValueError(f"executor {kind!r}: accepted {', '.join(EXECUTORS)}")
    return make_executor() if kind == "events" else SingleThreadedExecutor()


class _Stop:
    """Where this process is with SIGINT/SIGTERM (see ``install_stop_signals``)."""

    spinning = False  # inside spin_until_stopped
    signal: str | None = None  # the first signal, once one arrived
    armed = False  # the exit deadline's thread is waiting (_arm_exit_deadline)
    building = False  # a node process's run_node is inside make_node


def _on_stop_signal(signum, frame) -> None:
    _Stop.signal = _Stop.signal or signal.Signals(signum).name
    if _Stop.building:  # importing torch, loading weights: raise nothing into it
        _exit_unless_built(BUILD_GRACE_S)
        return
    if not _Stop.spinning:  # loading or cleaning up: stop right there, exit 0
        raise KeyboardInterrupt


EXIT_GRACE_S = 1.5  # from a signal to a forced exit, if the orderly one has not ended
# From a signal during the build to an exit: a build about to end (a collect node that just
# logged "ready") is torn down in order and leaves the graph; a long one (torch's import)
# exits at once after it, as fast as a node waiting for work (the 2 s bar under load).
BUILD_GRACE_S = 0.2


def _exit_unless_built(grace_s: float) -> None:
    import threading

    def check() -> None:
        if _Stop.building:
            _flush_streams()
            os._exit(0)

    timer = threading.Timer(grace_s, check)
    timer.daemon = True
    timer.start()


def _arm_exit_deadline(grace_s: float) -> None:
    """A thread that ends the process ``grace_s`` after the first SIGINT/SIGTERM if the
    orderly exit has not: a callback busy in one long C call (numba compiling the world's
    kernels on a fresh clone: 6 s and more under load) holds the main thread, and Python runs
    a signal handler only between bytecodes. The C-level handler writes the signal to the
    wakeup fd at once, whatever the main thread does."""
    import threading
    import time

    if _Stop.armed:
        return
    r, w = os.pipe()
    os.set_blocking(w, False)
    signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    _Stop.armed = True

    def deadline() -> None:
        os.read(r, 1)
        time.sleep(grace_s)
        _flush_streams()
        os._exit(0)

    threading.Thread(target=deadline, name="exit-deadline", daemon=True).start()


def install_stop_signals() -> None:
    """SIGINT and SIGTERM for a node process; call in the main thread before ``rclpy.init``
    and init rclpy with ``SignalHandlerOptions.NO``.

    Outside ``spin_until_stopped`` a signal raises KeyboardInterrupt (exit 0). Inside, it only
    ends the spin loop, within one ``spin_once``, so the node is destroyed and rclpy shut
    down in order. rclpy's own handlers shut the context down first and then let Python
    raise KeyboardInterrupt wherever the main thread was: inside a callback, where the events
    executor logged it as an empty ``[FATAL] Exception in 'subscriptions' callback:`` with a
    stack, and the callback went on against a dead context."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    _Stop.signal = None
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_stop_signal)


def spin_until_stopped(
    executor, timeout_sec: float = 0.1, until: Callable[[], bool] | None = None
) -> str | None:
    """``executor.spin_once`` until SIGINT/SIGTERM (``install_stop_signals``), rclpy is shut
    down or ``until()`` is true; returns the signal's name, or None."""
    import rclpy

    _Stop.spinning = True
    try:
        while _Stop.signal is None and rclpy.ok() and not (until and until()):
            executor.spin_once(timeout_sec=timeout_sec)
    finally:
        _Stop.spinning = False
    return _Stop.signal


def run_node(
    make_node: Callable[[], Any],
    args: Sequence[str] | None = None,
    executor: type | Callable[[Any], Any] | None = None,
    until: Callable[[], bool] | None = None,
) -> int:
    """Init rclpy, build the node, spin until Ctrl-C / SIGTERM / shutdown, clean up.

    Returns 0 on a signal or a normal end (no traceback, no log line), 2 with one ``error:``
    line on a start-up error (a ``ValueError`` such as a refused parameter or a missing
    checkpoint). ``executor``: an executor class, or a function of the node that returns
    one (e.g. the kind a parameter names); by default a SingleThreadedExecutor, driven by
    ``spin_once``, until a signal or ``until()`` (e.g. a tool's last message). ``make_node``
    is called after ``rclpy.init``; if the node has a ``close()`` method it is called before
    the node is destroyed (e.g. to close a bag).
    Use as::

        def main(args=None):
            return run_node(SimNode, args)
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    install_stop_signals()  # ours, not rclpy's: see there
    rclpy.init(
        args=list(sys.argv if args is None else args),
        signal_handler_options=SignalHandlerOptions.NO,
    )
    node = exe = None
    code = 0
    try:
        # In a node process a signal while the node is built raises nothing: a
        # KeyboardInterrupt raised inside a C extension's import (the language node imports
        # torch there) aborted the process ("terminate called after throwing an instance of
        # 'pybind11::error_already_set'", exit -6; a stress round failed on it). A build
        # that ends within the exit grace is torn down in order below, so the node leaves
        # the graph (an os._exit there left it listed for its 20 s lease); a longer one
        # exits BUILD_GRACE_S after the signal.
        _Stop.building = _Stop.armed
        node = make_node()
        _Stop.building = False
        if _Stop.armed:  # a node process: see _freeze_built_heap
            _freeze_built_heap()
        if _Stop.signal:
            raise KeyboardInterrupt
        if executor is None:
            exe = SingleThreadedExecutor()
        elif isinstance(executor, type):
            exe = executor()
        else:
            exe = executor(node)
        exe.add_node(node)
        spin_until_stopped(exe, until=until)
    except (KeyboardInterrupt, ExternalShutdownException):
        if _Stop.armed:  # a signal while the executor was being built: the half-built one
            _quiet_teardown()  # is finalised when this frame goes, and would print
    except Exception as e:  # a config error at start-up: one line, not a traceback
        from rclpy.exceptions import NameValidationException, ParameterException

        if not isinstance(e, (ValueError, ParameterException, NameValidationException)):
            raise
        print(f"error: {e}", file=sys.stderr)
        code = 2
    finally:
        _Stop.building = False
        if node is not None:  # after a signal, less of the grace before the forced exit
            flush_publishers(node, 0.5 if _Stop.signal else 1.0)
            close = getattr(node, "close", None)
            if callable(close):
                try:
                    close()
                except Exception as e:  # never mask the exit with a close error
                    print(f"warning: close failed: {e}", file=sys.stderr)
            if exe is not None:  # its guard conditions go while the context lives
                with contextlib.suppress(Exception):
                    exe.shutdown(timeout_sec=0.2)
            _destroy_waitables(node)
            node.destroy_node()
        if _Stop.armed:  # a node process (init_node_process), not a caller's own process
            _quiet_teardown()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code


def _destroy_waitables(node) -> None:
    """What ``destroy_node`` leaves: an action server's or client's handle (and its goals')
    holds the context, so the DDS participant outlived the process's exit (the node stayed
    in the graph for its 20 s lease) unless a full garbage collection freed it first."""
    for waitable in list(getattr(node, "waitables", ())):
        destroy = getattr(waitable, "destroy", None)
        if callable(destroy):
            with contextlib.suppress(Exception):
                destroy()


def _freeze_built_heap() -> None:
    """Leave what the build made (torch, the reader, numba's kernels: hundreds of thousands
    of objects) out of every later garbage collection: ``exit_now``'s full collection took
    0.55 s of the 2 s from a signal to the exit on an idle machine and over 1.5 s under load
    (holding the GIL, so the exit deadline could not fire either), and at run time the
    oldest generation's collections walk the same heap. What the run creates afterwards,
    the executor included, is still collected. No collection first: it would hold the
    GIL for as long, right after the "ready" line, where a signal is as likely."""
    import gc

    gc.freeze()


def _quiet_teardown() -> None:
    """No "Exception ignored in ..." from destructors of rclpy objects once the node process
    is ending: under load a collect node's executor, still held by a goal's thread, was
    finalised after the context's shutdown and printed an InvalidHandle traceback from
    ``Executor.__del__`` into fleet.py's output (three fleet tests failed on it)."""
    sys.unraisablehook = lambda _: None


def flush_publishers(node, timeout_s: float = 1.0) -> bool:
    """Wait (at most ``timeout_s`` in all) until every reliable subscriber has acknowledged
    what ``node`` published: a node that exits right after publishing otherwise takes the
    samples a loaded recorder has not fetched yet with it (a bag of a finished run then
    missed the last observations). True when all were acknowledged."""
    import time

    from rclpy.duration import Duration

    end = time.monotonic() + timeout_s
    done = True
    for pub in list(getattr(node, "publishers", ())):
        left = end - time.monotonic()
        try:
            done = pub.wait_for_all_acked(Duration(seconds=max(left, 0.0))) and done
        except Exception:  # a publisher already destroyed, or rclpy shutting down
            done = False
    return done


def _flush_streams() -> None:
    """Python's stdout and stderr, then C stdio (the middleware's and rcutils' lines)."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def _exit_while_loading(signum, frame) -> None:
    # Not an exception: raised inside a C extension's initialisation (numpy importing
    # datetime through PyCapsule_Import) it came out as an ImportError and a traceback.
    _flush_streams()
    os._exit(0)


def exit_quietly_while_loading() -> None:
    """SIGINT/SIGTERM exit 0 at once, with no traceback: for a node process before its heavy
    imports (rclpy, torch, numba), when nothing has started that needs stopping. A Ctrl-C
    there printed a KeyboardInterrupt traceback from inside an import, and SIGTERM killed
    the process (exit -15). ``init_node_process`` then installs the real handlers."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _exit_while_loading)


def run_node_module(module: str) -> None:
    """A console script's body (``ros2 run findshape_ros sim_node``): quiet signals, then
    import ``findshape_ros.<module>`` and run its ``main`` as ``init_node_process`` does."""
    import importlib

    exit_quietly_while_loading()
    init_node_process(importlib.import_module(f"findshape_ros.{module}").main)


def init_node_process(
    main: Callable[[], int | None], exit_grace_s: float | None = EXIT_GRACE_S
) -> None:
    """``if __name__ == "__main__": init_node_process(main)``: run ``main`` and exit with its
    code; Ctrl-C or SIGTERM exit 0, whenever they arrive (``install_stop_signals``), and at
    the latest ``exit_grace_s`` after the signal (None: no deadline, for a process whose
    clean-up must finish, such as a bag's)."""
    install_stop_signals()
    if exit_grace_s is not None:
        _arm_exit_deadline(exit_grace_s)
    try:
        code = main()
    except KeyboardInterrupt:
        code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    exit_now(int(code or 0))


def exit_now(code: int) -> None:
    """End a node process whose node is destroyed and whose rclpy is shut down: its DDS
    participant goes at once (the graph forgets the node), the exit hooks run (coverage's,
    for one), the streams are flushed, and the interpreter's teardown of torch, numba and
    the middleware's libraries is skipped: it took 0.7 s idle and over 2 s under load, past
    issue 12's 2 s from a signal to the exit."""
    import atexit
    import gc

    with contextlib.suppress(Exception):  # nothing to destroy when rclpy never started
        from rclpy.utilities import get_default_context

        _quiet_teardown()
        gc.collect()  # the executor and node objects that still hold the context
        get_default_context().destroy()
    atexit._run_exitfuncs()
    _flush_streams()
    os._exit(code)


def node_args(argv: Sequence[str] | None = None) -> list[str]:
    """The arguments after ``--ros-args`` handling is removed (for a node's own argparse)."""
    from rclpy.utilities import remove_ros_args

    return remove_ros_args(list(sys.argv if argv is None else argv))[1:]
