"""What orni opens to the network: the one place that decides it (docs/networking.md).

**DDS.**  :func:`apply_dds_policy` runs in every orni process before ``rclpy.init`` -- through
:func:`orni_sim.ros.env.ensure_ros_env`, which the nodes (``ros2 run`` with or without the shim), the
``orni`` CLI, the ``ros2`` shim, the test suite and the benchmarks call first.  The first rule
that matches decides:

1. ``ORNI_DDS=open`` (the documented switch for multi-host runs; ``orni run --dds open``):
   nothing is set -- plain ROS 2 / Fast DDS defaults, sockets on every interface.
   ``ORNI_DDS=loopback`` forces the loopback profile whatever else is set.
2. ``FASTDDS_DEFAULT_PROFILES_FILE`` names a profile of your own: used exactly as it is,
   nothing is set (not even the discovery range).
3. Your own network choice -- ``ROS_AUTOMATIC_DISCOVERY_RANGE`` = ``SUBNET`` / ``SYSTEM_DEFAULT``,
   or ``ROS_STATIC_PEERS``, or ``ROS_DISCOVERY_SERVER``: respected, nothing set, reported as open.
4. ``RMW_IMPLEMENTATION`` is not Fast DDS: the profile cannot apply;
   ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set (discovery stays local, sockets unchecked).
5. Otherwise -- nothing set, ``LOCALHOST`` or ``OFF`` -- **loopback**:
   ``FASTDDS_DEFAULT_PROFILES_FILE`` = the shipped ``config/fastdds_loopback.xml`` (UDPv4 on
   127.0.0.1 only, shared memory, no multicast, the initial peer 127.0.0.1) and
   ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT`` (``OFF`` is kept).  Not ``LOCALHOST``: under it
   rmw_fastrtps appends a UDPv4 transport of its own, without the whitelist, to the profile's
   transports, and that transport binds two sender sockets, on 0.0.0.0 and on the external
   address.  The profile does what LOCALHOST does (local discovery) without them.

Bad values (``ORNI_DDS``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``, a profile file that does not exist)
raise :class:`~orni_sim.base.errors.ConfigError`: one line naming the variable, exit 2.

**Everything else orni serves** binds :data:`LOOPBACK_HOST`.  Use :func:`loopback_address` for a
``host:port`` and :func:`dask_local_cluster_kwargs` for a Dask ``LocalCluster`` (scheduler,
workers and dashboard on 127.0.0.1; the dashboard's default ``:8787`` listens on every interface).

``python -m orni_sim.ros.network`` prints the decision for the current environment;
``--profile-path`` prints the shipped profile's path; ``--exports`` prints ``export`` lines that
give any other ROS 2 program the same configuration.
"""
from __future__ import annotations

import os
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path

from orni_sim.base.errors import ConfigError

#: the address every server orni starts binds (rerun, and later Dask's scheduler, workers, dashboard)
LOOPBACK_HOST = "127.0.0.1"

#: environment variable: ``loopback`` | ``open`` | ``auto`` (or unset: the rules above)
DDS_SWITCH = "ORNI_DDS"
DDS_SWITCH_VALUES = ("auto", "loopback", "open")
#: the values rcl accepts for ROS_AUTOMATIC_DISCOVERY_RANGE
DISCOVERY_RANGES = ("OFF", "LOCALHOST", "SUBNET", "SYSTEM_DEFAULT")
PROFILE_FILE_NAME = "fastdds_loopback.xml"
#: environment variable: why the process that set the loopback profile chose it (its children say so, not
#: "inherited"); set together with FASTDDS_DEFAULT_PROFILES_FILE, removed by any other decision
DECIDED_VAR = "ORNI_DDS_DECIDED"
#: the variables this policy reads and writes (benchmarks / tests copy them between environments)
DDS_VARIABLES = (DDS_SWITCH, "FASTDDS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                 "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "RMW_IMPLEMENTATION", DECIDED_VAR)
_FASTDDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")

_PKG_CONFIG = Path(__file__).resolve().parents[1] / "config"       # orni_sim/config (package data)


def loopback_address(port: int = 0) -> str:
    """``127.0.0.1:<port>`` (0: any free port) -- e.g. Dask's ``dashboard_address``."""
    return f"{LOOPBACK_HOST}:{int(port)}"


def dask_local_cluster_kwargs(dashboard: bool = False) -> dict:
    """Keyword arguments for ``distributed.LocalCluster`` that keep scheduler, workers and
    dashboard on loopback (``dashboard=False``: no dashboard at all)."""
    return {"host": LOOPBACK_HOST, "dashboard_address": loopback_address(0) if dashboard else None}


def profile_candidates() -> "list[Path]":
    """Where the shipped profile may be: the package's own ``config/`` (editable install, venv,
    colcon), then ``<prefix>/share/orni_sim/config/`` of this interpreter and of every
    AMENT_PREFIX_PATH entry."""
    out = [_PKG_CONFIG / PROFILE_FILE_NAME, Path(sys.prefix) / "share" / "orni_sim" / "config" / PROFILE_FILE_NAME]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(Path(prefix) / "share" / "orni_sim" / "config" / PROFILE_FILE_NAME)
    return out


def profile_path() -> Path:
    """The shipped loopback profile (``orni_sim/config/fastdds_loopback.xml``)."""
    for c in profile_candidates():
        if c.is_file():
            return c
    raise ConfigError(f"DDS: the loopback profile {PROFILE_FILE_NAME} is missing from the orni_sim package "
                      f"({_PKG_CONFIG}); reinstall it (make venv)")


def _is_shipped_profile(path: str) -> bool:
    """``path`` is orni's profile: one of the shipped files, or a byte-identical copy (another
    checkout or install of orni, inherited from a parent process)."""
    try:
        real = os.path.realpath(path)
        shipped = [c for c in profile_candidates() if c.is_file()]
        if any(os.path.realpath(c) == real for c in shipped):
            return True
        if not shipped or not os.path.isfile(real):
            return False
        return Path(real).read_bytes() == shipped[0].read_bytes()
    except OSError:
        return False


@dataclass(frozen=True)
class DdsConfig:
    """The decision: ``mode`` is ``loopback``, ``profile`` (the user's own), ``open`` or ``other-rmw``."""

    mode: str
    reason: str
    closed: bool
    profile: "str | None" = None
    discovery_range: "str | None" = None
    #: what apply_dds_policy sets in the environment (name -> value; None: removed)
    sets: dict = field(default_factory=dict)

    def describe(self) -> str:
        rng = self.discovery_range or "unset (rcl default: SUBNET)"
        if self.mode == "loopback":
            return (f"loopback only ({self.reason}): Fast DDS profile {self.profile} -- UDPv4 on 127.0.0.1 and "
                    f"shared memory, no multicast; ROS_AUTOMATIC_DISCOVERY_RANGE={rng}; no other host can reach "
                    f"this stack ({DDS_SWITCH}=open opens it)")
        if self.mode == "profile":
            return (f"your Fast DDS profile {self.profile} (FASTDDS_DEFAULT_PROFILES_FILE), used as it is; "
                    f"ROS_AUTOMATIC_DISCOVERY_RANGE={rng}; what is open is what that profile opens")
        if self.mode == "open":
            what = f"your Fast DDS profile {self.profile}" if self.profile else "ROS 2 / Fast DDS defaults"
            return (f"OPEN ({self.reason}): {what}, ROS_AUTOMATIC_DISCOVERY_RANGE={rng}; "
                    f"sockets on every interface: other hosts can discover this stack and publish into it")
        return (f"{self.reason}: the loopback profile is Fast DDS only and does not apply; "
                f"ROS_AUTOMATIC_DISCOVERY_RANGE={rng}; sockets not restricted by orni")


def _get(env, name: str) -> str:
    return (env.get(name) or "").strip()


def decide(env: "dict | os._Environ | None" = None) -> DdsConfig:
    """The DDS configuration for ``env`` (default ``os.environ``), without changing it."""
    env = os.environ if env is None else env
    cfg = _decide(env)
    if cfg.mode != "loopback" and DECIDED_VAR in env:     # a parent's reason no longer holds: removed
        cfg = DdsConfig(cfg.mode, cfg.reason, cfg.closed, cfg.profile, cfg.discovery_range,
                        {**cfg.sets, DECIDED_VAR: None})
    return cfg


def _decide(env) -> DdsConfig:
    switch = _get(env, DDS_SWITCH).lower() or "auto"
    if switch not in DDS_SWITCH_VALUES:
        raise ConfigError(f"{DDS_SWITCH}: {env.get(DDS_SWITCH)!r} is not one of {', '.join(DDS_SWITCH_VALUES)}")
    rng = _get(env, "ROS_AUTOMATIC_DISCOVERY_RANGE").upper()
    if rng and rng not in DISCOVERY_RANGES:
        raise ConfigError(f"ROS_AUTOMATIC_DISCOVERY_RANGE: {env.get('ROS_AUTOMATIC_DISCOVERY_RANGE')!r} is not one "
                          f"of {', '.join(DISCOVERY_RANGES)}")
    user_profile = _get(env, "FASTDDS_DEFAULT_PROFILES_FILE")
    ours = bool(user_profile) and _is_shipped_profile(user_profile)

    def loopback(reason: str, said: "str | None" = None) -> DdsConfig:
        """``reason``: this process's decision, passed on to children as DECIDED_VAR; ``said``: the text
        (default the reason)."""
        path = str(profile_path())
        new_rng = "OFF" if rng == "OFF" else "SYSTEM_DEFAULT"
        return DdsConfig("loopback", said or reason, True, path, new_rng,
                         {"FASTDDS_DEFAULT_PROFILES_FILE": path, "ROS_AUTOMATIC_DISCOVERY_RANGE": new_rng,
                          DECIDED_VAR: reason})

    if switch == "open":
        # plain defaults: the orni profile inherited from a parent (or exported by hand) is dropped;
        # a profile of the user's own stays (and is named)
        return DdsConfig("open", f"{DDS_SWITCH}=open", False, None if ours else (user_profile or None), rng or None,
                         {"FASTDDS_DEFAULT_PROFILES_FILE": None} if ours else {})
    if switch == "loopback":
        overridden = [f"{k}={_get(env, k)}" for k in ("FASTDDS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                      "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")
                      if _get(env, k) and not (k == "FASTDDS_DEFAULT_PROFILES_FILE" and ours)
                      and not (k == "ROS_AUTOMATIC_DISCOVERY_RANGE" and rng in ("SYSTEM_DEFAULT", "OFF"))]
        return loopback(f"{DDS_SWITCH}=loopback" + (f", overriding {', '.join(overridden)}" if overridden else ""))
    if user_profile and not ours:
        if not Path(user_profile).is_file():
            raise ConfigError(f"FASTDDS_DEFAULT_PROFILES_FILE: {user_profile} does not exist")
        return DdsConfig("profile", "FASTDDS_DEFAULT_PROFILES_FILE", False, user_profile, rng or None)
    if ours:
        decided = _get(env, DECIDED_VAR)
        if decided:      # set by the orni process that started this one: its reason, said as such
            return loopback(decided, f"{decided}; applied by the orni process that started this one")
        return loopback("orni's profile in your FASTDDS_DEFAULT_PROFILES_FILE")
    if rng in ("SUBNET", "SYSTEM_DEFAULT"):
        return DdsConfig("open", f"your ROS_AUTOMATIC_DISCOVERY_RANGE={rng}", False, None, rng)
    for k in ("ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER"):
        if _get(env, k):
            return DdsConfig("open", f"your {k}={_get(env, k)}", False, None, rng or None)
    rmw = _get(env, "RMW_IMPLEMENTATION")
    if rmw not in _FASTDDS_RMWS:
        r = rng or "LOCALHOST"
        return DdsConfig("other-rmw", f"RMW_IMPLEMENTATION={rmw}", False, None, r,
                         {} if rng else {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    if rng == "LOCALHOST":
        return loopback("your ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, carried out by the profile")
    if rng == "OFF":
        return loopback("your ROS_AUTOMATIC_DISCOVERY_RANGE=OFF")
    return loopback("default")


#: the decision last applied to os.environ in this process (for the start-up log line), and the
#: values the variables it set had before (a second call decides afresh from those)
_APPLIED: "DdsConfig | None" = None
_BEFORE: dict = {}


def apply_dds_policy(environ: "dict | os._Environ | None" = None) -> DdsConfig:
    """Decide (see the module doc) and set the variables in ``environ`` (default ``os.environ``;
    call before ``rclpy.init``).  Raises ConfigError for a bad value.  Called again in the same
    process (e.g. after ``orni run --dds open`` set ORNI_DDS), it first restores what it set."""
    global _APPLIED
    env = os.environ if environ is None else environ
    if env is os.environ and _APPLIED is not None:
        for k, v in _BEFORE.items():
            if v is None:
                env.pop(k, None)
            else:
                env[k] = v
        _BEFORE.clear()
    cfg = decide(env)
    if env is os.environ:
        _BEFORE.update({k: env.get(k) for k in cfg.sets})
        _APPLIED = cfg
    for k, v in cfg.sets.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return cfg


def applied() -> DdsConfig:
    """The configuration in force in this process (applied now if nothing was yet)."""
    return _APPLIED if _APPLIED is not None else apply_dds_policy()


def log_line(prog: str) -> str:
    """The one start-up line: ``<prog>: DDS: <what is in force>``."""
    return f"{prog}: DDS: {applied().describe()}"


def main(argv: "list[str] | None" = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m orni_sim.ros.network", description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--profile-path", action="store_true", help="print the shipped loopback profile's path")
    g.add_argument("--exports", action="store_true", help="print export lines giving this configuration")
    a = ap.parse_args(argv)
    try:
        if a.profile_path:
            print(profile_path())
            return 0
        env = dict(os.environ)
        cfg = apply_dds_policy(env)
    except ConfigError as err:
        print(f"orni_sim.ros.network: error: {err}", file=sys.stderr)
        return err.exit_code
    if a.exports:
        for k, v in cfg.sets.items():
            if k != DECIDED_VAR:     # a program started from that shell was not started by an orni process
                print(f"unset {k}" if v is None else f"export {k}={shlex.quote(v)}")
        return 0
    print(f"DDS: {cfg.describe()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
