"""Executors for the independent units of a sweep: ``serial``, ``process`` and ``ray``.

:func:`run_units` calls ``fn(*shared, *args)`` for every unit ``{key: args}`` and returns
``{key: result}``. ``shared`` holds the large read-only inputs (the task's windows, labels and
folds), sent once: passed as they are in ``serial``, to each worker's initializer in ``process``
(``jobs`` spawned processes), put in Ray's object store once (``ray.put``) in ``ray``, whose
plain ``ray.remote`` tasks each get the object references. ``fn`` must be a module-level function
(pickled by reference) whose result depends only on its arguments, so every executor gives the
same results.

One progress bar over the units as they finish. A unit that raises is run once more; a unit that
fails twice is recorded and the other units run on; at the end :class:`UnitsFailed` names every
failed unit by key in one line (no partial results are returned).

Ray: ``address=None`` starts a local cluster of ``jobs`` CPUs and shuts it down in a ``finally``;
``address="auto"`` (or ``"ray://host:port"``, ``"host:port"``) joins a running one, whose
workers need the same ``eirl`` installed. When Ray is already initialised in this process that
session is used and left running. Each task asks for ``threads`` CPUs.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Hashable, Sequence
from typing import Any

from .. import EirlError

#: The executors of ``eirl train-decoder --executor``.
EXECUTORS = ("serial", "process", "ray")
#: Runs of a unit before it is reported as failed (the first and one retry).
ATTEMPTS = 2


class UnitsFailed(EirlError):
    """Units of a sweep failed twice; ``failures`` is ``{key: one-line error}``."""

    def __init__(self, failures: dict[Hashable, str], total: int) -> None:
        self.failures = failures
        listed = "; ".join(f"{key}: {msg}" for key, msg in failures.items())
        super().__init__(f"{len(failures)} of {total} sweep units failed twice (no output written): {listed}")


def check_ray() -> None:
    """Raises ``ImportError`` naming the ``ray`` extra when Ray is not installed."""
    if importlib.util.find_spec("ray") is None:
        raise ImportError("--executor ray needs the `ray` extra (ray missing): pip install 'eirl[ray]'")


#: Seconds to wait for a typed Ray address to accept a connection.
CONNECT_TIMEOUT_S = 10.0


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raises ``ConnectionError`` in one line unless ``HOST:PORT`` (or ``ray://HOST:PORT``)
    accepts a TCP connection within ``timeout`` seconds; ``auto`` is left to Ray."""
    import socket

    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--ray-address {address!r}: write HOST:PORT, ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as e:
        raise ConnectionError(
            f"--ray-address {address}: nothing answers there within {timeout:g} s ({e.strerror or e}); "
            "start the cluster (ray start --head) or check the address"
        ) from None


def _one_line(e: BaseException) -> str:
    cause = getattr(e, "cause", None)  # Ray's RayTaskError wraps the unit's own exception
    if isinstance(cause, BaseException):
        e = cause
    text = " ".join(str(e).split())
    if len(text) > 300:
        text = text[:297] + "..."
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def run_units(
    fn: Callable[..., Any],
    shared: Sequence[Any],
    units: dict[Hashable, tuple[Any, ...]],
    executor: str = "serial",
    jobs: int = 1,
    threads: int = 1,
    address: str | None = None,
    progress: bool = True,
    desc: str = "units",
) -> dict[Hashable, Any]:
    """``{key: fn(*shared, *args)}`` for ``units = {key: args}`` on ``executor`` (module doc)."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor {executor!r} is not one of {EXECUTORS}")
    if jobs < 1 or threads < 1:
        raise ValueError(f"jobs {jobs} and threads {threads} must be >= 1")
    if address is not None and executor != "ray":
        raise ValueError(f"a Ray address ({address!r}) needs the ray executor, not {executor!r}")
    if not units:
        return {}
    if executor == "serial":
        return _serial(fn, shared, units, progress, desc)
    if executor == "process":
        return _process(fn, shared, units, jobs, threads, progress, desc)
    return _ray(fn, shared, units, jobs, threads, address, progress, desc)


def _gather(
    units: dict[Hashable, tuple[Any, ...]],
    submit: Callable[[Hashable], Any],
    wait: Callable[[list[Any]], list[Any]],
    get: Callable[[Any], Any],
    progress: bool,
    desc: str,
) -> dict[Hashable, Any]:
    """The retry loop every executor shares: ``submit(key)`` gives a handle, ``wait(handles)``
    some finished ones, ``get(handle)`` the result or raises the unit's error."""
    from tqdm import tqdm

    attempts = dict.fromkeys(units, 1)
    results: dict[Hashable, Any] = {}
    failures: dict[Hashable, str] = {}
    running = {submit(key): key for key in units}
    with tqdm(total=len(units), desc=desc, disable=not progress) as bar:
        while running:
            for handle in wait(list(running)):
                key = running.pop(handle)
                try:
                    results[key] = get(handle)
                except Exception as e:
                    if attempts[key] < ATTEMPTS:
                        attempts[key] += 1
                        running[submit(key)] = key
                        continue
                    failures[key] = _one_line(e)
                bar.update()
    if failures:
        raise UnitsFailed({k: failures[k] for k in units if k in failures}, len(units))
    return {key: results[key] for key in units}


def _serial(
    fn: Callable[..., Any], shared: Sequence[Any], units: dict[Hashable, tuple[Any, ...]], progress: bool, desc: str
) -> dict[Hashable, Any]:
    class Job:  # one attempt, run when its result is asked for (so the bar moves per unit)
        def __init__(self, key: Hashable) -> None:
            self.key = key

    return _gather(
        units,
        Job,
        lambda handles: handles[:1],
        lambda job: fn(*shared, *units[job.key]),
        progress,
        desc,
    )


_WORKER: dict[str, Any] = {}


def _worker_init(shared: Sequence[Any], threads: int) -> None:
    import torch

    torch.set_num_threads(threads)
    _WORKER["shared"] = tuple(shared)


def _worker_call(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    return fn(*_WORKER["shared"], *args)


def _process(
    fn: Callable[..., Any],
    shared: Sequence[Any],
    units: dict[Hashable, tuple[Any, ...]],
    jobs: int,
    threads: int,
    progress: bool,
    desc: str,
) -> dict[Hashable, Any]:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_worker_init, initargs=(shared, threads))

    def submit(key: Hashable) -> Future[Any]:
        try:
            return pool.submit(_worker_call, fn, units[key])
        except BrokenProcessPool as e:  # a worker died (killed, out of memory): the unit fails
            fut: Future[Any] = Future()
            fut.set_exception(e)
            return fut

    def wait_some(futures: list[Future[Any]]) -> list[Future[Any]]:
        return list(wait(futures, return_when=FIRST_COMPLETED).done)

    try:
        return _gather(units, submit, wait_some, lambda fut: fut.result(), progress, desc)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _ray_call(fn: Callable[..., Any], threads: int, args: tuple[Any, ...], *shared: Any) -> Any:
    """The Ray task: ``shared`` arrives from the object store (numpy arrays read-only, zero-copy)."""
    import numpy as np

    try:
        import torch

        torch.set_num_threads(threads)
    except ImportError:  # units that do not train (the trade-off benchmark's) need no torch
        pass
    # torch.from_numpy warns on (and must not write to) the store's read-only buffers: copy those.
    shared = tuple(np.array(s) if isinstance(s, np.ndarray) and not s.flags.writeable else s for s in shared)
    return fn(*shared, *args)


def _ray(
    fn: Callable[..., Any],
    shared: Sequence[Any],
    units: dict[Hashable, tuple[Any, ...]],
    jobs: int,
    threads: int,
    address: str | None,
    progress: bool,
    desc: str,
) -> dict[Hashable, Any]:
    check_ray()
    import logging

    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=jobs, include_dashboard=False, logging_level=logging.WARNING)
        else:
            check_reachable(address)
            ray.init(address=address, logging_level=logging.WARNING)
        started = True
    try:
        task = ray.remote(num_cpus=threads, max_retries=0)(_ray_call)
        refs = [ray.put(s) for s in shared]  # once: every task reads the same stored objects

        def submit(key: Hashable) -> Any:
            return task.remote(fn, threads, units[key], *refs)

        def wait_some(pending: list[Any]) -> list[Any]:
            done, _ = ray.wait(pending, num_returns=1)
            return list(done)

        return _gather(units, submit, wait_some, ray.get, progress, desc)
    finally:
        if started:
            ray.shutdown()
