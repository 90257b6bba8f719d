"""Where a study's runs execute: a local spawn process pool or a Dask cluster, both behind
concurrent.futures' Executor so that one driver loop serves them."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import threading
from concurrent.futures import Executor, ProcessPoolExecutor

from navopt.limits import shown_text
from navopt.study.definition import StudyError

SCHEDULER_TIMEOUT = 10.0  # s: how long to try to reach a Dask scheduler before giving up


def _pool_initializer() -> None:
    """Make a pool worker exit when its driver dies (even by SIGKILL): ProcessPoolExecutor
    workers otherwise wait forever on their call queue."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch():
        parent.join()  # returns when the parent's sentinel closes, i.e. the driver is gone
        os._exit(70)

    threading.Thread(target=watch, name="navopt-parent-watch", daemon=True).start()


# --------------------------------------------------------------------------------------------
# Executors


class Backend:
    """A concurrent.futures executor and how the driver loop should use it."""

    description = ""
    capacity: int | None = None  # most runs in flight at once (None: submit everything)
    lose_all_on_crash = False  # a dead worker breaks every future (ProcessPoolExecutor)

    def executor(self) -> Executor:
        raise NotImplementedError

    def restart(self) -> None:
        """Replace an executor a dead worker broke (only if `lose_all_on_crash`)."""

    def close(self) -> None:
        """Shut down, cancelling what has not started."""


class LocalPool(Backend):
    lose_all_on_crash = True

    def __init__(self, workers: int):
        self.capacity = workers
        self.description = f"local process pool ({workers} workers)"
        self._pool: ProcessPoolExecutor | None = None

    def executor(self) -> Executor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.capacity,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_pool_initializer,
            )
        return self._pool

    def restart(self) -> None:
        self.close()  # the next executor() call starts a fresh pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskCluster(Backend):
    def __init__(self, address: str, timeout: float):
        try:
            from distributed import Client
        except ImportError as exc:
            raise StudyError(
                f"cannot use the Dask scheduler {address}: dask.distributed is not installed "
                "(pip install 'navopt[dask]')"
            ) from exc
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except Exception as exc:  # OSError (timed out), ValueError (bad address), ...
            raise StudyError(  # Dask's message repeats the address, which may be any length
                f"cannot reach the Dask scheduler at {shown_text(address, 100)} within "
                f"{timeout:g} s: {type(exc).__name__}: {shown_text(str(exc), 200)}"
            ) from None
        workers = self.client.scheduler_info().get("workers", {})
        self.description = f"Dask cluster at {address} ({len(workers)} workers)"
        self._executor = self.client.get_executor(pure=False)

    def executor(self) -> Executor:
        return self._executor

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._executor.shutdown(wait=False)
        with contextlib.suppress(Exception):
            self.client.close()
