"""The batch loop: plan each person (skip, fail at once, or make), run the makes on a local
pool or a Dask cluster through one code path, keep the report and the progress bar current.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import os
import sys
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

from gait_core.defaults import STUDIO_HEIGHT_PX, STUDIO_WIDTH_PX

from . import _job
from ._inputs import (BatchInputError, Person, people_from_manifest, person_folders, person_from_folder,
                      person_key, scan_signature, versions)
from ._report import REPORT_SCHEMA, summary_of, write_reports

DASK_PINS = "dask[distributed]==2026.11.0 distributed==2026.11.0"


@dataclass(frozen=True)
class ChainOptions:
    """How each person's character is made (the options of ``python -m addon.cli make``).

    Attributes
    ----------
    cycles : int
        Gait cycles of the walk.
    preview_size : (int, int)
        Preview video width and height, pixels (default: the studio camera's image).
    gltf : bool
        Export the character as GLB beside the .blend.
    key, key_tolerance, fps, asymmetry
        As for ``make`` (``--key``, ``--key-tolerance``, ``--fps``, not ``--no-asymmetry``).
    """

    cycles: int = 4
    preview_size: tuple[int, int] = (STUDIO_WIDTH_PX, STUDIO_HEIGHT_PX)
    gltf: bool = True
    key: str = "auto"
    key_tolerance: float | None = None
    fps: float | None = None
    asymmetry: bool = True

    def as_dict(self) -> dict:
        values = asdict(self)
        values["preview_size"] = list(self.preview_size)
        return values


# ------------------------------------------------------------------------------ executors
class _LocalPool:
    """Threads that each wait on one person's Blender process: a pool of processes without
    forking this one (bpy is not fork-safe, and threads need no pickling)."""

    name = "local"

    def __init__(self, workers: int):
        self.workers = workers
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="gait-batch")
        self._cancel = threading.Event()

    def submit(self, job: dict):
        return self._pool.submit(_job.run_person, job, self._cancel.is_set)

    def wait(self, futures, timeout_s: float):
        done, _ = concurrent.futures.wait(futures, timeout=timeout_s, return_when=concurrent.futures.FIRST_COMPLETED)
        return done

    def close(self, *, cancel: bool = False) -> None:
        if cancel:   # Ctrl-C: the running Blender processes are killed, the queued never start
            self._cancel.set()
        self._pool.shutdown(wait=True, cancel_futures=cancel)


class _PersonTask:
    """Pickles as "call ``run_person(job)``", with ``run_person`` by value (cloudpickle): a Dask
    worker that unpickles it runs the job without importing ``addon`` (whose ``__init__``
    imports bpy)."""

    def __init__(self, job: dict):
        self.job = job

    def __reduce__(self):
        return _job.run_person, (self.job,)


class _DaskPool:
    """The same jobs on a Dask distributed cluster (``tcp://host:port``).  Each task is
    ``cloudpickle.loads(<run_person(job) by value>)``: the workers need neither ``addon`` nor
    bpy imported, only the shared paths and the Python that has bpy (``python``)."""

    def __init__(self, address: str):
        try:
            import cloudpickle
            import distributed
        except ImportError:
            raise BatchInputError(f"--scheduler {address}: Dask is not installed here. Hint: "
                                  f".venv/bin/pip install {DASK_PINS} (a development dependency, "
                                  "requirements-dev.txt), or run without --scheduler for the local pool.") from None
        cloudpickle.register_pickle_by_value(_job)
        self._cloudpickle = cloudpickle
        self._distributed = distributed
        try:
            self.client = distributed.Client(address, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError) as error:
            raise BatchInputError(f"--scheduler {address}: no Dask scheduler answers there ({error}). Hint: start "
                                  "one (dask scheduler; dask worker ADDRESS --nthreads 1) or check the address.") \
                from None
        self.name = f"dask {address}"
        self.futures: set = set()
        self.workers = sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values())

    def submit(self, job: dict):
        task = self._cloudpickle.dumps(_PersonTask(job))
        # pure=False: a person made again (changed inputs) is a new task, not a cached result.
        future = self.client.submit(self._cloudpickle.loads, task, pure=False,
                                    key=f"gait-person-{job['person']}-{job['key'][:12]}")
        self.futures.add(future)
        return future

    def wait(self, futures, timeout_s: float):
        # distributed.wait needs a default client, which this one is not (a caller's own
        # client stays their default): poll the futures' states instead.
        deadline = time.monotonic() + timeout_s
        while True:
            done = {future for future in futures if future.done()}
            if done or time.monotonic() >= deadline:
                return done
            time.sleep(0.05)

    def close(self, *, cancel: bool = False) -> None:
        with contextlib.suppress(Exception):
            if cancel:   # queued people never start; a running one finishes on its worker
                self.client.cancel(list(self.futures))
            self.client.close()


# ------------------------------------------------------------------------------ the batch
@dataclass
class _Batch:
    out_dir: Path
    options: ChainOptions
    camera: Path | None
    calibration: Path | None
    python: str
    code_root: Path
    force: bool
    timeout_s: float | None
    say: Callable[[str], None]
    versions: dict = field(default_factory=dict)
    entries: dict = field(default_factory=dict)     # person -> report entry, in arrival order
    started: str = ""
    started_s: float = 0.0
    scheduler: str = ""
    workers: int = 0


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _entry(batch: _Batch, person: Person, status: str, *, error=None, seconds=None, outcome=None,
           state=None) -> dict:
    entry = {"person": person.name, "status": status, "error": error, "inputs": dict(person.inputs),
             "seconds": seconds or {}, "outputs": {}, "features": {}, "rates": {}, "log": None,
             "peak_memory_mib": None, "host": None}
    if outcome:
        entry.update({k: outcome.get(k) for k in ("peak_memory_mib", "host", "log")})
    state = state if state is not None else (_job.read_state(batch.out_dir / person.name) if status == "done" else None)
    if state and status in ("done", "skipped"):
        entry["outputs"] = state["outputs"]
        entry["key"] = state["key"]
        entry.update(summary_of(batch.out_dir / person.name, state["outputs"]))
        if status == "skipped":
            entry["made"] = {"finished": state.get("finished"), "seconds": state.get("seconds"),
                             "peak_memory_mib": state.get("peak_memory_mib"), "host": state.get("host")}
            if (batch.out_dir / _job.LOG_FOLDER / f"{person.name}.log").is_file():
                entry["log"] = _job.LOG_FOLDER + f"/{person.name}.log"
    return entry


def _plan(batch: _Batch, person: Person):
    """('skipped' | 'failed', entry) when nothing needs to run, else ('run', job)."""
    started = time.perf_counter()
    if person.error:
        return "failed", _entry(batch, person, "failed", error=person.error)
    target = batch.out_dir / person.name
    state = _job.read_state(target) if target.is_dir() else None
    if target.exists() and state is None and (not target.is_dir() or any(target.iterdir())):
        return "failed", _entry(batch, person, "failed", error=f"{target}: exists and was not made by the batch; "
                                "not replaced. Hint: move it away, or give another --out folder.")
    options = batch.options.as_dict()
    try:
        key, records = person_key(person, options=options, versions=batch.versions,
                                  previous=(state or {}).get("inputs"))
    except OSError as error:
        return "failed", _entry(batch, person, "failed",
                                error=f"{error.filename}: cannot be read ({error.strerror}).")
    if state is not None and state.get("key") == key and not batch.force:
        required = tuple(k for k in _job.OUTPUT_KINDS if k != "gltf" or options["gltf"])
        problem = _job.check_outputs(target, state.get("outputs", {}), required=required)
        if problem is None:
            return "skipped", _entry(batch, person, "skipped", state=state,
                                     seconds={"check": time.perf_counter() - started})
        batch.say(f"{person.name}: made again ({problem})")
    job = {"person": person.name, "inputs": dict(person.inputs), "options": options, "out_dir": str(batch.out_dir),
           "python": batch.python, "code_root": str(batch.code_root), "key": key, "inputs_record": records,
           "versions": batch.versions, "timeout_s": batch.timeout_s,
           "environ": {name: os.environ.get(name) for name in _job.WORKER_ENVIRON}}
    return "run", job


def _report(batch: _Batch) -> dict:
    people = list(batch.entries.values())
    counts = {status: sum(1 for p in people if p["status"] == status)
              for status in ("done", "skipped", "failed", "queued")}
    return {"schema": REPORT_SCHEMA, "out_dir": str(batch.out_dir), "scheduler": batch.scheduler,
            "workers": batch.workers,
            "started": batch.started, "updated": _now(), "wall_s": time.perf_counter() - batch.started_s,
            "options": batch.options.as_dict(), "versions": batch.versions, "counts": counts, "people": people}


class _Progress:
    """tqdm's bar on stderr (rate and ETA); error lines above it.  Nothing with ``quiet``."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=0, unit="person", desc="batch", file=sys.stderr, dynamic_ncols=True,
                            smoothing=0.1)

    def add(self, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.total += n
            self.bar.refresh()

    def step(self, counts: dict) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in counts.items() if v), refresh=False)
            self.bar.update(1)

    def line(self, text: str, *, error: bool = False) -> None:
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        elif error:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _lock(out_dir: Path):
    """Hold ``OUT/.batch.lock`` for the batch: a second batch into the same folder would make
    the same people twice and replace each other's outputs.  (The file stays: removing it
    would let a batch waiting on the old one and a new one both run.)"""
    try:
        stream = open(out_dir / ".batch.lock", "a+")
    except OSError as error:
        raise BatchInputError(f"{out_dir}: cannot be written ({error.strerror}). Hint: give a folder you can "
                              "write to.") from None
    try:
        import fcntl

        fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:   # not on POSIX: no lock
        pass
    except OSError:
        stream.close()
        raise BatchInputError(f"{out_dir}: another batch is making characters into this folder. Hint: wait for "
                              "it to finish, or give another --out folder.") from None
    return stream


def run_batch(source, out_dir, *, camera=None, calibration=None, options: ChainOptions = ChainOptions(),
              jobs: int | None = None, scheduler: str | None = None, force: bool = False, watch: bool = False,
              watch_timeout_s: float | None = None, settle_s: float = 2.0, poll_s: float = 0.5,
              timeout_s: float | None = None, python: str | None = None, quiet: bool = False) -> dict:
    """Make every person's character: ``OUT/<person>/`` and ``OUT/report.json`` / ``.html``.

    Parameters
    ----------
    source : path
        A folder of person folders (``side.<video>``, optional ``front.<video>``,
        ``camera.json``), or a manifest (``.csv`` / ``.json``: person, side, front, camera).
    out_dir : path
    camera, calibration : path, optional
        ``camera.json`` for people without their own; the camera's calibration file.
    options : ChainOptions
    jobs : int, optional
        People made at once by the local pool (default: one per CPU core).
    scheduler : str, optional
        ``tcp://host:port`` of a Dask scheduler: the same jobs run on its workers (shared paths).
    force : bool
        Make everyone again, even where the outputs are current.
    watch : bool
        Keep watching ``source`` (a folder) for new person folders, made in order of arrival;
        stop after ``watch_timeout_s`` with nothing new and nothing running (or Ctrl-C).
    settle_s : float
        A new folder is taken once its files have not changed for this long, seconds.
    timeout_s : float, optional
        Stop a person's Blender process after this long, seconds (it then fails).
    python : str, optional
        The interpreter with bpy that runs each person (default: this one).
    quiet : bool
        No progress bar or lines (errors are still in the report).

    Returns
    -------
    dict
        The report (also in ``OUT/report.json``); ``counts["failed"]`` people failed.

    Raises
    ------
    BatchInputError
        The batch cannot start (source, out_dir, scheduler, interpreter).
    """
    from gait_core.batch import default_workers

    source = Path(source).absolute()
    out_dir = Path(out_dir).absolute()
    if not source.exists():
        raise BatchInputError(f"{source}: not found. Hint: give a folder of person folders or a manifest .csv/.json.")
    if watch and not source.is_dir():
        raise BatchInputError(f"{source}: --watch needs a folder to watch, not a manifest.")
    if out_dir.exists() and not out_dir.is_dir():
        raise BatchInputError(f"{out_dir}: is a file; --out needs a folder.")
    for path, what in ((camera, "--camera"), (calibration, "--calibration")):
        if path is not None and not Path(path).is_file():
            raise BatchInputError(f"{path}: {what} file not found.")
    if jobs is not None and jobs < 1:
        raise BatchInputError(f"--jobs {jobs} must be 1 or more.")
    if camera is not None:
        from gait_core.camera import CameraSetup

        try:
            CameraSetup.load(Path(camera))   # a bad booth camera fails once, not once per person
        except ValueError as error:
            raise BatchInputError(getattr(error, "message", str(error))) from None
    code_root = Path(__file__).resolve().parents[2]
    python = python or sys.executable
    batch = _Batch(out_dir=out_dir, options=options, camera=Path(camera).absolute() if camera else None,
                   calibration=Path(calibration).absolute() if calibration else None, python=python,
                   code_root=code_root, force=force, timeout_s=timeout_s,
                   say=lambda line: None if quiet else progress.line(line))
    batch.versions = versions(python, code_root)

    # The people: a manifest's all at once; one person's own folder; or, from a folder of
    # person folders, each folder as scanned (in watch mode once its files have settled).
    if source.is_file():
        single = people_from_manifest(source, camera=batch.camera, calibration=batch.calibration)
    elif any(p.is_file() and p.stem == "side" for p in source.iterdir()):
        single = [person_from_folder(source, camera=batch.camera, calibration=batch.calibration)]
    else:
        single = None
    pool = _DaskPool(scheduler) if scheduler else _LocalPool(jobs or default_workers())
    try:
        out_dir.mkdir(parents=True, exist_ok=True)   # once the batch can run: no empty folder otherwise
        lock = _lock(out_dir)
    except BaseException:
        pool.close()
        raise
    progress = _Progress(quiet)
    batch.scheduler, batch.workers = pool.name, pool.workers
    batch.started, batch.started_s = _now(), time.perf_counter()

    seen: dict[str, tuple] = {}       # folder -> (signature, since)
    taken: set[str] = set()
    futures: dict = {}                # future -> Person
    last_activity = time.monotonic()
    interrupted = False

    def take(person: Person) -> None:
        nonlocal last_activity
        last_activity = time.monotonic()
        progress.add()
        decision, value = _plan(batch, person)
        if decision == "run":
            batch.entries[person.name] = _entry(batch, person, "queued")
            futures[pool.submit(value)] = person
            return
        batch.entries[person.name] = value
        finish(person, value)

    def finish(person: Person, entry: dict) -> None:
        if entry["status"] == "failed":
            progress.line(f"{person.name}: error: {entry['error']}", error=True)
        counts = {s: sum(1 for p in batch.entries.values() if p["status"] == s) for s in ("done", "skipped", "failed")}
        progress.step(counts)
        write_reports(out_dir, _report(batch))

    def mark_activity() -> None:
        nonlocal last_activity
        last_activity = time.monotonic()

    def scan(now: float) -> list[Person]:
        ready = []
        for folder in person_folders(source, exclude=(out_dir,)):
            if folder.name in taken:
                continue
            signature = scan_signature(folder)
            previous = seen.get(folder.name)
            if previous is None or previous[0] != signature:
                seen[folder.name] = (signature, now)
                if watch:
                    mark_activity()
                if not watch or (settle_s <= 0 and signature):
                    ready.append(folder)
                continue
            if signature and now - previous[1] >= settle_s:   # files there, and none changed for settle_s
                ready.append(folder)
        # In order of arrival (first seen), then by name.
        ready.sort(key=lambda f: (seen[f.name][1], f.name))
        people = []
        for folder in ready:
            taken.add(folder.name)
            people.append(person_from_folder(folder, camera=batch.camera, calibration=batch.calibration))
        return people

    try:
        write_reports(out_dir, _report(batch))
        for person in (single if single is not None else scan(time.monotonic())):
            take(person)
        while True:
            if futures:
                for future in pool.wait(futures, poll_s):
                    person = futures.pop(future)
                    try:
                        outcome = future.result()
                    except Exception as error:   # a bug in the batch code itself: this person's line, with details
                        details = "".join(traceback.format_exception(error))
                        log = out_dir / _job.LOG_FOLDER / f"{person.name}.internal-error.txt"
                        log.parent.mkdir(parents=True, exist_ok=True)
                        log.write_text(details, encoding="utf-8")
                        outcome = {"status": "failed", "error": f"internal error ({type(error).__name__}: {error}); "
                                   f"the details are in {log}.", "seconds": {}}
                    entry = _entry(batch, person, outcome["status"], error=outcome.get("error"),
                                   seconds=outcome.get("seconds"), outcome=outcome)
                    batch.entries[person.name] = entry
                    last_activity = time.monotonic()
                    finish(person, entry)
            elif not watch:
                break
            else:
                time.sleep(poll_s)
            if watch:
                for person in scan(time.monotonic()):
                    take(person)
                if not futures and watch_timeout_s is not None and time.monotonic() - last_activity > watch_timeout_s:
                    break
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        pool.close(cancel=interrupted)
        for entry in batch.entries.values():
            if entry["status"] == "queued":
                entry.update(status="failed", error="not made: the batch was stopped (Ctrl-C)." if interrupted
                             else "not made: the batch stopped on the error above.")
        report = _report(batch)
        write_reports(out_dir, report)
        progress.close()
        lock.close()
        with contextlib.suppress(OSError):
            (out_dir / _job.WORK_FOLDER).rmdir()   # only when empty: nothing else is there
    return report
