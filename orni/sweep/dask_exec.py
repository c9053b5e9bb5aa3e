"""Sweep chunks on Dask: a LocalCluster on this machine (loopback only) or an existing cluster.

``--dask local`` starts ``distributed.LocalCluster`` with the keywords of
:func:`orni_sim.ros.network.dask_local_cluster_kwargs`: the scheduler, the nannies and the workers
bind 127.0.0.1, and there is no dashboard (Dask's default ``:8787`` listens on every interface); the
scheduler's plain HTTP routes (health, metrics) take an ephemeral port on 127.0.0.1.
``--dask tcp://HOST:8786`` connects to a scheduler someone started (``dask scheduler`` and ``dask
worker``, or dask-jobqueue on SLURM); orni starts nothing there, it only connects out.

Each chunk is one task (``pure=False``, the sweep travels inside it: nothing is scattered, so a
lost worker loses nothing but its tasks in flight).  When a worker dies, the scheduler re-runs its
tasks on the others (up to ``distributed.scheduler.allowed-failures`` times); the driver takes
each chunk's result once, as its future completes.
"""
from __future__ import annotations

import logging
import uuid

from orni_sim.base.errors import OrniError
from orni_sim.ros.network import dask_local_cluster_kwargs, loopback_address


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


def connect(address: str, timeout_s: float = 10.0):
    import distributed

    try:
        return distributed.Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise DaskError(f"--dask {address}: cannot reach the scheduler ({type(exc).__name__}: {exc})") from None


def run_on_dask(sweep, chunks, address: str, jobs: int, lanes_per_call: int, run_chunk):
    """Yield (chunk, result) as the chunks' tasks complete."""
    import distributed

    cluster = None
    if address == "local":
        cluster = local_cluster(jobs)
        client = distributed.Client(cluster)
    else:
        client = connect(address)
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
