"""Where the benchmark's episodes and the data generator's shards run: in this process, on a
local process pool, or as Ray tasks on a cluster (an optional extra: ``pip install
'triangulang[ray]'``; Ray is imported only here, and only when asked for).

``map_unordered(fn, jobs, ...)`` yields ``(job, result)`` as each job finishes, whatever the
executor, so the callers write each result as it arrives (a killed run loses only unfinished
jobs) and count finished jobs for their progress bars. ``fn`` and ``init`` must be module-level
functions (importable by the workers). Each worker process runs ``init(*init_args)`` once and
keeps whatever ``fn`` caches (the bench's perception modes) for every job it runs.

Ray: a task that dies (its worker process crashed) is retried once; after that ``on_error(job,
exception)`` gives its result, so nothing is dropped. ``address`` is Ray's: None starts a local
Ray with ``workers`` CPUs; "auto" joins the cluster started by ``ray start`` on this machine;
"HOST:PORT" or "ray://HOST:PORT" another one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

LOCAL = "local"  # --ray with no address: a local Ray instance
RAY_ENV = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "OMP_NUM_THREADS": "1"}
_INITIALISED: set = set()


class ExecutorError(RuntimeError):
    """Ray is asked for but not installed, or the cluster cannot be reached."""


def ray_module():
    """The ray package, or ExecutorError with the install hint."""
    try:
        import ray
    except ImportError as e:
        raise ExecutorError(
            "--ray needs Ray, an optional extra: pip install 'triangulang[ray]' "
            "(or pip install ray)"
        ) from e
    return ray


def _init_once(init: Callable | None, init_args: tuple) -> None:
    key = (getattr(init, "__module__", None), getattr(init, "__qualname__", None), init_args)
    if init is not None and key not in _INITIALISED:
        init(*init_args)
        _INITIALISED.add(key)


def _ref(fn: Callable | None):
    """The project's functions travel by name (module, qualified name); others (a test's, a
    user's script's) by value, as Ray pickles them."""
    if fn is None or fn.__module__.split(".")[0] not in ("perception", "manipulation", "sim"):
        return fn
    return (fn.__module__, fn.__qualname__)


def _resolve(ref) -> Callable | None:
    if ref is None or callable(ref):
        return ref
    import importlib

    return getattr(importlib.import_module(ref[0]), ref[1])


def _ray_call(fn_ref, init_ref, init_args: tuple, job: Any) -> Any:
    """One job on a Ray worker process: headless rendering set before the job's module is
    imported (MuJoCo reads MUJOCO_GL on import), its one-time set-up, then the job. Functions
    travel by name, so a worker imports nothing heavy before that."""
    for k, v in RAY_ENV.items():
        os.environ.setdefault(k, v)
    _init_once(_resolve(init_ref), init_args)
    return _resolve(fn_ref)(job)


def connect_ray(address: str | None, workers: int) -> tuple[Any, float]:
    """(ray, seconds spent connecting): joins ``address`` or starts a local Ray."""
    import time

    ray = ray_module()
    t0 = time.perf_counter()
    if not ray.is_initialized():
        kw = {"include_dashboard": False, "log_to_driver": False}
        try:  # no runtime_env: it costs tens of seconds per worker; _ray_call sets the env
            if address in (None, LOCAL):
                ray.init(num_cpus=max(1, workers), **kw)
            else:
                ray.init(address=address, **kw)
        except ConnectionError as e:
            raise ExecutorError(f"cannot reach the Ray cluster at {address!r}: {e}") from e
    return ray, time.perf_counter() - t0


def map_unordered(
    fn: Callable,
    jobs: Iterable,
    workers: int = 1,
    init: Callable | None = None,
    init_args: tuple = (),
    ray_address: str | None = None,
    use_ray: bool = False,
    on_error: Callable | None = None,
) -> Iterator[tuple[Any, Any]]:
    """Run ``fn(job)`` for every job; yield (job, result) in the order they finish."""
    jobs = list(jobs)
    if use_ray:
        yield from _ray_map(fn, jobs, workers, init, init_args, ray_address, on_error)
    elif workers == 1:
        _init_once(init, init_args)
        for job in jobs:
            yield job, fn(job)
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers, init, init_args) as pool:
            results = pool.imap_unordered(_Indexed(fn), list(enumerate(jobs)), chunksize=1)
            for i, result in results:
                yield jobs[i], result


class _Indexed:
    """fn over (index, job) pairs, so unordered pool results find their job."""

    def __init__(self, fn: Callable) -> None:
        self.fn = fn

    def __call__(self, item):
        i, job = item
        return i, self.fn(job)


def _ray_map(fn, jobs, workers, init, init_args, address, on_error):
    ray, _ = connect_ray(address, workers)
    call = ray.remote(num_cpus=1, max_retries=1)(_ray_call)
    pending = {call.remote(_ref(fn), _ref(init), init_args, job): job for job in jobs}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        ref = done[0]
        job = pending.pop(ref)
        try:
            result = ray.get(ref)
        except Exception as e:  # noqa: BLE001 - a lost task is a result, never a lost job
            if on_error is None:
                raise
            result = on_error(job, e)
        yield job, result


def add_ray_argument(parser, what: str) -> None:
    """The ``--ray [ADDRESS]`` option of a command that runs ``what`` as Ray tasks."""
    parser.add_argument(
        "--ray",
        nargs="?",
        const=LOCAL,
        default=None,
        metavar="ADDRESS",
        help=f"run the {what} as Ray tasks: on the cluster at ADDRESS ('auto': the one "
        "`ray start` runs here), or on a local Ray with --workers CPUs when no address is given",
    )
