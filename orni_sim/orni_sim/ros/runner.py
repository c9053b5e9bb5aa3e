"""Entry-point plumbing shared by every orni rclpy node.

``run_node(prog, factory)`` is the whole ``main()`` of a node:

* ``ensure_ros_env()`` first (the DDS configuration of :mod:`orni_sim.ros.network` -- the loopback
  profile unless the user chose otherwise -- and AMENT_PREFIX_PATH), then ONE line
  ``<prog>: DDS: ...`` saying which DDS configuration is in force;
* ``rclpy.init`` with the process arguments (``--ros-args -p``, ``--params-file``);
* builds the node with ``factory()``; an :class:`~orni_sim.base.errors.OrniError`
  (e.g. a bad parameter) becomes ONE line ``<prog>: error: <msg>`` and exit 2;
* spins until Ctrl-C (SIGINT -> KeyboardInterrupt, rclpy's handler), SIGTERM or SIGHUP
  (our handler: a flag polled every ``SPIN_POLL_S``, see the note in ``run_node``), then
  runs ``on_shutdown`` (further signals are noted, not obeyed, until it is done), destroys the
  node and exits 128+N for signal N (130, 143, 129) -- 0 or the node's own status otherwise;
* under ``orni run`` (``ORNI_PARENT_PID`` set by :class:`orni.launch.Launcher`): the node gets
  SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``, :func:`die_with_parent`), so a
  SIGKILLed ``orni run`` leaves no orphan, and each node still finishes its files.

A node may define ``spin_loop(executor) -> int`` (its own loop: the plant's lockstep / real-time
stepping; it must poll :func:`stop_requested` at least every ``SPIN_POLL_S``), ``exit_status``
(set it to end the default spin loop with that status) and ``on_shutdown()`` (result files and
the exit summary; called after SIGINT / SIGTERM too).  The executor is :func:`make_executor`
(``$ORNI_EXECUTOR``: ``events`` by default, ``single``).  The topic names and the QoS are in
:mod:`orni_sim.ros.topics`.

``declare_parameters(node, specs)`` declares every parameter with dynamic typing
(so ``-p rate_hz:=100`` is accepted for a float), rejects overrides of names the
node does not declare, and returns a :class:`~orni_sim.base.configio.Validator` over
the resolved values, so nodes validate parameters exactly like config files.
"""
from __future__ import annotations

import signal
import sys
from typing import Any, Callable, Iterable

from orni_sim.base.configio import Validator
from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.ros.env import ensure_ros_env
from orni_sim.ros.network import log_line

#: parameter names every rclpy node accepts without declaring them itself
BUILTIN_PARAMS = ("use_sim_time", "start_type_description_service")
BUILTIN_PREFIXES = ("qos_overrides.",)


def _one_line(text: Any) -> str:
    return " ".join(str(text).split())


def declare_parameters(node, specs: "Iterable[tuple[str, Any, str]]") -> Validator:
    """Declare ``(name, default, description-with-unit)`` parameters; return a Validator.

    The Validator's source is ``parameters``, so errors read
    ``parameters: 'mode': 'xyz' is not one of pi, pd``.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    specs = list(specs)
    names = [s[0] for s in specs]
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    for name in overrides:
        if name in names or name in BUILTIN_PARAMS or name.startswith(BUILTIN_PREFIXES):
            continue
        raise ConfigError(f"parameters: '{name}': unknown parameter for this node "
                          f"(known: {', '.join(names)})")
    values: dict = {}
    for name, default, description in specs:
        desc = ParameterDescriptor(description=description, dynamic_typing=True)
        try:
            param = node.declare_parameter(name, default, desc)
        except Exception as exc:  # noqa: BLE001 -- rclpy ParameterException & co.
            raise ConfigError(f"parameters: '{name}': {_one_line(exc)}") from None
        val = param.value
        if isinstance(val, (list, tuple)) or type(val).__name__ == "array":
            val = list(val)
        values[name] = val
    return Validator(values, source="parameters")


def format_params(values: "dict[str, Any]") -> str:
    """``k=v`` pairs on one line, in declaration order (bools as true/false)."""
    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return repr(v) if (v == "" or " " in v) else v
        return repr(v)
    return " ".join(f"{k}={fmt(v)}" for k, v in values.items())


def format_resolved(values: "dict[str, Any]", in_force: "dict[str, Any] | None" = None, source: str = "") -> str:
    """The resolved-parameter log line: the parameters given a value, then the values IN FORCE that came from
    elsewhere (``source``: the run spec, the scenario, the controller config) -- an unset parameter (None) is
    not shown as None while another value is in force.  Under ``run_spec`` the ``scenario`` parameter is not
    used (the spec names the scenario) and is left out."""
    in_force = dict(in_force or {})
    given = {k: v for k, v in values.items() if v is not None and k not in in_force
             and not (k == "scenario" and values.get("run_spec"))}
    line = format_params(given)
    if in_force:
        line += f"; in force{f' (from {source})' if source else ''}: {format_params(in_force)}"
    return line


_STOP_REQUESTED = []
#: the signals that stop a node like Ctrl-C does
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _quiet_exit(signum, frame):  # noqa: ARG001
    _STOP_REQUESTED.append(signum)
    raise SystemExit(128 + signum)


#: how often the spin loop looks for a SIGTERM / SIGHUP (s)
SPIN_POLL_S = 0.05
_TERM_REQUESTED = []


def _on_sigterm(signum, frame):  # noqa: ARG001
    _TERM_REQUESTED.append(signum)


def stop_requested() -> bool:
    """True once SIGTERM or SIGHUP arrived (for node bodies with loops of their own)."""
    return bool(_TERM_REQUESTED)


#: environment variable: the pid of the process that started this node (orni.launch.Launcher sets it)
PARENT_PID_ENV = "ORNI_PARENT_PID"
_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """With ``$ORNI_PARENT_PID``: SIGTERM from the kernel when the parent dies (``prctl(PR_SET_PDEATHSIG)``,
    Linux), handled like any SIGTERM (the node finishes its files); a parent already gone (it died
    while this process started) -> exit 143 now.  Without the variable: nothing."""
    import os

    raw = os.environ.get(PARENT_PID_ENV, "").strip()
    if not raw.isdigit():
        return
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):    # not Linux: the process group is the fallback (orni.launch)
        return
    if os.getppid() != int(raw):
        raise SystemExit(128 + signal.SIGTERM)


#: executor of every orni node: ``events`` (rclpy.experimental.EventsExecutor, default: a round trip
#: of p50 0.25 ms here against 0.67 ms with the SingleThreadedExecutor, benchmarks/bench_sil.py) or
#: ``single``; environment variable ORNI_EXECUTOR
EXECUTORS = ("events", "single")


def make_executor():
    """The node executor chosen by $ORNI_EXECUTOR (default ``events``; ``single`` if unavailable)."""
    import os

    from rclpy.executors import SingleThreadedExecutor

    kind = os.environ.get("ORNI_EXECUTOR", "events").strip().lower() or "events"
    if kind not in EXECUTORS:
        raise OrniError(f"ORNI_EXECUTOR: {kind!r} is not one of {', '.join(EXECUTORS)}")
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            return SingleThreadedExecutor()
        return EventsExecutor()
    return SingleThreadedExecutor()


#: environment variable: SCHED_FIFO priority (1..99) for a node and the DDS threads it starts;
#: unset / 0 = the normal scheduler.  ``orni run --rt-priority N`` sets it for plant, mrac, pilot.
RT_PRIORITY_ENV = "ORNI_RT_PRIORITY"


def set_rt_priority_from_env(prog: str) -> int:
    """Apply $ORNI_RT_PRIORITY (SCHED_FIFO) to this process; returns the priority in force (0 = none).
    Not permitted (no CAP_SYS_NICE) -> one warning line, normal scheduling."""
    import os

    raw = os.environ.get(RT_PRIORITY_ENV, "").strip()
    if not raw:
        return 0
    try:
        prio = int(raw)
    except ValueError:
        raise OrniError(f"{RT_PRIORITY_ENV}: {raw!r} is not an integer in 0..99") from None
    if not 0 <= prio <= 99:
        raise OrniError(f"{RT_PRIORITY_ENV}: {prio} is not in 0..99")
    if prio == 0:
        return 0
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except (OSError, AttributeError) as exc:
        print(f"{prog}: warning: {RT_PRIORITY_ENV}={prio}: cannot use SCHED_FIFO ({type(exc).__name__}); "
              f"normal scheduling", file=sys.stderr, flush=True)
        return 0
    return prio


def node_main(prog: str, module: str, cls: str, argv: "list[str] | None" = None) -> int:
    """A node's console-script entry: quiet signal handling first, then import the node module (it
    imports rclpy at its top, ~0.3 s: a Ctrl-C / SIGTERM meanwhile is a quiet exit 0), then
    :func:`run_node` with its node class."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _quiet_exit)
    die_with_parent()
    import importlib

    try:
        mod = importlib.import_module(module)
    except ImportError:
        if _STOP_REQUESTED:     # the SystemExit surfaced as a failed C-extension import
            return 128 + _STOP_REQUESTED[0]
        raise
    return run_node(prog, getattr(mod, cls), argv)


def run_node(prog: str, factory: Callable[[], Any], argv: "list[str] | None" = None, *,
             cli_options: bool = False) -> int:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM; returns the exit status.
    ``cli_options``: the node parsed its own command-line options (the recorder and the viewer), so
    arguments outside ``--ros-args`` are not an error here."""
    # Until rclpy owns the signals, Ctrl-C / SIGTERM / SIGHUP during start-up (importing rclpy
    # takes ~0.1 s) means a quiet exit 128+N, not a traceback.
    for sig in STOP_SIGNALS:
        signal.signal(sig, _quiet_exit)
    die_with_parent()
    try:
        ensure_ros_env()             # before rclpy.init: `ros2 run` without the shim is closed too
    except OrniError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return err.exit_code

    print(log_line(prog), file=sys.stderr, flush=True)
    args = list(sys.argv if argv is None else argv)
    try:
        import rclpy
        from rclpy.executors import ExternalShutdownException
        from rclpy.utilities import remove_ros_args
    except ImportError:
        if _STOP_REQUESTED:  # the SystemExit surfaced as a failed C-extension import
            return 128 + _STOP_REQUESTED[0]
        raise

    # SIGINT: rclpy's own handling (KeyboardInterrupt out of spin).  SIGTERM, SIGHUP: ours.
    # rclpy 9.1.2's SIGTERM handling loses the wake-up now and then (a plain
    # rclpy.spin() node hung on 4 of 40 SIGTERMs here), so rclpy handles SIGINT
    # only, and SIGTERM / SIGHUP set a flag that the spin loop polls every SPIN_POLL_S.
    from rclpy.signals import SignalHandlerOptions

    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        set_rt_priority_from_env(prog)   # before rclpy.init: the DDS threads inherit it
    except OrniError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return err.exit_code
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.SIGINT)
    except Exception as exc:  # noqa: BLE001 -- RCLError etc. for malformed --ros-args
        msg = _one_line(exc).split(", at /")[0]  # drop rcl's C source locations
        print(f"{prog}: error: bad ROS arguments: {msg}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _on_sigterm)
    signal.signal(signal.SIGHUP, _on_sigterm)
    node = None
    executor = None
    status = 0
    try:
        # the executor exists before the node logs anything, so a signal that
        # arrives right after start-up never interrupts its construction
        executor = make_executor()
        extra = [] if cli_options else remove_ros_args(args=args)[1:]
        if extra:
            raise OrniError(f"unexpected argument {extra[0]!r} (node parameters go after "
                            f"--ros-args: --ros-args -p name:=value, or --params-file FILE)")
        node = factory()
        executor.add_node(node)
        import gc

        gc.collect()
        gc.freeze()  # start-up objects (model, config, rclpy) leave the collector's generations: shorter pauses
        loop = getattr(node, "spin_loop", None)
        if callable(loop):
            # the node runs its own loop (plant: lockstep / real-time stepping); it must call
            # stop_requested() at least every SPIN_POLL_S and return its exit status
            status = int(loop(executor) or 0)
        else:
            while not _TERM_REQUESTED and rclpy.ok() and getattr(node, "exit_status", None) is None:
                executor.spin_once(timeout_sec=SPIN_POLL_S)
            status = int(getattr(node, "exit_status", None) or 0)
    except OrniError as err:
        if not rclpy.ok():  # a signal shut the context down during start-up
            status = 128 + signal.SIGINT
        else:
            print(f"{prog}: error: {err}", file=sys.stderr)
            status = err.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 128 + signal.SIGINT
    except Exception:  # noqa: BLE001
        # SIGINT shuts the context down from rclpy's signal handler; an executor that was
        # just building its wait set then raises RCLError("context is not valid").
        # That is the same clean shutdown; anything else is a real bug: re-raise.
        if rclpy.ok():
            raise
        status = 128 + signal.SIGINT
    finally:
        for sig in STOP_SIGNALS:     # a second Ctrl-C / SIGTERM must not cut the result files short
            signal.signal(sig, _on_sigterm)
        if _TERM_REQUESTED and status in (0, None):
            status = 128 + _TERM_REQUESTED[0]
        fin = getattr(node, "on_shutdown", None) if node is not None else None
        if callable(fin):
            try:
                fin()  # result files, exit summary: also after SIGINT / SIGTERM
            except OrniError as err:
                print(f"{prog}: error: {err}", file=sys.stderr)
                status = status or err.exit_code
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:  # noqa: BLE001 -- shutting down anyway
                pass
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 -- shutting down anyway
                pass
        rclpy.try_shutdown()
    return status


def wait_acked(publishers, seconds: float) -> None:
    """Before a node's writers go: wait, at most ``seconds`` each, until every reader has acknowledged
    what they sent (at once when all are up to date) -- a lagging reader's lost sample is re-sent only
    at the writer's next heartbeat (3 s), so ``seconds`` > 3.  None entries are skipped."""
    from rclpy.duration import Duration

    for pub in publishers:
        try:
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=seconds))
        except Exception:  # noqa: BLE001 -- shutting down anyway (the context may be gone)
            pass


def cpu_s() -> float:
    """CPU time (user + system, s) this process has used so far (for the nodes' exit summaries)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def log_when_publishers_leave(node, topic: str, what: str, period_s: float = 1.0):
    """A timer (every ``period_s`` s) that logs ONE line when ``topic``'s publishers, seen before, are all
    gone -- for the mrac and the pilot: ``/orni/state``, the plant has ended its run -- and says that this
    node keeps running until it is stopped (Ctrl-C; ``orni run`` stops every node itself).  A node
    started by hand (``ros2 run``) is a ROS server: it does not exit with its peer."""
    seen = [False]

    def check():
        n = node.count_publishers(topic)
        if n:
            seen[0] = True
        elif seen[0]:
            seen[0] = False
            node.get_logger().info(f"{what} has ended (no publisher on {topic} any more); this node keeps "
                                   f"running until stopped (Ctrl-C)")
    return node.create_timer(period_s, check)
