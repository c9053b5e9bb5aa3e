"""Sweep chunks on Dask: a LocalCluster on this machine (loopback only) or an existing cluster.

``--dask local`` starts ``distributed.LocalCluster`` with the keywords of
:func:`orni_sim.ros.network.dask_local_cluster_kwargs`: the scheduler, the nannies and the workers
bind 127.0.0.1, and there is no dashboard (Dask's default ``:8787`` listens on every interface); the
scheduler's plain HTTP routes (health, metrics) take an ephemeral port on 127.0.0.1.
``--dask tcp://HOST:8786`` connects to a scheduler someone started (``dask scheduler`` and ``dask
worker``, or dask-jobqueue on SLURM); orni starts nothing there, it only connects out.  The connect
is bounded (``--dask-timeout``, 10 s): a malformed address is a one-line ConfigError (exit 2); an
address where nothing answers, or where something that is not a Dask scheduler answers (an HTTP
server, a silent listener), is a one-line DaskError (exit 1) within the timeout.

Each chunk is one task (``pure=False``, the sweep travels inside it: nothing is scattered, so a
lost worker loses nothing but its tasks in flight).  When a worker dies, the scheduler re-runs its
tasks on the others (up to ``distributed.scheduler.allowed-failures`` times); the driver takes
each chunk's result once, as its future completes.
"""
from __future__ import annotations

import logging
import socket
import uuid

from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.ros.network import dask_local_cluster_kwargs, loopback_address

#: how long ``--dask ADDRESS`` waits for a scheduler to answer (s): connect, handshake, identity
DEFAULT_CONNECT_TIMEOUT_S = 10.0


class DaskError(OrniError):
    exit_code = 1


def local_cluster(n_workers: int):
    """A LocalCluster on 127.0.0.1: ``n_workers`` single-threaded worker processes, no dashboard.

    The scheduler serves its plain HTTP routes (health, Prometheus metrics, JSON info) even without a
    dashboard; with ``dashboard_address=None`` it would take 127.0.0.1:8787, so it is given an
    ephemeral port on 127.0.0.1 instead (two sweeps, or someone's own dashboard, never collide)."""
    import distributed  # optional: only --dask needs it (1.3 s to import)

    return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, protocol="tcp",
                        silence_logs=logging.ERROR,
                        scheduler_kwargs={"dashboard": False, "dashboard_address": loopback_address(0)},
                        **dask_local_cluster_kwargs(dashboard=False))


def _parse(address: str) -> None:
    """ConfigError (exit 2) unless ``address`` is a well-formed scheduler address of a transport here."""
    from distributed.comm import registry
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address, strict=True)
        if scheme not in ("tcp", "tls", "ucx"):
            raise ValueError(f"scheme {scheme}:// is not a network transport")
        host, port = parse_host_port(loc)
        if not host:
            raise ValueError("no host")
        if not 0 < port < 65536:
            raise ValueError(f"port {port} is out of range")
        registry.get_backend(scheme)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"--dask {address}: not a scheduler address such as tcp://HOST:8786 "
                          f"({' '.join(str(exc).split())})") from None


def check_scheduler(address: str, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> None:
    """Connect to ``address`` and ask who answers, all within ``timeout_s``; a one-line error unless a
    Dask scheduler does.  Dask's own connect bounds only the TCP connect: a server that accepts and
    stays silent would hang its handshake for ever, and one that answers in another protocol (HTTP)
    makes it read a frame length out of the reply ('Unable to allocate 3.07 EiB')."""
    import asyncio

    from distributed.comm import connect as comm_connect
    from distributed.security import Security

    _parse(address)
    where = f"--dask {address}"
    if address.startswith("tcp://"):   # a refused port fails at once here (Dask would retry it until its timeout)
        from distributed.comm.addressing import parse_host_port

        try:
            socket.create_connection(parse_host_port(address[len("tcp://"):]), timeout=timeout_s).close()
        except OSError as exc:
            raise DaskError(f"{where}: cannot reach a Dask scheduler ({_why_not(exc, timeout_s)})") from None

    async def ask():
        # Dask's connect retries a refused or unanswered connect until its own timeout; it is given
        # less than ours, so that "nothing there" and "something silent there" read differently
        comm = await comm_connect(address, timeout=0.8 * timeout_s, **Security().get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        who = asyncio.run(asyncio.wait_for(ask(), timeout_s))
    except asyncio.TimeoutError:
        raise DaskError(f"{where}: no Dask scheduler answered within {timeout_s:g} s (something accepted the "
                        f"connection but did not speak Dask's protocol)") from None
    except TypeError as exc:
        if address.startswith("tls://"):
            raise DaskError(f"{where}: tls:// needs the client's TLS files in the Dask configuration "
                            f"(distributed.comm.tls.client)") from None
        raise DaskError(f"{where}: the {address.split(':', 1)[0]} transport is not usable here "
                        f"({' '.join(str(exc).split())[:120]})") from None
    except OSError as exc:           # refused, unreachable, timed out, closed by the peer
        raise DaskError(f"{where}: cannot reach a Dask scheduler ({_why_not(exc, timeout_s)})") from None
    except Exception:  # noqa: BLE001 -- a reply in another protocol: any decoding failure
        raise DaskError(f"{where}: the server there is not a Dask scheduler (its reply is not in Dask's "
                        f"protocol: an HTTP or other server?)") from None
    kind = who.get("type") if isinstance(who, dict) else None
    if kind != "Scheduler":
        raise DaskError(f"{where}: the server there is not a Dask scheduler (it answered as "
                        f"{kind or 'something else'})")


def _why_not(exc: OSError, timeout_s: float) -> str:
    """A failed connect in a few words (Dask wraps the socket error in its own)."""
    chain, e = [], exc
    while e is not None and len(chain) < 5:
        chain.append(e)
        e = e.__cause__ or e.__context__
    if any(isinstance(x, ConnectionRefusedError) for x in chain):
        return "connection refused: nothing listens there"
    if any(isinstance(x, ConnectionResetError) for x in chain) or type(exc).__name__ == "CommClosedError":
        return "the server closed the connection: not a Dask scheduler?"
    if "Timed out" in str(exc) or any(isinstance(x, TimeoutError) for x in chain):
        return f"nothing answered within {timeout_s:g} s"
    return " ".join(str(exc).split())[:160] or type(exc).__name__


def connect(address: str, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S):
    """A Client of the scheduler at ``address``, after :func:`check_scheduler`."""
    import distributed

    check_scheduler(address, timeout_s)
    try:
        return distributed.Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise DaskError(f"--dask {address}: cannot reach the scheduler ({type(exc).__name__}: {exc})") from None


def run_on_dask(sweep, chunks, address: str, jobs: int, lanes_per_call: int, run_chunk,
                timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S):
    """Yield (chunk, result) as the chunks' tasks complete."""
    import distributed

    cluster = None
    if address == "local":
        cluster = local_cluster(jobs)
        client = distributed.Client(cluster)
    else:
        client = connect(address, timeout_s)
    token = uuid.uuid4().hex[:8]
    try:
        futs = {}
        for c in chunks:
            f = client.submit(run_chunk, sweep, c.samples, lanes_per_call, pure=False,
                              key=f"orni-sweep-{sweep.name}-{c.key}-{token}")
            futs[f] = c
        for f in distributed.as_completed(list(futs)):
            c = futs.pop(f)
            try:
                res = f.result()
            except OrniError:
                raise
            except distributed.client.FutureCancelledError as exc:
                raise DaskError(f"chunk {c.key}: cancelled ({exc})") from None
            except Exception as exc:  # noqa: BLE001 -- a worker-side failure, named in one line
                raise DaskError(f"chunk {c.key} failed on the cluster: {type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else ''}") from None
            f.release()
            yield c, res
    finally:
        try:
            client.cancel(list(futs))
        except Exception:  # noqa: BLE001 -- best effort on the way out
            pass
        client.close()
        if cluster is not None:
            cluster.close()
