"""Dask workers from a batch queue (SLURM, PBS) through dask-jobqueue, for ``--cluster``.

A cluster object submits batch jobs that each start one Dask worker with ``cores`` threads;
the campaign executor connects to its scheduler like to any ``--scheduler`` address and runs
one run per worker thread (one Numba thread each). The cluster lives in the command's process
and its jobs are cancelled when the command ends.
"""
import contextlib
import logging

CLUSTERS = {"slurm": "SLURMCluster", "pbs": "PBSCluster"}
log = logging.getLogger("soilbin.cluster")


def cluster_options(execution) -> dict:
    """The keyword arguments of the dask-jobqueue cluster from an ``execution`` config (the
    keys set; dask's configuration gives the others)."""
    d = execution.model_dump(exclude={"jobs"}, exclude_none=True)
    if not d.get("job_extra_directives"):
        d.pop("job_extra_directives", None)
    return dict(d, processes=1)


def cluster_class(kind):
    """The dask-jobqueue class of ``kind`` (``slurm`` or ``pbs``); a ValueError says what is
    missing."""
    if kind not in CLUSTERS:
        raise ValueError(f"--cluster {kind!r}; allowed: {sorted(CLUSTERS)}")
    try:
        import dask_jobqueue  # optional: the cluster extra
    except ImportError:
        raise ValueError("--cluster needs dask-jobqueue: pip install 'soilbin[cluster]'") from None
    return getattr(dask_jobqueue, CLUSTERS[kind])


def make_cluster(kind, execution):
    """A dask-jobqueue cluster of ``kind``; no job is submitted yet. A ValueError names the
    ``execution`` keys to set."""
    cls = cluster_class(kind)
    try:
        return cls(**cluster_options(execution))
    except ValueError as e:
        raise ValueError(f"--cluster {kind}: {e} (set them in the execution: block of the "
                         f"experiments file, keys {sorted(type(execution).model_fields)}, or "
                         f"in dask's jobqueue.{kind} configuration)") from None


def job_script(kind, execution) -> str:
    """The batch script each job of the cluster would run."""
    cluster = make_cluster(kind, execution)
    try:
        return cluster.job_script()
    finally:
        cluster.close()


@contextlib.contextmanager
def scheduler_address(scheduler=None, cluster=None, execution=None):
    """The scheduler to run on: ``scheduler`` as given, or that of a new ``cluster`` of
    ``execution.jobs`` batch jobs (closed on exit), or None (this machine)."""
    if cluster is None:
        yield scheduler
        return
    from dask.distributed import Client  # optional: the cluster extra

    batch = make_cluster(cluster, execution)
    try:
        batch.scale(jobs=execution.jobs)
        log.info(f"{cluster}: {execution.jobs} batch jobs submitted; waiting for the first "
                 "worker (as long as the queue takes)")
        with Client(batch) as client:
            client.wait_for_workers(1)
        yield batch.scheduler_address
    finally:
        batch.close()
