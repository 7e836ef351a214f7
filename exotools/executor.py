"""Where independent cases run: a local process pool (default) or a Dask distributed cluster.

Cases are pure functions of picklable arguments that write their own files; results come back
as they finish, in any order. A failed case comes back as a record, never as an exception that
would sink the others.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from urllib.parse import urlsplit

from exotools.errors import ExotoolsError

#: the most local worker processes one command starts (each holds a simulation: ~440 MB)
MAX_LOCAL_WORKERS = 64
# The Dask comm schemes a client in another process can reach ("inproc" is in-process only).
_DASK_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")


def check_scheduler_address(address: str) -> None:
    """Raise ExotoolsError unless `address` is a Dask scheduler address, [SCHEME://]HOST:PORT
    (SCHEME tcp when left out, as Dask has it); checked before anything runs, so that a typo
    is one line rather than a Dask traceback after the work has been set up."""
    scheme, sep, _ = address.partition("://")
    try:
        url = urlsplit(address if sep else f"tcp://{address}")
        # .port raises ValueError unless the port is a number in 0-65535
        valid = bool(url.hostname and url.port) and not (url.path or url.query or url.fragment)
        valid = valid and url.username is None and (not sep or scheme in _DASK_SCHEMES)
    except ValueError:  # also a malformed IPv6 host, e.g. "tcp://[::1"
        valid = False
    if not valid:
        raise ExotoolsError(
            f"--scheduler {address!r} is not a Dask scheduler address: expected "
            f"[SCHEME://]HOST:PORT with SCHEME one of {', '.join(_DASK_SCHEMES)}, "
            "e.g. tcp://10.0.0.5:8786"
        )


@dataclass(frozen=True)
class ExecutorChoice:
    """How to run cases: `jobs` local processes, or a Dask scheduler address, or a loopback
    Dask LocalCluster of `dask_local` workers. A scheduler address is checked on creation."""

    jobs: int = 1
    scheduler: str | None = None
    dask_local: int | None = None

    def __post_init__(self) -> None:
        """Refuse a malformed scheduler address (see :func:`check_scheduler_address`)."""
        if self.scheduler is not None:
            check_scheduler_address(self.scheduler)


def die_with_parent() -> None:
    """A worker's initializer: on Linux the kernel sends it SIGKILL when the process that
    started it dies (a `kill -9` of a study left its workers running, ~440 MB each)."""
    import ctypes
    import os
    import signal
    import sys

    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
        if os.getppid() == 1:  # the parent died before the call: nobody to work for
            os._exit(1)


def run_all(
    choice: ExecutorChoice,
    fn: Callable,
    calls: Iterable[tuple],
    on_lost: Callable[[tuple], object] | None = None,
    on_message: Callable[[object], None] | None = None,
) -> Iterator:
    """Yield fn(*args) for every args in `calls`, as they complete.

    A worker process that dies (killed, out of memory, crashed) takes no other call with it:
    the calls it may have held run again, each alone, and a call whose lone worker dies too
    yields `on_lost(*args)` (or, without `on_lost`, raises ExotoolsError).

    With `on_message`, each call is fn(*args, emit): `emit(message)` hands a picklable
    message to `on_message` in this process while the call runs (a long call's partial
    results, saved as they come). Locally they arrive as they are sent, and always before
    the call's own result; on Dask they arrive together with it."""
    calls = list(calls)
    if choice.scheduler or choice.dask_local:
        yield from _run_dask(choice, fn, calls, on_lost, on_message)
    elif choice.jobs <= 1:
        for args in calls:
            yield fn(*args, on_message) if on_message is not None else fn(*args)
    elif on_message is None:
        yield from _run_pool(choice.jobs, fn, calls, on_lost, None)
    else:
        from multiprocessing.managers import SyncManager

        manager = SyncManager(ctx=mp.get_context("spawn"))
        manager.start(die_with_parent)  # the queue's server process, gone with this one
        try:
            yield from _run_pool(choice.jobs, fn, calls, on_lost, (manager.Queue(), on_message))
        finally:
            manager.shutdown()


def _lost(on_lost, args: tuple, why: str):
    if on_lost is None:
        raise ExotoolsError(f"a worker process died running a case ({why})")
    return on_lost(*args)


class _QueueEmit:
    """A worker's `emit`: puts each message on a manager queue that the parent drains."""

    def __init__(self, queue) -> None:
        self._queue = queue

    def __call__(self, message: object) -> None:
        """Send one message to the parent."""
        self._queue.put(message)


def _run_pool(jobs: int, fn: Callable, calls: list[tuple], on_lost, channel) -> Iterator:
    """`run_all` on local processes. After a pool breaks, the first `jobs` + 1 unfinished
    calls (the ones its workers and call queue held) run one pool each; the rest go on in a
    fresh pool of `jobs`. `channel` is None or (a manager queue, on_message)."""
    import queue as queue_module
    from concurrent.futures.process import BrokenProcessPool

    extra = () if channel is None else (_QueueEmit(channel[0]),)

    def drain() -> None:
        while channel is not None:
            try:
                message = channel[0].get_nowait()
            except queue_module.Empty:
                return
            channel[1](message)

    pending, suspects = list(calls), []
    while pending or suspects:
        alone = bool(suspects)
        batch = [suspects.pop(0)] if alone else pending
        with ProcessPoolExecutor(
            max_workers=1 if alone else jobs,
            mp_context=mp.get_context("spawn"),
            initializer=die_with_parent,
        ) as pool:
            futures = {pool.submit(fn, *args, *extra): k for k, args in enumerate(batch)}
            remaining, done, broken = set(futures), set(), False
            while remaining:
                # a call's messages are on the queue before its future completes
                finished, remaining = wait(remaining, timeout=0.5, return_when=FIRST_COMPLETED)
                drain()
                for future in finished:
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    done.add(futures[future])
                    yield result
        unfinished = [args for k, args in enumerate(batch) if k not in done]
        if alone:
            if broken:
                yield _lost(on_lost, batch[0], "it died again running alone")
            continue
        pending = unfinished[jobs + 1 :]
        suspects = unfinished[: jobs + 1]


class _Collecting:
    """`fn` run with a list for its `emit`: returns (result, messages), for Dask workers that
    share no queue with the parent."""

    def __init__(self, fn: Callable) -> None:
        self._fn = fn

    def __call__(self, *args):
        """fn(*args, emit), and the messages it emitted."""
        messages: list = []
        return self._fn(*args, messages.append), messages


def _run_dask(
    choice: ExecutorChoice, fn: Callable, calls: list[tuple], on_lost=None, on_message=None
) -> Iterator:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError:
        raise ExotoolsError("Dask is not installed (pip install 'dask[distributed]')") from None
    cluster = None
    if choice.scheduler:
        try:
            client = Client(choice.scheduler, timeout=10)
        except OSError as e:
            raise ExotoolsError(
                f"cannot reach the Dask scheduler at {choice.scheduler}: {e}"
            ) from None
    else:
        import dask

        # no dashboard, and no routes on the HTTP server every Dask scheduler opens (on
        # 127.0.0.1, port 8787 or the next free one): it answers every path with 404
        with dask.config.set({"distributed.scheduler.http.routes": []}):
            cluster = LocalCluster(
                n_workers=choice.dask_local,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
        client = Client(cluster)
    try:
        from distributed import KilledWorker

        task = fn if on_message is None else _Collecting(fn)
        futures = {client.submit(task, *args, pure=False): args for args in calls}
        for future in dask_completed(list(futures)):
            try:
                result = future.result()
                if on_message is not None:
                    result, messages = result
                    for message in messages:
                        on_message(message)
            except KilledWorker as e:  # Dask already ran it again on other workers
                result = _lost(on_lost, futures[future], str(e))
            # Let the cluster forget a collected result: otherwise the loss of the worker that
            # holds it makes the scheduler run that case again.
            future.release()
            yield result
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
