"""Running a campaign on Dask distributed: one task per run, rows as they finish.

Execution
---------
* Default: a :class:`distributed.LocalCluster` of worker PROCESSES, one per core, each with
  ONE thread. The FDMs are built inside the task (:func:`execute`): JSBSim's FGFDMExec
  cannot be pickled (JSBSim issue #515) and its Python bindings hold the GIL, so a run
  needs a process of its own, not a thread. The workers ignore SIGINT (they are started
  with it ignored, and a worker plugin sets it again in any worker the nanny restarts):
  Ctrl-C is the driver's to handle.
* ``scheduler="ADDRESS"``: the tasks go to an existing cluster instead (its workers must
  import this package). An unreachable scheduler is a :class:`UsageError` after
  ``connect_timeout_s``.
* Each task flies one run and returns its metrics (:func:`execute`). Full outputs
  (trajectory, topology, events, ACMI, summary) are returned, and written under
  ``OUT/runs/NNNN/``, only for the runs ``keep`` asks for: ``failed`` (default) keeps runs
  that did not complete or had a collision, ``all`` every run, ``none`` none.
* A run that raises becomes a row with status ``error`` and the exception text as its
  reason (the traceback goes to ``OUT/runs/NNNN/error.txt``); the campaign goes on. A task
  whose worker died is rescheduled by Dask up to ``[campaign] retries`` times (the
  LocalCluster's ``distributed.scheduler.allowed-failures``; ``retries=`` of the submission
  covers anything escaping the task); after that the run is an ``error`` row.
* Ctrl-C stops the campaign: the pending tasks are cancelled, every finished row is kept
  (``runs.csv`` grows as rows arrive), and ``runs.csv``, ``campaign.json`` and the report are
  written for what finished. ``resume=True`` then runs only the runs without a row (and
  re-runs ``error`` rows).
* A tqdm bar shows runs done, runs per minute, the ETA and the collisions so far.

Outputs in OUT: ``manifest.json`` (what the folder holds; checked on ``--resume``),
``runs/NNNN/scenario.toml`` and ``run.json`` for every run, ``runs.csv``, ``campaign.json``
(:mod:`assembly.campaign.stats`), ``report.md`` and ``figures/`` (:mod:`assembly.campaign.report`).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import tempfile
import threading
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from assembly.campaign import adapter
from assembly.campaign.plan import PlannedRun, build_plan, plan_columns, run_folder_name
from assembly.campaign.spec import CampaignSpec
from assembly.campaign.table import RunsTable, read_rows
from simbase.files import atomic_write_bytes, atomic_write_text

__all__ = [
    "UsageError",
    "CampaignOptions",
    "CampaignOutcome",
    "Job",
    "execute",
    "run_campaign",
    "KEEP_CHOICES",
    "FAULTS",
    "RERUN_STATUSES",
    "columns_of",
    "connect",
    "LOCAL_CLUSTER_CONFIG",
    "default_workers",
]

KEEP_CHOICES = ("failed", "all", "none")
FAULTS = ("raise", "kill-worker-once")  # test-only fault injection (CampaignOptions.faults)
RERUN_STATUSES = ("error",)  # rows --resume runs again (a raised run may be a transient failure)
CONNECT_TIMEOUT_S = 5.0  # default wait for an existing scheduler
# Dask settings of the campaign's own LocalCluster (choices). Its statistical profiler samples each
# worker's task thread every 10 ms, and every process ticks its event loop every 20 ms to detect
# blocking: together ~3-7 % of a core per process, measured idle on this project's 2-core machine,
# taken from the runs. A campaign reads neither (it starts no dashboard), so both are slowed down.
# Worker saturation 1.0: a worker holds one run at a time (the default 1.1 lets it queue a second one
# behind the first while another worker may be idle at the end of the campaign).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.scheduler.worker-saturation": 1.0,
}
MANIFEST = "manifest.json"


class UsageError(ValueError):
    """A bad argument or output folder, or an unreachable scheduler (exit status 2)."""


class InjectedFault(RuntimeError):
    """Raised inside a task by the test-only fault injection."""


@dataclass(frozen=True)
class CampaignOptions:
    """How a campaign runs (not what it flies: that is the spec).

    Attributes
    ----------
    workers : int or None
        Workers of the LocalCluster (default: one per core); not with ``scheduler``.
    scheduler : str or None
        Address of an existing Dask scheduler.
    connect_timeout_s : float
        How long to wait for that scheduler, s (0, 600].
    keep : {"failed", "all", "none"}
        Which runs keep their full outputs.
    resume : bool
        Finish the campaign in an existing output folder (only runs without a row run).
    progress : bool
        Show the tqdm bar on stderr.
    report : bool
        Draw the figures and write ``report.md``.
    faults : {run: "raise" | "kill-worker-once"}
        TEST-ONLY fault injection, not reachable from a spec or the command line: the task of
        each listed run raises :class:`InjectedFault`, or kills its worker process on its
        first attempt (a lost worker).
    """

    workers: int | None = None
    scheduler: str | None = None
    connect_timeout_s: float = CONNECT_TIMEOUT_S
    keep: str = "failed"
    resume: bool = False
    progress: bool = True
    report: bool = True
    faults: Mapping[int, str] = field(default_factory=dict)

    def __post_init__(self):
        if self.workers is not None:
            if (
                isinstance(self.workers, bool)
                or not isinstance(self.workers, int)
                or not 1 <= self.workers <= 1024
            ):
                raise UsageError(f"--workers {self.workers}: expected an integer in [1, 1024]")
            if self.scheduler is not None:
                raise UsageError("--workers: not with --scheduler (the cluster there has its own workers)")
        if not (isinstance(self.connect_timeout_s, (int, float)) and 0 < self.connect_timeout_s <= 600):
            raise UsageError(f"--connect-timeout {self.connect_timeout_s}: expected a time in (0, 600] s")
        if self.keep not in KEEP_CHOICES:
            raise UsageError(f"--keep {self.keep}: expected one of {', '.join(KEEP_CHOICES)}")
        for run, kind in self.faults.items():
            if kind not in FAULTS:
                raise ValueError(f"faults[{run}] = {kind!r}: expected one of {FAULTS}")


@dataclass(frozen=True)
class Job:
    """What a worker needs to fly one run (small and picklable; no FDM in it)."""

    run: int
    scenario_toml: str
    scenario_path: str
    seed: int
    fdm: str
    keep: str
    fault: str = ""
    fault_marker: str = ""


@dataclass
class CampaignOutcome:
    """What a campaign did (the files in ``out_dir`` say the rest)."""

    out_dir: Path
    rows: list
    flown: int
    interrupted: bool
    elapsed_s: float
    statistics: dict

    @property
    def errors(self) -> int:
        return sum(1 for r in self.rows if r["status"] == "error")


# ---------------------------------------------------------------------------- the task
def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".replace("\r", " ").replace("\n", " ")


def execute(job: Job) -> dict:
    """Fly one run (in a worker) and return ``{"run", "row", "files", "traceback"}``.

    ``row`` holds the :data:`assembly.campaign.adapter.METRIC_COLUMNS`; an exception
    becomes status ``error`` with the exception text as its reason. ``files`` (name ->
    bytes) are the run's outputs when ``job.keep`` asks for them, else None.
    """
    tmp = Path(tempfile.mkdtemp(prefix=f"assembly-campaign-run{job.run}-"))
    tb = None
    try:
        try:
            if job.fault == "raise":
                raise InjectedFault(f"injected fault in run {job.run} (test hook)")
            if job.fault == "kill-worker-once" and not os.path.exists(job.fault_marker):
                Path(job.fault_marker).write_text("killed\n")
                os._exit(17)  # the worker process dies mid-task: Dask must reschedule the run
            summary = adapter.fly(job.scenario_toml, job.scenario_path, job.seed, job.fdm, tmp)
            row = adapter.row_metrics(summary)
        except Exception as exc:  # any failure of one run is a row, never the campaign's end
            row = {"status": "error", "reason": _one_line(exc)}
            tb = traceback.format_exc()
        keep = job.keep == "all" or (
            job.keep == "failed" and (row["status"] != "completed" or bool(row.get("collisions")))
        )
        files = {p.name: p.read_bytes() for p in sorted(tmp.iterdir()) if p.is_file()} if keep else None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"run": job.run, "row": row, "files": files, "traceback": tb}


# ---------------------------------------------------------------------------- the cluster
def default_workers() -> int:
    """One worker per usable core."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def connect(options: CampaignOptions, retries: int):
    """A :class:`distributed.Client` for the campaign (closed, with its LocalCluster, on exit)."""
    import dask
    from distributed import Client, LocalCluster

    from assembly.campaign.worker_plugin import IgnoreInterrupt

    if options.scheduler is not None:
        try:
            client = Client(options.scheduler, timeout=options.connect_timeout_s)
        except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address
            raise UsageError(
                f"--scheduler {options.scheduler}: cannot connect within "
                f"{options.connect_timeout_s:g} s ({_one_line(exc)})"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    n = options.workers or default_workers()
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None  # inherited by the workers
    try:
        with dask.config.set({**LOCAL_CLUSTER_CONFIG, "distributed.scheduler.allowed-failures": retries}):
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.CRITICAL,  # rows record failures; no worker chatter on the terminal
            )
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    try:
        client = Client(cluster)
        try:
            client.register_plugin(IgnoreInterrupt())
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


class _Shield:
    """Ctrl-C while the final files are written sets :attr:`hit` instead of raising."""

    def __init__(self):
        self.hit, self._previous = False, None

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame):
        self.hit = True

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


# ---------------------------------------------------------------------------- the folder
def columns_of(spec: CampaignSpec) -> list[str]:
    """Every column of ``runs.csv`` for ``spec``."""
    return plan_columns(spec) + list(adapter.METRIC_COLUMNS)


def _check_out(out_dir: Path, spec: CampaignSpec, columns: list[str], resume: bool) -> list[dict]:
    """Check the output folder before anything runs; the finished rows of a resumed campaign."""
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out_dir}: is an existing file; expected a folder (new or existing)")
    manifest = out_dir / MANIFEST
    if not resume:
        if manifest.exists() or (out_dir / "runs.csv").exists():
            raise UsageError(
                f"--out {out_dir}: already holds a campaign; expected a new folder (or --resume "
                f"to finish that campaign)"
            )
        return []
    if not manifest.is_file():
        raise UsageError(f"--resume: {out_dir} holds no campaign ({MANIFEST} is missing)")
    try:
        held = json.loads(manifest.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"--resume: {manifest} is unreadable ({_one_line(exc)})") from None
    if held.get("digest") != spec.digest():
        raise UsageError(
            f"--resume: {out_dir} was made by another spec or base scenario (digest "
            f"{held.get('digest')} != {spec.digest()}); expected the same spec"
        )
    if int(held.get("runs_per_cell", 0)) > spec.runs:
        raise UsageError(
            f"--runs {spec.runs}: below the {held['runs_per_cell']} runs of the campaign in {out_dir}; "
            f"expected at least as many (a resumed campaign keeps every finished row)"
        )
    if not (out_dir / "runs.csv").is_file():
        return []
    try:
        rows = read_rows(out_dir / "runs.csv", columns)
    except ValueError as exc:
        raise UsageError(f"--resume: {exc}") from None
    return [r for r in rows if r["status"] not in RERUN_STATUSES]


def _write_run_files(out_dir: Path, spec: CampaignSpec, plan: list[PlannedRun]) -> None:
    total = len(plan)
    for p in plan:
        folder = out_dir / "runs" / run_folder_name(p.run, total)
        folder.mkdir(parents=True, exist_ok=True)
        scenario = folder / "scenario.toml"
        info = {
            "run": p.run,
            "draw": p.draw,
            "cell": p.cell,
            "cell_values": p.cell_values,
            "variant": p.variant,
            "seed": p.seed,
            "fdm": spec.settings.backend,
            "redraws": p.redraws,
            "redraw_reasons": list(p.redraw_reasons),
            "values": p.values,
            "invalid_reason": p.invalid_reason or None,
            "replay": adapter.replay_command(scenario, p.seed, spec.settings.backend) if p.valid else None,
        }
        text = json.dumps(info, indent=2, sort_keys=True) + "\n"
        for path, content in ((scenario, p.scenario_toml), (folder / "run.json", text)):
            if not content:
                continue
            if not (path.is_file() and path.read_text() == content):
                atomic_write_text(path, content)


def _plan_row(p: PlannedRun) -> dict:
    row = {
        "run": p.run,
        "draw": p.draw,
        "cell": p.cell,
        "variant": p.variant,
        "seed": p.seed,
        "redraws": p.redraws,
        "redraw_reasons": " ".join(p.redraw_reasons),
        **p.cell_values,
        **p.values,
    }
    if not p.valid:
        row.update(status="invalid", reason=p.invalid_reason)
    return row


# ---------------------------------------------------------------------------- the campaign
def run_campaign(
    spec: CampaignSpec, out_dir: Path | str, options: CampaignOptions | None = None
) -> CampaignOutcome:
    """Run every run of ``spec`` that has no row yet; write every output into ``out_dir``.

    Raises
    ------
    UsageError
        A bad output folder (an existing campaign without ``resume``, a resumed folder of
        another spec) or an unreachable scheduler; nothing is written then.
    """
    options = options or CampaignOptions()
    session = _Session(spec, Path(out_dir), options)
    try:
        with connect(options, spec.settings.retries) as client:
            session.prepare(client)
            futures = session.submit(client)
            try:
                session.collect(futures)
            except KeyboardInterrupt:
                session.interrupted = True
                try:
                    client.cancel(list(futures), force=True)
                except Exception:  # the cluster may already be going down
                    pass
    except KeyboardInterrupt:  # while the cluster started or the plan was built
        session.interrupted = True
    finally:
        session.close_bar()
    return session.finish()


class _Session:
    """One session of a campaign: its plan, its table of rows, its progress bar and counts."""

    def __init__(self, spec: CampaignSpec, out_dir: Path, options: CampaignOptions):
        self.spec, self.out_dir, self.options = spec, out_dir, options
        self.columns = columns_of(spec)
        self.existing = _check_out(out_dir, spec, self.columns, options.resume)  # before anything runs
        self.interrupted = False
        self.flown = self.collided = self.workers = 0
        self.table: RunsTable | None = None
        self.plan: list[PlannedRun] = []
        self.bar = None
        self.t_start = time.perf_counter()

    def folder(self, run: int) -> Path:
        return self.out_dir / "runs" / run_folder_name(run, len(self.plan))

    def prepare(self, client) -> None:
        """The plan, each run's files, the manifest, the table (with the rows already finished)."""
        from tqdm import tqdm

        spec, out = self.spec, self.out_dir
        self.workers = len(client.scheduler_info().get("workers", {}))
        self.plan = build_plan(spec, out / "runs")
        planned = {p.run for p in self.plan}
        out.mkdir(parents=True, exist_ok=True)
        _write_run_files(out, spec, self.plan)
        manifest = {
            "campaign": spec.name,
            "spec": spec.shown_path(),
            "digest": spec.digest(),
            "base_scenario": spec.shown_path("base"),
            "backend": spec.settings.backend,
            "runs_per_cell": spec.runs,
            "total_runs": len(self.plan),
            "columns": self.columns,
        }
        atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        kept = [r for r in self.existing if int(r["run"]) in planned]
        self.table = RunsTable(out / "runs.csv", self.columns, kept).open()
        for p in self.plan:
            if not p.valid and p.run not in self.table.rows:
                self.table.add(_plan_row(p))
        self.collided = sum(1 for r in self.table.rows.values() if r.get("collisions") not in ("", "0"))
        self.bar = tqdm(
            total=len(self.plan),
            initial=len(self.table.rows),
            unit="run",
            desc=spec.name,
            disable=not self.options.progress,
            dynamic_ncols=True,
            smoothing=0.05,
        )
        self.bar.set_postfix_str(f"collisions {self.collided}")

    def submit(self, client) -> dict:
        """One task per run without a row: ``{future: planned run}``."""
        spec, opt = self.spec, self.options
        self.t_start = time.perf_counter()
        futures = {}
        for p in self.plan:
            if p.run in self.table.rows:
                continue
            fault = opt.faults.get(p.run, "")
            job = Job(
                run=p.run,
                scenario_toml=p.scenario_toml,
                scenario_path=str(self.folder(p.run) / "scenario.toml"),
                seed=p.seed,
                fdm=spec.settings.backend,
                keep=opt.keep,
                fault=fault,
                fault_marker=str(self.out_dir / f".fault-{p.run}") if fault else "",
            )
            futures[client.submit(execute, job, pure=False, retries=spec.settings.retries)] = p
        return futures

    def collect(self, futures: dict) -> None:
        """Record each run as it finishes (a task that could not be run is an ``error`` row)."""
        from distributed import as_completed

        for fut in as_completed(list(futures)):
            p = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # a lost worker beyond the retries, a cancelled task
                result = {
                    "run": p.run,
                    "row": {"status": "error", "reason": _one_line(exc)},
                    "files": None,
                    "traceback": None,
                }
            self.record(p, result)

    def record(self, p: PlannedRun, result: dict) -> None:
        row = {**_plan_row(p), **result["row"]}
        self.table.add(row)
        self.flown += 1
        _keep_outputs(self.folder(p.run), result)
        self.collided += bool(row.get("collisions"))
        rate = 60.0 * self.flown / max(time.perf_counter() - self.t_start, 1e-9)
        self.bar.set_postfix_str(f"{rate:.1f} runs/min, collisions {self.collided}", refresh=False)
        self.bar.update(1)

    def close_bar(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def finish(self) -> CampaignOutcome:
        """runs.csv in run order, campaign.json, the report; Ctrl-C here skips the figures left."""
        from assembly.campaign import report, stats

        elapsed = time.perf_counter() - self.t_start
        with _Shield() as shield:
            if self.table is None:  # stopped before the first row: nothing was run
                return CampaignOutcome(self.out_dir, [], 0, True, elapsed, {})
            self.table.close()
            rows = self.table.sorted_rows()
            st = stats.campaign_statistics(
                self.spec,
                rows,
                flown_now=self.flown,
                elapsed_s=elapsed,
                interrupted=self.interrupted,
                total_runs=len(self.plan),
                workers=self.workers,
            )
            atomic_write_text(
                self.out_dir / "campaign.json", json.dumps(st, indent=2, allow_nan=False) + "\n"
            )
            if self.options.report:
                report.write_report(self.out_dir, self.spec, rows, st, stop=lambda: shield.hit)
        return CampaignOutcome(self.out_dir, rows, self.flown, self.interrupted or shield.hit, elapsed, st)


def _keep_outputs(folder: Path, result: dict) -> None:
    """Write the full outputs (and the traceback) a task returned into the run's folder."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in (result.get("files") or {}).items():
        atomic_write_bytes(folder / name, data)
    if result.get("traceback"):
        atomic_write_text(folder / "error.txt", result["traceback"])
