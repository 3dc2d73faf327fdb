"""Run a :class:`~.spec.Spec`: batches -> a backend -> a resumable CSV table.

Backends (one interface, :func:`run`):

* serial, in this process (``workers=1``);
* local processes (``workers=N``, the default: one per core), a
  :class:`concurrent.futures.ProcessPoolExecutor` whose workers keep their
  scenes and compiled solvers between batches; a worker that dies breaks the
  pool, which is rebuilt and the unfinished batches retried;
* Dask (``scheduler="local"``: a :class:`distributed.LocalCluster`, or
  ``"tcp://HOST:8786"``: an existing cluster), which reschedules the tasks of a
  lost worker itself.

The table ``DIR/results.csv`` gets each batch's rows as the batch arrives
(one write, flushed), so a killed sweep keeps every finished batch;
``resume=True`` keeps the batches that are complete in the file, drops a
partial last line and an incomplete batch's rows, and runs the rest.  Batch
``b`` is always the points ``b*batch ... (b+1)*batch - 1``, and a row depends on
its point alone, so a rerun batch gives the rows it gave the first time.
When every point is in, the table is rewritten sorted by point: the same spec
gives the same file on every backend.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .evaluate import batch_text, batches_text, columns
from .evaluate import rows_text as _rows_text
from .spec import Spec

TABLE = "results.csv"
META = "sweep.json"
#: tries of one batch on the local process route before its rows record the loss
MAX_TRIES = 3


class SweepError(RuntimeError):
    """The sweep cannot start or go on (output directory, cluster, resume mismatch)."""


# ------------------------------------------------------------------ progress
class Progress:
    """``points done / total, rate, time left`` on a stream, at most every ``every_s``."""

    def __init__(self, total: int, done: int = 0, stream=None, every_s: float = 1.0):
        self.total, self.done0, self.done = total, done, done
        self.stream = sys.stderr if stream is None else stream
        self.every_s, self.t0, self._last = every_s, time.perf_counter(), -math.inf

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = (self.done - self.done0) / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"{left:.0f} s" if math.isfinite(left) else "?"
        return (
            f"sweep: {self.done}/{self.total} points ({100.0 * self.done / max(self.total, 1):.0f}%), "
            f"{rate:.1f} points/s, {eta} left"
        )

    def add(self, n: int, force: bool = False) -> None:
        self.done += n
        now = time.perf_counter()
        if self.stream is not None and (force or now - self._last >= self.every_s):
            self._last = now
            print(self.line(), file=self.stream, flush=True)


# ------------------------------------------------------------------ table
def _read_done(path: Path, cols, spec: Spec) -> tuple:
    """(lines by point, batches complete) of an existing table; truncates a partial
    last line and drops the rows of incomplete batches."""
    text = path.read_text()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # a line cut by the kill
    lines = text.splitlines(keepends=True)
    if not lines:
        return {}, set()
    head = next(csv.reader([lines[0]]))
    if head != cols:
        raise SweepError(f"{path}: its columns are not this spec's; cannot resume")
    by_point = {}
    for ln in lines[1:]:
        pid = int(ln.split(",", 1)[0])
        by_point[pid] = ln  # a duplicate can only repeat a row
    n, b = spec.n_points, spec.batch
    complete = set()
    for k in range(math.ceil(n / b)):
        if all(p in by_point for p in range(k * b, min((k + 1) * b, n))):
            complete.add(k)
    keep = {p: ln for p, ln in by_point.items() if p // b in complete}
    return keep, complete


def _prepare(spec: Spec, out: Path, resume: bool):
    out.mkdir(parents=True, exist_ok=True)
    cols = columns(spec.payload())
    table, meta = out / TABLE, out / META
    info = {
        "spec": spec.source,
        "name": spec.name,
        "compute": spec.compute,
        "digest": spec.digest(),
        "n_points": spec.n_points,
        "batch": spec.batch,
        "keys": list(spec.keys),
    }
    done_batches: set = set()
    blocks: dict = {}
    if table.exists():
        if not resume:
            raise SweepError(
                f"{table} exists: pass --resume to finish that sweep, or another --out"
            )
        old = json.loads(meta.read_text()) if meta.exists() else {}
        if old.get("digest") != info["digest"]:
            raise SweepError(
                f"{out} holds another sweep ({old.get('spec')}, digest "
                f"{str(old.get('digest'))[:12]}): --resume needs the same spec"
            )
        keep, done_batches = _read_done(table, cols, spec)
        head = _rows_text(cols, [dict(zip(cols, cols))]).encode()
        parts, at = [head], len(head)
        for k in sorted(done_batches):  # each kept batch a block, as a new one is
            body = "".join(keep[p] for p in _batch_ids(spec, k)).encode()
            blocks[k] = (at, len(body))
            parts.append(body)
            at += len(body)
        tmp = table.with_suffix(".tmp")
        tmp.write_bytes(b"".join(parts))
        os.replace(tmp, table)
    else:
        table.write_text(_rows_text(cols, [dict(zip(cols, cols))]))
    meta.write_text(json.dumps(info, indent=2) + "\n")
    return cols, table, done_batches, blocks


def _batch_ids(spec: Spec, k: int) -> range:
    """The points of batch ``k``."""
    return range(k * spec.batch, min((k + 1) * spec.batch, spec.n_points))


def _batches(spec: Spec, skip: set) -> list:
    return [
        (k, list(_batch_ids(spec, k)))
        for k in range(math.ceil(spec.n_points / spec.batch))
        if k not in skip
    ]


# ------------------------------------------------------------------ backends
def _serial(spec, batches, sink):
    payload = spec.payload()
    for k, ids in batches:
        sink(k, batch_text(payload, ids, spec.points[ids]))


def _ignore_sigint():
    # Ctrl-C goes to the process group: the parent ends the sweep, workers just stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _processes(spec, batches, sink, workers: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    payload = spec.payload()
    tries = {k: 0 for k, _ in batches}
    pending = dict(batches)
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    if spec.compute == "predict" and ctx.get_start_method() == "fork":
        # the equilibrium kernels loaded here, once, and inherited by every forked worker
        # (numba and its cache: ~1 s of CPU a worker otherwise, and again in a rebuilt pool)
        from ..precompile import warm_equilibrium

        warm_equilibrium()
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_ignore_sigint)
        try:
            futs = {}
            for k, ids in pending.items():
                tries[k] += 1
                futs[pool.submit(batch_text, payload, ids, spec.points[ids])] = k
            # as_completed waits on each future once (wait(FIRST_COMPLETED) in a loop
            # re-registers on every pending future each time: quadratic in the batches)
            for f in as_completed(futs):
                try:
                    text = f.result()
                except BrokenProcessPool:
                    continue  # a worker died: every unfinished batch is retried below
                k = futs[f]
                sink(k, text)
                pending.pop(k)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if pending:
            print(
                f"sweep: a worker process died; retrying {len(pending)} unfinished "
                f"batches in a new pool",
                file=sys.stderr,
                flush=True,
            )
        for k in [k for k in pending if tries[k] >= MAX_TRIES]:
            ids = pending.pop(k)
            sink(
                k,
                _lost_rows(
                    spec,
                    ids,
                    f"the worker process running this batch died "
                    f"{tries[k]} times (killed, or out of memory)",
                ),
            )


def _lost_rows(spec, ids, why):
    from .evaluate import _raised

    cols = columns(spec.payload())
    rows = []
    for i in ids:
        r = {"point": i, **{k: float(v) for k, v in zip(spec.keys, spec.points[i])}}
        r = _raised(r, RuntimeError(why), cols[len(spec.keys) + 1 :])
        r["quantity"], r["diagnosis"] = "worker_lost", why
        rows.append(r)
    return len(rows), _rows_text(cols, rows).encode()


def dask_client(scheduler: str, workers: Optional[int]):
    """A :class:`distributed.Client` for ``"local"`` (a new LocalCluster) or an address."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError(
            "--scheduler needs Dask: pip install 'soft_gripper[cluster]' "
            "(dask[distributed]); without it use --workers N"
        ) from None
    if scheduler == "local":
        import dask

        # no dashboard, so no use for the workers' statistical profiler: it walks the task
        # thread's stack every 10 ms under the GIL (~10 % of a Table II Monte Carlo's worker
        # CPU on this machine, three alternating runs); the workers get the setting from
        # their nanny, which keeps it for a worker it restarts
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="5s"), None
    except (OSError, TimeoutError) as e:
        raise SweepError(
            f"--scheduler {scheduler}: no Dask scheduler answers there ({e}); "
            f"start one with dask scheduler / dask worker, or use "
            f"--scheduler local"
        ) from None


#: Dask tasks per worker thread: a task carries several batches (a row depends on its
#: point alone, so the rows are the same), enough of them that the ~8 ms a
#: task costs the scheduler and the worker is small beside its work, and still several
#: tasks a worker, so that the last ones balance and a lost worker costs little
TASKS_PER_THREAD = 8


def task_groups(batches: list, threads: int) -> list:
    """``batches`` ``[(k, ids), ...]`` dealt into at most ``TASKS_PER_THREAD * threads``
    groups (one batch a group when there are fewer): group ``g`` holds batches ``g, g + G,
    g + 2G, ...``.  Dealt, not cut into consecutive runs: neighbouring rows of a map cost
    alike (a band of fold rows costs ~10x a band without contact), so consecutive groups
    differ in cost several-fold and the last of them leaves a worker idle (a 2-worker
    300 x 300 map's workers spent 4.2 and 3.1 s), while dealt groups cost about the same."""
    n_tasks = max(1, min(len(batches), TASKS_PER_THREAD * max(1, threads)))
    return [batches[g::n_tasks] for g in range(n_tasks)]


def _dask(spec, batches, sink, client):
    from distributed import as_completed

    # scattered as one object (a list of one) under a key of its own (hash=False): a dict
    # given to scatter is scattered value by value under its own keys ("digest",
    # "scene_data", ...), and a hashed key is the content's; either way two sweeps on one
    # client shared keys, and the release of one sweep's payload lost the next one's tasks
    # their dependencies ("cancelled for reason: lost dependencies", seen in the bench)
    (payload,) = client.scatter([spec.payload()], broadcast=True, hash=False)
    digest = spec.digest()[:16]
    threads = sum(client.nthreads().values()) or 1
    # a batch's ids as an array, not a list: Client.submit walks every list and tuple of
    # its arguments for futures, a Python call per element (~0.1 s of the submitting
    # process for a 300 x 300 map's ids, beside the two workers on two cores)
    futs = [
        client.submit(
            batches_text,
            payload,
            [(k, np.asarray(ids, dtype=np.int64), spec.points[ids]) for k, ids in group],
            key=f"soft-gripper-sweep-{digest}-{group[0][0]}-{group[-1][0]}",
            retries=MAX_TRIES,
        )
        for group in task_groups(batches, threads)
    ]
    try:
        # with_results: the results come with the completions (gathered in the background),
        # not by a round trip per task afterwards (f.result(): ~12 ms each, one after the
        # other, the last of them after the workers are done)
        for f, result in as_completed(futs, with_results=True):
            for k, text in result:  # each batch written whole, as on the other routes
                sink(k, text)
            f.release()
    finally:
        for f in futs:
            f.cancel()


# ------------------------------------------------------------------ run
def run(
    spec: Spec,
    out,
    *,
    workers: Optional[int] = None,
    scheduler: Optional[str] = None,
    resume: bool = False,
    progress: Optional[Callable] = None,
    client=None,
) -> dict:
    """Run every point of ``spec`` not yet in ``out/results.csv``.

    Parameters
    ----------
    spec : Spec
    out : path
        Output directory (``results.csv``, ``sweep.json``).
    workers : int, optional
        1: serial in this process; N > 1: N local processes (default: the core count);
        with ``scheduler="local"`` the LocalCluster's worker count.
    scheduler : str, optional
        ``"local"`` or a Dask scheduler address.
    resume : bool
        Finish the sweep already in ``out``.
    progress : Progress-like, optional
        ``add(n)`` after each batch (default: a :class:`Progress` on stderr).
    client : distributed.Client, optional
        Use this Dask client (tests share one cluster across sweeps).

    Returns
    -------
    dict
        ``points``, ``computed`` (this run), ``wall_s``, ``backend``, ``table``.
    """
    out = Path(out)
    cols, table, done, blocks = _prepare(spec, out, resume)
    batches = _batches(spec, done)
    n_left = sum(len(ids) for _, ids in batches)
    prog = progress if progress is not None else Progress(spec.n_points, spec.n_points - n_left)
    fh = open(table, "ab")

    def sink(k, text):
        n, body = text  # (rows, their CSV lines as bytes): formatted by the worker
        blocks[k] = (fh.tell(), len(body))  # where batch k's lines are, for the sort
        fh.write(body)  # one write per batch, then flushed
        fh.flush()
        prog.add(n)

    t0 = time.perf_counter()
    cluster = None
    try:
        if scheduler is not None or client is not None:
            backend = f"dask ({scheduler or 'client'})"
            if client is None:
                client, cluster = dask_client(scheduler, workers)
                own = True
            else:
                own = False
            try:
                _dask(spec, batches, sink, client)
            finally:
                if own:
                    client.close()
                    if cluster is not None:
                        cluster.close()
        else:
            workers = workers or os.cpu_count() or 1
            if workers <= 1 or len(batches) <= 1:
                backend = "serial"
                _serial(spec, batches, sink)
            else:
                backend = f"{workers} local processes"
                _processes(spec, batches, sink, workers)
    finally:
        fh.close()
    wall = time.perf_counter() - t0
    if hasattr(prog, "add"):
        prog.add(0, force=True)
    _sort_table(table, blocks)
    return {
        "points": spec.n_points,
        "computed": n_left,
        "wall_s": wall,
        "backend": backend,
        "table": str(table),
    }


def _sort_table(table: Path, blocks: dict) -> None:
    """Rewrite the complete table sorted by point (atomically).

    ``blocks`` maps each batch to ``(offset, length)``, where its lines lie in the file:
    a batch's lines are in point order and batch ``k`` holds the points before batch
    ``k + 1``'s, so the sorted table is the header and the blocks in batch order, copied,
    never parsed (the process that writes the table has only this left to do once the
    workers are done: 0.2 s for a 300 x 300 map when each line was parsed and sorted).
    """
    if not blocks:
        return
    order = sorted(blocks)
    with open(table, "rb") as src:
        first = min(at for at, _ in blocks.values())
        head = src.read(first)
        if all(blocks[a][0] + blocks[a][1] == blocks[b][0] for a, b in zip(order, order[1:])):
            return  # written in order (serially): already sorted
        tmp = table.with_suffix(".tmp")
        with open(tmp, "wb") as dst:
            dst.write(head)
            for k in order:
                at, n = blocks[k]
                src.seek(at)
                dst.write(src.read(n))
    os.replace(tmp, table)
