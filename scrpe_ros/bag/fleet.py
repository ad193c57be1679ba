# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
Many bags at once: one :func:`correct_bag` per bag, in worker processes or on Dask.

``scrpe bag ROBOT BAG [BAG ...] --output-dir DIR`` hands a list of :class:`BagJob` to
:func:`run_jobs`: every job is the same call a single ``scrpe bag`` makes
(:func:`correct_bag`), so each output is byte for byte what a single run writes.
The jobs run in a pool of worker processes (``jobs``, default one per core) or, given
a scheduler's address, on a Dask distributed cluster whose workers see the bags at
the same paths (storage they share). A job that fails gives a :class:`BagOutcome`
with its error and the others carry on; :func:`summary_table` is the CSV of all.
"""

from concurrent.futures import as_completed, ProcessPoolExecutor
import csv
from dataclasses import dataclass, field
import functools
import io
import multiprocessing
import os
import pickle
import signal
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from .processing import BagSummary, process_bag, SKIP_REASONS
from .writing import BagOptions
from ..correction.pose_corrector import DEFAULT_MAX_JOINT_AGE, PoseCorrector
from ..evaluation.loaded import with_load
from ..model.description import RobotDescription
from ..model_loading import load_compiled_model

#: Storage-file endings left out of an output's name (``day.mcap`` -> ``day``).
STORAGE_SUFFIXES = ('.db3', '.mcap', '.mcap.zstd', '.db3.zstd')
#: Seconds to reach the Dask scheduler (or for its scheduler file to appear).
SCHEDULER_TIMEOUT = 30


@dataclass(frozen=True)
class BagSettings:
    """What every bag of a run shares: the model's order and the node's settings."""

    order: int = 2
    topic: str = '/joint_states'
    base_frame: str = 'base_link'
    node_name: str = 'scrpe_node'
    joint_prefix: str = ''
    max_joint_age: float = DEFAULT_MAX_JOINT_AGE
    allow_damaged: bool = False
    replace: bool = False
    options: BagOptions = field(default_factory=BagOptions)
    cache_dir: Optional[str] = None
    use_cache: bool = True
    #: The errors file's load term, ((joint, k), ...) (:mod:`scrpe_ros.model.gravity`).
    gravity_load: tuple = ()


@dataclass(frozen=True)
class BagJob:
    """One bag to correct: its robot and errors (SI), the shared settings, the paths."""

    robot: RobotDescription
    errors: np.ndarray
    settings: BagSettings
    input_bag: str
    output_bag: str


@dataclass
class BagOutcome:
    """What became of one job: its summary line and CSV row, or its error."""

    input_bag: str
    output_bag: str
    robot: str
    line: str = ''
    #: Why nothing was written ('' when the bag was processed).
    error: str = ''
    #: What a damaged bag lost (written anyway: --allow-damaged).
    damage: str = ''
    row: Dict[str, object] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """``ok``, ``damaged`` (written anyway) or ``failed`` (nothing written)."""
        return 'failed' if self.error else 'damaged' if self.damage else 'ok'


def output_name(input_bag: str) -> str:
    """Return the name of a bag's output in the output directory (the input's name)."""
    name = os.path.basename(os.path.normpath(input_bag))
    for suffix in STORAGE_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[:-len(suffix)]
    return name


@functools.lru_cache(maxsize=8)
def _cached_model(key: bytes):
    robot, order, cache_dir, use_cache = pickle.loads(key)
    return load_compiled_model(robot, order, cache_dir=cache_dir, use_cache=use_cache)


def compiled_model_for(robot: RobotDescription, settings: BagSettings):
    """Return the compiled model of ``robot`` (loaded once per process and settings)."""
    key = pickle.dumps((robot, settings.order, settings.cache_dir, settings.use_cache))
    return _cached_model(key)


def correct_bag(robot: RobotDescription, errors: np.ndarray, settings: BagSettings,
                input_bag: str, output_bag: str, csv_path: Optional[str] = None,
                progress=None) -> BagSummary:
    """Correct one bag: the single ``scrpe bag`` run, and each job of many."""
    model = with_load(compiled_model_for(robot, settings), dict(settings.gravity_load))
    corrector = PoseCorrector(robot, model, errors,
                              prefix=settings.joint_prefix,
                              max_joint_age=settings.max_joint_age)
    return process_bag(input_bag, output_bag, corrector, topic=settings.topic,
                       base_frame=settings.base_frame, node_name=settings.node_name,
                       csv_path=csv_path, progress=progress, replace=settings.replace,
                       allow_damaged=settings.allow_damaged, options=settings.options)


def run_job(job: BagJob) -> BagOutcome:
    """Run one job; whatever goes wrong is the outcome's error, never raised."""
    outcome = BagOutcome(job.input_bag, job.output_bag, job.robot.name)
    try:
        summary = correct_bag(job.robot, job.errors, job.settings, job.input_bag, job.output_bag)
    except Exception as exc:  # noqa: B902 - one bad bag must not stop the others
        outcome.error = _error_text(exc, job.input_bag)
        outcome.row = summary_row(outcome, None)
        return outcome
    outcome.line = summary.summary_line()
    outcome.damage = summary.damage_text()
    outcome.row = summary_row(outcome, summary)
    summary.series.close()
    return outcome


def _error_text(exc: BaseException, input_bag: str) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ''
    if not isinstance(exc, (ValueError, OSError)):
        text = f'{type(exc).__name__}: {text}' if text else type(exc).__name__
    return text if text.startswith(input_bag) else f'{input_bag}: {text}'


# --------------------------------------------------------------------------- the table

#: Columns of ``summary.csv``: the bag, its counts (skips by reason) and statistics.
STATISTICS = [f'{name}_{what}' for name in ('position_mm', 'orientation_mrad')
              for what in ('max', 'mean', 'p95')]
COLUMNS = (['bag', 'robot', 'output', 'status', 'messages', 'processed', 'ignored',
            'skipped'] + [f'skipped_{reason.replace(" ", "_")}' for reason in SKIP_REASONS]
           + ['skipped_other', 'lost'] + STATISTICS + ['error'])


def summary_row(outcome: BagOutcome, summary: Optional[BagSummary]) -> Dict[str, object]:
    """Return the CSV row of an outcome (counts empty for a bag that failed)."""
    row = dict.fromkeys(COLUMNS, '')
    row.update(bag=outcome.input_bag, robot=outcome.robot, output=outcome.output_bag,
               error=outcome.error)
    if summary is None:
        return row
    row.update(messages=summary.expected, processed=summary.processed,
               ignored=summary.ignored, skipped=summary.skipped_total, lost=summary.lost,
               skipped_other=sum(n for reason, n in summary.skipped.items()
                                 if reason not in SKIP_REASONS))
    for reason in SKIP_REASONS:
        row[f'skipped_{reason.replace(" ", "_")}'] = summary.skipped.get(reason, 0)
    stats = summary.statistics()
    for key in ('position_mm', 'orientation_mrad'):
        for what, value in zip(('max', 'mean', 'p95'), stats[key]):
            row[f'{key}_{what}'] = f'{value:.17g}'
    return row


def summary_table(outcomes: Sequence[BagOutcome]) -> str:
    """Return ``summary.csv``: a header and one row per outcome, in the given order."""
    text = io.StringIO()
    writer = csv.DictWriter(text, COLUMNS, lineterminator='\n')
    writer.writeheader()
    for outcome in outcomes:
        writer.writerow({**outcome.row, 'status': outcome.status})
    return text.getvalue()


# --------------------------------------------------------------------------- running

def default_jobs() -> int:
    """Return one job per core this process may run on."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)


def run_jobs(jobs: Sequence[BagJob], workers: int = 0, scheduler: str = '',
             done: Optional[Callable[[BagOutcome], None]] = None) -> List[BagOutcome]:
    """
    Run every job; return the outcomes in the jobs' order.

    ``scheduler``: the address of a Dask distributed scheduler to run them on (or its
    scheduler file, ``NAME.json``, as ``dask scheduler --scheduler-file`` writes it); else
    ``workers`` processes (0: one per core; 1: in this process). ``done`` is called
    with each outcome as it comes (in the order they finish).
    """
    done = done or (lambda outcome: None)
    if scheduler:
        return _run_on_dask(jobs, scheduler, done)
    workers = min(workers or default_jobs(), len(jobs))
    if workers <= 1:
        outcomes = []
        for job in jobs:
            outcomes.append(run_job(job))
            done(outcomes[-1])
        return outcomes
    return _run_in_processes(jobs, workers, done)


def _worker_start() -> None:
    # A worker stopped by SIGTERM cleans up as on Ctrl-C (no half-written temporaries).
    signal.signal(signal.SIGTERM, signal.default_int_handler)


def _run_in_processes(jobs, workers: int, done) -> List[BagOutcome]:
    context = multiprocessing.get_context('forkserver')
    context.set_forkserver_preload([__name__])
    outcomes: List[Optional[BagOutcome]] = [None] * len(jobs)
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_start)
    try:
        futures = {pool.submit(run_job, job): k for k, job in enumerate(jobs)}
        for future in as_completed(futures):
            k = futures[future]
            outcomes[k] = _result(future, jobs[k])
            done(outcomes[k])
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for child in multiprocessing.active_children():
            child.terminate()
        raise
    pool.shutdown()
    return outcomes


def _result(future, job: BagJob) -> BagOutcome:
    """Return a job's outcome; a worker that died (killed, out of memory) fails its bag."""
    try:
        return future.result()
    except Exception as exc:  # noqa: B902 - the worker's end, whatever it was
        outcome = BagOutcome(job.input_bag, job.output_bag, job.robot.name,
                             error=_error_text(exc, job.input_bag))
        outcome.row = summary_row(outcome, None)
        return outcome


def _run_on_dask(jobs, scheduler: str, done) -> List[BagOutcome]:
    try:
        from distributed import as_completed as dask_completed, Client
    except ImportError:
        raise ValueError('--scheduler needs dask.distributed (pip install '
                         'scrpe_ros[cluster])') from None
    where = {'scheduler_file': scheduler} if scheduler.endswith('.json') \
        else {'address': scheduler}
    try:
        client = Client(**where, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f'cannot reach the Dask scheduler at {scheduler}: {exc}') from None
    outcomes: List[Optional[BagOutcome]] = [None] * len(jobs)
    try:
        futures = client.map(run_job, jobs, pure=False)
        index = {future.key: k for k, future in enumerate(futures)}
        for future in dask_completed(futures):
            k = index[future.key]
            outcomes[k] = _result(future, jobs[k])
            done(outcomes[k])
    finally:
        client.close()
    return outcomes
