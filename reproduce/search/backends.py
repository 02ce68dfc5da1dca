"""Evaluation backends of a search: run one function on many tasks in parallel.

This module's one job is *where* fitness evaluations run; it knows nothing about
DDPG or GWO. A backend takes a picklable module-level function ``fn`` and a list of
task objects and yields ``(index, Outcome)`` pairs as the evaluations finish (in
completion order, not task order). Every backend calls the same ``fn``; only the
processes it runs in differ.

* :class:`LocalPool` -- a pool of worker processes on this machine, started with the
  ``spawn`` method (fresh interpreters, no forked TensorFlow state). Before anything
  else a worker applies ``worker_env`` to ``os.environ`` (e.g. thread limits read by
  TensorFlow when it loads), then runs ``initializer`` ("module:function") once. A
  worker whose process dies while it evaluates a task (killed, segfault,
  ``os._exit``) is replaced and the task retried up to ``retries`` times (default
  once); after that the task's outcome is a failure naming the exit code. With
  ``max_tasks_per_worker`` a worker is retired after that many tasks and a fresh one
  started when the next task needs it, so whatever ``fn`` leaves behind in a process
  (TensorFlow keeps every compiled XLA program) cannot pile up. Workers ignore Ctrl-C
  (the driver stops them) and die with the driver on Linux.
* :class:`RayPool` -- Ray core tasks (``ray.remote``). Joins a running cluster with
  ``address`` or starts a local Ray with ``num_cpus=workers``; a Ray that is already
  initialised (e.g. by a test) is used as it is and left running. ``worker_env`` is
  given to every task as its ``runtime_env`` env_vars, so Ray's worker processes
  start with it. Ray itself retries a task whose worker process died (``max_retries``
  = ``retries``), and ``max_tasks_per_worker`` becomes the remote function's
  ``max_calls`` (Ray then replaces a worker process after that many tasks).

An exception raised by ``fn`` is not a crash: it comes back as a failed Outcome with
``"ExceptionType: message"`` and is never retried (``fn`` is expected to be
deterministic).
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["Outcome", "LocalPool", "RayPool", "make_backend", "BACKENDS", "ray_working_dir_excludes"]

BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class Outcome:
    """What came back for one task: ``value`` when ``ok``, else ``error`` (one line)."""

    ok: bool
    value: Any = None
    error: str = ""
    attempts: int = 1


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _resolve(ref: str) -> Callable:
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(module), name)


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGTERM this process when the driver dies (a no-op elsewhere)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the driver died before prctl took effect
        os._exit(0)


def _local_worker(conn, parent_pid: int, worker_env: dict, initializer: str | None) -> None:
    """Body of one LocalPool worker: set the environment, initialise, then serve tasks."""
    os.environ.update(worker_env)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    if initializer:
        _resolve(initializer)()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        fn, task = msg
        try:
            reply = (True, fn(task))
        except Exception as exc:  # reported to the driver as a failed outcome
            reply = (False, _one_line(f"{type(exc).__name__}: {exc}"))
        try:
            conn.send(reply)
        except (BrokenPipeError, OSError):
            return


class _Worker:
    def __init__(self, ctx, worker_env: dict, initializer: str | None) -> None:
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_local_worker, daemon=True,
                                args=(child, os.getpid(), dict(worker_env), initializer))
        self.proc.start()
        child.close()
        self.task: int | None = None
        self.served = 0  # tasks answered by this process

    def retire(self) -> None:
        """Ask the idle worker to exit, without waiting for it (see :meth:`stop`)."""
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass

    def stop(self, timeout: float = 5.0) -> None:
        try:
            if self.proc.is_alive() and self.task is None:
                self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(timeout if self.task is None else 0)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class LocalPool:
    """``workers`` spawned processes on this machine; see the module docstring."""

    name = "local"

    def __init__(self, workers: int, worker_env: dict | None = None,
                 initializer: str | None = None, retries: int = 1,
                 max_tasks_per_worker: int | None = None) -> None:
        import multiprocessing

        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if max_tasks_per_worker is not None and max_tasks_per_worker < 1:
            raise ValueError(f"max_tasks_per_worker must be >= 1, got {max_tasks_per_worker}")
        self.workers = int(workers)
        self.retries = int(retries)
        self.max_tasks = None if max_tasks_per_worker is None else int(max_tasks_per_worker)
        self.workers_started = 0
        self._env = dict(worker_env or {})
        self._init = initializer
        self._ctx = multiprocessing.get_context("spawn")
        self._pool: list[_Worker | None] = []  # None: a slot whose worker retired or died
        self._retired: list[_Worker] = []  # retired workers that may not have exited yet

    @property
    def concurrency(self) -> int:
        return self.workers

    def describe(self) -> dict:
        return {"backend": self.name, "workers": self.workers, "start_method": "spawn",
                "worker_env": self._env, "retries": self.retries,
                "max_tasks_per_worker": self.max_tasks}

    def _spawn(self) -> _Worker:
        self.workers_started += 1
        return _Worker(self._ctx, self._env, self._init)

    def _reap(self) -> None:
        """Forget the retired workers that have exited."""
        for w in [w for w in self._retired if not w.proc.is_alive()]:
            w.proc.join()
            w.conn.close()
            self._retired.remove(w)

    def _busy(self) -> list[_Worker]:
        return [w for w in self._pool if w is not None and w.task is not None]

    def map_unordered(self, fn: Callable, tasks: Sequence[Any]) -> Iterator[tuple[int, Outcome]]:
        """Evaluate ``fn(task)`` for every task; yield (index, Outcome) as each finishes."""
        from multiprocessing.connection import wait

        pending = deque(range(len(tasks)))
        attempts = [0] * len(tasks)
        while len(self._pool) < min(self.workers, len(tasks)):
            self._pool.append(self._spawn())
        while pending or self._busy():
            for k, w in enumerate(self._pool):
                if pending and (w is None or w.task is None):
                    if w is None:  # retired or dead: start its successor now it has work
                        w = self._pool[k] = self._spawn()
                    i = pending.popleft()
                    attempts[i] += 1
                    w.task = i
                    try:
                        w.conn.send((fn, tasks[i]))
                    except (BrokenPipeError, OSError):
                        pass  # the worker is dead; its sentinel reports it below
            self._reap()
            busy = self._busy()
            ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy]))
            for k, w in enumerate(self._pool):
                if w is None or w.task is None or (w.conn not in ready
                                                   and w.proc.sentinel not in ready):
                    continue
                i = w.task
                reply = None
                if w.conn in ready:
                    try:
                        reply = w.conn.recv()
                    except (EOFError, OSError):
                        reply = None
                if reply is not None:
                    w.task = None
                    w.served += 1
                    if self.max_tasks is not None and w.served >= self.max_tasks:
                        w.retire()  # it exits on its own; its successor starts when needed
                        self._retired.append(w)
                        self._pool[k] = None
                    ok, value = reply
                    yield i, (Outcome(True, value=value, attempts=attempts[i]) if ok else
                              Outcome(False, error=value, attempts=attempts[i]))
                    continue
                # the worker process died while evaluating task i
                w.proc.join(5)
                code = w.proc.exitcode
                w.task = None
                w.stop()
                self._pool[k] = None
                if attempts[i] <= self.retries:
                    pending.appendleft(i)
                else:
                    yield i, Outcome(False, attempts=attempts[i], error=(
                        f"worker process died (exit code {code}) on each of "
                        f"{attempts[i]} attempts"))

    def close(self) -> None:
        for w in self._pool + self._retired:
            if w is not None:
                w.stop()
        self._pool, self._retired = [], []


def ray_working_dir_excludes(root: Path, extra: Sequence[Path] = ()) -> list[str]:
    """What a Ray ``working_dir`` upload of ``root`` leaves out (environments, outputs)."""
    out = [".venv", ".git", "runs", "results", "figures", "scratch", "__pycache__",
           "*.pyc", "*.h5", ".pytest_cache"]
    for p in extra:
        try:
            rel = Path(p).resolve().relative_to(Path(root).resolve())
        except ValueError:
            continue
        if str(rel) not in (".", ""):
            out.append(str(rel))
    return out


_RAY_INITIALISED: set = set()


def _ray_call(fn: Callable, task: Any, initializer: str | None):
    """Body of one Ray task: initialise the worker process once, then evaluate."""
    key = (os.getpid(), initializer)
    if initializer and key not in _RAY_INITIALISED:
        _resolve(initializer)()
        _RAY_INITIALISED.add(key)
    try:
        return True, fn(task)
    except Exception as exc:  # a failed evaluation, not a crash: never retried
        return False, _one_line(f"{type(exc).__name__}: {exc}")


class RayPool:
    """Ray core tasks; see the module docstring.

    ``working_dir``: a project directory to ship to the cluster's workers (used when
    joining a cluster with ``address``); without it the workers import the project
    through ``PYTHONPATH`` in ``worker_env`` (a local Ray on this machine).
    """

    name = "ray"

    def __init__(self, workers: int | None, address: str | None = None,
                 worker_env: dict | None = None, initializer: str | None = None,
                 retries: int = 1, working_dir: Path | None = None,
                 excludes: Sequence[str] = (), max_tasks_per_worker: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ValueError("--backend ray needs the ray package (pip install -r "
                             "requirements.txt)") from None
        import logging

        if max_tasks_per_worker is not None and max_tasks_per_worker < 1:
            raise ValueError(f"max_tasks_per_worker must be >= 1, got {max_tasks_per_worker}")
        self._ray = ray
        self.retries = int(retries)
        self.max_tasks = None if max_tasks_per_worker is None else int(max_tasks_per_worker)
        self._init = initializer
        self._env = {k: str(v) for k, v in (worker_env or {}).items()}
        self._owns = False
        self.address = address
        job_env: dict = {}
        if working_dir is not None:
            job_env = {"working_dir": str(working_dir), "excludes": list(excludes)}
        if not ray.is_initialized():
            kwargs = dict(include_dashboard=False, log_to_driver=False,
                          logging_level=logging.WARNING)
            if job_env:
                kwargs["runtime_env"] = job_env
            try:
                if address:
                    ray.init(address=address, **kwargs)
                else:
                    ray.init(address="local", num_cpus=int(workers or os.cpu_count() or 1), **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = f"the Ray cluster at {address}" if address else "a local Ray"
                raise ValueError(_one_line(f"cannot start {where}: {exc}")) from None
            self._owns = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = int(workers) if workers else cpus
        self.cluster_cpus = cpus
        # max_calls is only accepted by ray.remote itself, not by .options()
        recycle = {} if self.max_tasks is None else {"max_calls": self.max_tasks}
        self._remote = ray.remote(num_cpus=1, max_retries=self.retries, retry_exceptions=False,
                                  runtime_env={"env_vars": self._env}, **recycle)(_ray_call)

    @property
    def concurrency(self) -> int:
        return max(1, min(self.workers, self.cluster_cpus))

    def describe(self) -> dict:
        return {"backend": self.name, "workers": self.workers, "address": self.address,
                "cluster_cpus": self.cluster_cpus, "worker_env": self._env,
                "retries": self.retries, "max_tasks_per_worker": self.max_tasks}

    def map_unordered(self, fn: Callable, tasks: Sequence[Any]) -> Iterator[tuple[int, Outcome]]:
        """Evaluate ``fn(task)`` as Ray tasks, at most ``workers`` in flight at once."""
        ray = self._ray
        todo = deque(range(len(tasks)))
        flight: dict = {}
        while todo or flight:
            while todo and len(flight) < self.workers:
                i = todo.popleft()
                flight[self._remote.remote(fn, tasks[i], self._init)] = i
            done, _ = ray.wait(list(flight), num_returns=1)
            for ref in done:
                i = flight.pop(ref)
                try:
                    ok, value = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    first = _one_line(str(exc).strip().splitlines()[0] if str(exc).strip()
                                      else type(exc).__name__)
                    yield i, Outcome(False, attempts=self.retries + 1,
                                     error=f"ray task failed after {self.retries + 1} "
                                           f"attempts: {type(exc).__name__}: {first}"[:500])
                    continue
                yield i, (Outcome(True, value=value) if ok else Outcome(False, error=value))

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False


def make_backend(name: str, workers: int | None, address: str | None = None,
                 worker_env: dict | None = None, initializer: str | None = None,
                 working_dir: Path | None = None, excludes: Sequence[str] = (),
                 max_tasks_per_worker: int | None = None):
    """A LocalPool or RayPool by name (``BACKENDS``); ValueError with one line if unusable."""
    if name == "local":
        if address:
            raise ValueError("--address joins a Ray cluster: it needs --backend ray")
        return LocalPool(workers or os.cpu_count() or 1, worker_env, initializer,
                         max_tasks_per_worker=max_tasks_per_worker)
    if name == "ray":
        return RayPool(workers, address, worker_env, initializer,
                       working_dir=working_dir if address else None, excludes=excludes,
                       max_tasks_per_worker=max_tasks_per_worker)
    raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")

