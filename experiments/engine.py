"""Running many traces on Dask distributed: an embedded ``LocalCluster`` (one
single-threaded worker process per core, bound to 127.0.0.1), or an existing cluster at
``--scheduler tcp://HOST:PORT`` (``dask scheduler`` / ``dask worker``, redres installed
on the workers).

Each job is one run of the ``redres trace`` job in a worker process, into a temporary
directory of the worker; the worker returns the run's files (bytes), and the client
writes them into the job's output directory as soon as the job finishes (temporary
name, then rename) -- so the workers need no filesystem shared with the client. A
worker that dies mid-run (killed, out of memory) has its job retried on another worker
by Dask; a job that raises is reported failed with its error, the others go on; a stop
signal (Ctrl-C; SIGTERM, SIGHUP from the command line) cancels what has not finished,
stops the embedded cluster's workers and keeps what has finished. A job's files are
written in a temporary folder (``.OUT.redres-tmp-XXXXXXXX`` beside its ``out``) and
renamed into place, its result file last, so that a job killed at any instant leaves
its ``out`` without a result file (``--resume`` runs it again) and its temporary folder
to the next run, which removes it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from redres.diagrams.config import Config
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.summary import RunSummary
from redres.experiments.errors import EngineError
from redres.experiments.outputs import OutputError, atomic_write
from redres.experiments.progress import JobProgress, write
from redres.models.files import TEMPORARY_MARK, remove_temporaries

__all__ = [
    "ClimbJob",
    "Engine",
    "EngineError",
    "JobOutcome",
    "TraceJob",
    "report_failure",
]

#: How many times Dask reruns a job whose worker died before it reports it failed.
ALLOWED_FAILURES = 3
#: After Ctrl-C, how long [s] a local worker is given to stop before it is killed
#: (``Engine._stop_local_workers``).
STOP_TIMEOUT = 0.1
#: [s] How often the wait for the jobs looks whether a stop signal came.
POLL_INTERVAL = 0.02


@dataclass
class TraceJob:
    """One trace: ``config`` run into ``out`` (recorded when ``record``; with
    ``summary_only`` only summary.json is kept)."""

    label: str
    config: Config
    out: Path
    record: bool = False
    summary_only: bool = False

    #: The file whose content is the job's result (RunSummary).
    result_file = "summary.json"

    def run(self, tmp: Path) -> None:
        from redres.diagrams.scenario import resolve_scenario
        from redres.experiments.trace_job import run_trace

        scenario = resolve_scenario(self.config, self.label)
        run_trace(
            scenario, tmp, record=self.record, summary_only=self.summary_only, final_out=self.out
        )

    def keep(self, name: str) -> bool:
        return not self.summary_only or name == self.result_file

    @staticmethod
    def result(data: bytes) -> RunSummary:
        return RunSummary.from_json(json.loads(data))


@dataclass
class ClimbJob:
    """One static climb (``redres optimize``) of ``measure`` from ``config``'s start."""

    label: str
    config: Config
    out: Path
    measure: str
    gradient: str = "analytic"
    step: float = 0.01
    max_iterations: int = 50000
    numeric_method: str = "climb"  # the reading of gradient "numeric" (optimize)
    # False: optimize.json alone, its pictures block listing posture.png as missing
    # (``redres plots`` draws it), as a traced run from a random start keeps its summary.
    pictures: bool = True

    result_file = "optimize.json"

    def run(self, tmp: Path) -> None:
        from redres.experiments.optimize import run_optimize

        run_optimize(
            self.config,
            self.measure,
            self.gradient,
            self.step,
            tmp,
            self.numeric_method,
            pictures=self.pictures,
            max_iterations=self.max_iterations,
        )

    def keep(self, name: str) -> bool:
        return True

    @staticmethod
    def result(data: bytes) -> dict:
        return json.loads(data)


@dataclass
class JobOutcome:
    """What became of a job: ``summary`` (its result: a RunSummary, or the climb's
    optimize.json) when it ran, ``error`` when it failed."""

    job: TraceJob | ClimbJob
    summary: object | None = None
    error: str | None = None

    @property
    def done(self) -> bool:
        return self.summary is not None


def run_job(job, shared_filesystem: bool = False) -> dict[str, bytes]:
    """In a worker: ``job`` in a temporary directory; returns the files it keeps.

    With ``shared_filesystem`` (a local cluster: the workers see the client's folders),
    the temporary directory sits beside ``job.out``, the files are renamed into place
    here, and only the result file's bytes travel back."""
    parent = None
    if shared_filesystem:
        job.out.parent.mkdir(parents=True, exist_ok=True)
        parent = job.out.parent
    prefix = f".{job.out.name}{TEMPORARY_MARK}"
    with tempfile.TemporaryDirectory(prefix=prefix, dir=parent) as tmp:
        job.run(Path(tmp))
        files = [
            path
            for path in sorted(Path(tmp).iterdir())
            if path.is_file() and not path.name.startswith(".") and job.keep(path.name)
        ]
        if not shared_filesystem:
            return {path.name: path.read_bytes() for path in files}
        job.out.mkdir(parents=True, exist_ok=True)
        result = None
        for path in sorted(files, key=lambda p: p.name == job.result_file):
            if path.name == job.result_file:
                result = path.read_bytes()
            os.replace(path, job.out / path.name)  # the result file last
        return {job.result_file: result}


def write_job_files(out: Path, files: dict[str, bytes], last: str) -> None:
    """The files of a finished job into ``out``, each atomically, ``last`` (its result,
    whose presence says the others are complete) last."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{out}: cannot create: {os.strerror(e.errno or 0).lower()}") from None
    for name in sorted(files, key=lambda n: n == last):
        data = files[name]
        atomic_write(out / name, lambda tmp, data=data: tmp.write_bytes(data))


@dataclass
class Engine:
    """A Dask client: ``Engine(workers=N)`` starts an embedded LocalCluster on
    127.0.0.1 (no dashboard unless ``dashboard``), ``Engine(scheduler=ADDRESS)`` joins
    an existing cluster. Use it as a context manager."""

    workers: int | None = None
    scheduler: str | None = None
    dashboard: bool = False
    _client: object = field(default=None, repr=False)
    _cluster: object = field(default=None, repr=False)
    _interrupted: bool = field(default=False, repr=False)

    def __enter__(self) -> Engine:
        return self

    def _start(self) -> None:
        """Starts (or joins) the cluster: at the first run, so that bad input found
        before it (an output path, a configuration) costs no cluster."""
        if self._client is not None:
            return
        from distributed import Client, LocalCluster

        _quiet_dask()
        if self.scheduler is not None:
            try:
                self._client = Client(self.scheduler, timeout="5s")
            except (OSError, TimeoutError) as e:
                raise EngineError(f"--scheduler {self.scheduler}: cannot connect: {e}") from None
            return
        n = self.workers or max(1, os.cpu_count() or 1)
        self._cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0" if self.dashboard else None,
            worker_dashboard_address=None,
        )
        self._client = Client(self._cluster)
        if self.dashboard:
            print(f"Dask dashboard: {self._client.dashboard_link}", file=sys.stderr)

    def connect(self) -> Engine:
        """Starts or joins the cluster now (e.g. to check a --scheduler address early)."""
        self._start()
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if self._interrupted or (exc_type is not None and issubclass(exc_type, KeyboardInterrupt)):
            self._stop_local_workers()
        for closable in (self._client, self._cluster):
            if closable is not None:
                try:
                    closable.close()
                except Exception:  # closing after Ctrl-C may race with the workers
                    pass

    def _stop_local_workers(self) -> None:
        """After Ctrl-C: the embedded cluster's worker processes stopped now, not after
        a grace period: their jobs are cancelled and what they would finish is not kept
        anyway. Each nanny is closed with a short timeout (``Nanny.close``: it asks its
        worker to stop, kills it when that does not happen within 0.8 of the timeout, and
        does not restart it); a closing cluster would give each busy worker a grace
        period of seconds."""
        cluster = self._cluster
        if cluster is None:
            return
        nannies = list(getattr(cluster, "workers", {}).values())

        async def close_now() -> None:
            await asyncio.gather(
                *(n.close(timeout=STOP_TIMEOUT, reason="ctrl-c") for n in nannies),
                return_exceptions=True,
            )

        try:
            cluster.sync(close_now)
        except Exception:  # a worker already gone: the cluster's close finishes the job
            pass

    @property
    def description(self) -> dict:
        """``{"scheduler": ADDRESS or "local", "workers": N}``."""
        self._start()
        info = self._client.scheduler_info()
        return {
            "scheduler": self.scheduler or "local",
            "workers": len(info.get("workers", {})),
        }

    def run(
        self,
        jobs: Sequence[TraceJob | ClimbJob],
        on_done: Callable[[JobOutcome], None] | None = None,
        progress: JobProgress | None = None,
    ) -> tuple[list[JobOutcome], bool]:
        """Runs ``jobs``; writes each finished job's files into its ``out`` at once and
        calls ``on_done``, and shows ``progress`` (ended when the jobs are). Returns the
        outcomes (in the jobs' order) and whether all of them finished (False after a
        stop signal: the unfinished ones have neither summary nor error).

        From the cluster's start to the return, a stop signal is a request
        (``StopOnInterrupt``, passed on to the caller's): the wait looks for it every
        ``POLL_INTERVAL``, so that what finished is collected whole however many signals
        come."""
        from distributed import as_completed

        with StopOnInterrupt() as stop:
            if stop.requested:  # before the jobs: none starts (nor the cluster)
                return [JobOutcome(job) for job in jobs], False
            self._start()
            client = self._client
            local = self._cluster is not None
            futures = {
                client.submit(
                    run_job, job, local, pure=False, retries=0, key=f"{job.label}-{id(job)}"
                ): i
                for i, job in enumerate(jobs)
            }
            outcomes = [JobOutcome(job) for job in jobs]
            if progress is not None:
                progress(0, len(jobs))
            try:
                pending = as_completed(futures)
                finished = 0
                while finished < len(jobs) and not stop.requested:
                    if not pending.has_ready():
                        time.sleep(POLL_INTERVAL)
                        continue
                    future = next(pending)
                    self._collect(future, outcomes[futures[future]], local)
                    finished += 1
                    if on_done is not None:
                        on_done(outcomes[futures[future]])
                    if progress is not None:
                        progress(finished, len(jobs))
                if stop.requested:
                    self._interrupted = True
                    # One message for all of them: one per future takes seconds for a
                    # reproduction.
                    client.cancel(list(futures))
                    if local:
                        self._stop_local_workers()  # before their folders are looked at
                        _harvest_finished(outcomes)
            finally:
                if progress is not None:
                    progress.close()
                if local:
                    _remove_partial_jobs(jobs)
        return outcomes, not stop.requested

    @staticmethod
    def _collect(future, outcome: JobOutcome, local: bool) -> None:
        """A finished job's result (its files written, for a remote cluster), or its
        error."""
        try:
            files = future.result()
            if not local:  # a remote cluster's files travel back
                write_job_files(outcome.job.out, files, outcome.job.result_file)
            outcome.summary = outcome.job.result(files[outcome.job.result_file])
        except OutputError:
            raise
        except Exception as e:  # a run that raised: reported, the others go on
            outcome.error = f"{type(e).__name__}: {e}".strip()


def _quiet_dask() -> None:
    """Dask's own log lines (worker restarts, cancelled tasks when closing, a failed
    run's traceback, which the engine reports itself in one line) off the terminal, in
    this process and in the workers it starts."""
    import dask

    dask.config.set({"distributed.logging.distributed": "critical"})
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    # A local worker sets its loggers' levels when it imports distributed, before the
    # config above reaches it; from the environment it inherits, it reads this one (else
    # a job cancelled by Ctrl-C printed "WARNING - Async instruction for <Task
    # cancelled ...>" per busy worker).
    os.environ.setdefault("DASK_DISTRIBUTED__LOGGING__DISTRIBUTED", "critical")


def _harvest_finished(outcomes: list[JobOutcome]) -> None:
    """After Ctrl-C: the jobs whose worker had put their files in place (the result
    file is renamed in last, so it is there only when the job is complete) before their
    result reached this process count as finished, so that a run the disk holds is
    never reported missing."""
    for outcome in outcomes:
        if outcome.summary is not None or outcome.error is not None:
            continue
        path = outcome.job.out / outcome.job.result_file
        if path.is_file():
            try:
                outcome.summary = outcome.job.result(path.read_bytes())
            except (OSError, ValueError):
                pass  # not readable: reported as not finished


def _remove_partial_jobs(jobs) -> None:
    """The temporary folders of jobs that did not finish (a worker killed mid-run, or a
    stop signal) are removed: nothing half-written stays."""
    for parent in {job.out.parent for job in jobs}:
        remove_temporaries(parent, recursive=False)


def report_failure(outcome: JobOutcome) -> None:
    """One line on stderr for a job that failed (above the progress bar)."""
    if outcome.error is not None:
        write(f"{outcome.job.label}: failed: {outcome.error}")
