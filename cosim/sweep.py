"""Design studies on Dask: parameter grids and Monte Carlo tolerance analysis of the closed loop.

    python -m cosim.sweep STUDY.json --out DIR [--scheduler ADDRESS] [--workers N] [--resume]

Each Dask task runs a batch of closed loops in one `cosim-native batch` process (the native
master, the same code as `cosim-native` and its summary figures). The client alone writes
DIR: every finished batch's rows are appended to DIR/runs.jsonl (flushed to disk) before the
next is taken, so an interrupted study keeps its rows and `--resume` runs only the missing ones;
a run id enters the journal once. At the end DIR gets runs.parquet, runs.csv, summary.md and the
plots. See docs/studies.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import operator
import os
import pathlib
import sys
import time
import uuid

from cosim import contract
from cosim import study as study_mod
from cosim import sweep_task
from cosim.study import Run, Study, StudyError

ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_NATIVE = ROOT / "target" / "release" / "cosim-native"
DEFAULT_PLANT = ROOT / "dist" / "CompliantMechanism.fmu"
DEFAULT_CONTROLLER = ROOT / "dist" / "FeedbackLinearizingController.fmu"
DEFAULT_ACTUATOR = ROOT / "dist" / "ElectromagneticActuator.fmu"
JOURNAL = "runs.jsonl"
META = "study.json"
#: Tries of a batch whose task failed (an exception in the task, or its workers died) before
#: its runs become rows with status TaskFailed.
TRIES = 3


class UsageError(ValueError):
    """A command-line or output-folder mistake: one line, exit status 2."""


# ---------------------------------------------------------------------------------------------
# Rows and the journal
# ---------------------------------------------------------------------------------------------


def _nan(v):
    return float("nan") if v is None else v


def row_of(run: Run, result: dict) -> dict:
    """The flat row of one run: its parameters, then the native master's answer."""
    row: dict = {"id": run.id, "grid_index": run.grid_index, "sample": run.sample}
    row.update(run.values)
    row["status"] = result.get("status", "Invalid")
    for name, v in (result.get("figures") or {}).items():
        row[name] = _nan(v)
    row["max_dwell_end_error_deg"] = _nan(result.get("max_dwell_end_error_deg"))
    for k, d in enumerate(result.get("dwells") or [], start=1):
        row[f"dwell_{k}_angle_deg"] = _nan(d.get("angle_deg"))
        row[f"dwell_{k}_end_error_deg"] = _nan(d.get("error_deg"))
    for name, v in (result.get("limits") or {}).items():
        row[f"limit:{name}"] = _nan(v)
    for key in ("t_end", "steps", "steps_planned", "warnings", "wall_time"):
        row[key] = _nan(result.get(key))
    row["message"] = result.get("message", "")
    row["last_log"] = result.get("last_log", "")
    return row


def _answer(run: Run, text: str) -> dict:
    """The native master's answer line for `run` (answers come in the order of the runs)."""
    try:
        answer = json.loads(text)
    except ValueError:
        return {"status": "Invalid", "message": f"unreadable answer from cosim-native batch: {text[:80]!r}"}
    if not isinstance(answer, dict) or answer.get("id") != run.id:
        return {"status": "Invalid", "message": f"cosim-native batch answered another run: {text[:80]!r}"}
    return answer


def failed_row(run: Run, message: str) -> dict:
    return row_of(run, {"status": "TaskFailed", "message": message})


class Journal:
    """DIR/runs.jsonl: one JSON row per finished run, appended and flushed batch by batch."""

    def __init__(self, path: pathlib.Path):
        self.path = path

    def read(self) -> dict[int, dict]:
        """The rows by id. A last line cut short (the client was killed while writing it) is
        dropped from the file; a run id met twice keeps its first row."""
        rows: dict[int, dict] = {}
        if not self.path.exists():
            return rows
        data = self.path.read_bytes()
        good = 0
        for line in data.splitlines(keepends=True):
            try:
                row = json.loads(line)
                if not line.endswith(b"\n"):
                    raise ValueError("no newline")
            except ValueError:
                if good + len(line) < len(data):
                    raise UsageError(f"{self.path}: a line in the middle is not a JSON row (byte {good}); the journal is damaged") from None
                with open(self.path, "r+b") as f:
                    f.truncate(good)
                break
            good += len(line)
            rows.setdefault(int(row["id"]), row)
        return rows

    def append(self, rows: list[dict]) -> None:
        with open(self.path, "a", encoding="utf-8") as f:
            for row in rows:
                f.write(json.dumps(row, allow_nan=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


# ---------------------------------------------------------------------------------------------
# Progress
# ---------------------------------------------------------------------------------------------


class Progress:
    """`done/total runs, runs/s, failed, ETA` on stderr: one updating line on a terminal, else a
    line per tenth of the study."""

    def __init__(self, total: int, done: int, stream=None):
        self.total, self.done, self.new, self.failed = total, done, 0, 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()
        self.shown = -1

    def line(self) -> str:
        elapsed = time.perf_counter() - self.start
        rate = self.new / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return (f"  {self.done}/{self.total} runs ({pct:.0f} %), {rate:.1f} runs/s, "
                f"{self.failed} not OK, ETA {eta}")

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.new += len(rows)
        self.failed += sum(r["status"] not in ("OK", "Warning") for r in rows)
        tenth = int(10 * self.done / self.total) if self.total else 10
        if self.tty:
            print("\r" + self.line(), end="", file=self.stream, flush=True)
        elif tenth != self.shown:
            self.shown = tenth
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream)


# ---------------------------------------------------------------------------------------------
# The cluster
# ---------------------------------------------------------------------------------------------


def connect(scheduler: str | None, workers: int | None):
    """A Dask client: to the scheduler at `scheduler` (waiting for `workers` workers when
    given), else on a local cluster of `workers` processes of one thread (default: one per
    core). Returns (client, cluster or None)."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, ValueError, TypeError) as e:
            raise UsageError(f"--scheduler {scheduler}: cannot connect: {e}") from None
        if workers:
            try:
                client.wait_for_workers(workers, timeout=120)
            except TimeoutError:
                have = len(client.scheduler_info()["workers"])
                client.close()
                raise UsageError(f"--workers {workers}: the scheduler at {scheduler} has {have} after 120 s") from None
        return client, None
    logging.getLogger("distributed").setLevel(logging.WARNING)  # its scheduler runs in this process
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def batch_size_for(pending: int, workers: int, requested: int | None) -> int:
    """Runs per task: as asked, else enough tasks to keep every worker busy to the end (eight
    per worker) and few enough runs per task (at most 50, about half a second of case2) that a
    lost task costs little."""
    if requested:
        return requested
    return max(1, min(50, math.ceil(pending / (8 * max(1, workers)))))


def run_pending(client, study: Study, runs, journal: Journal, progress: Progress | None, batch_size: int,
                native: str, fmus: tuple[tuple[str, str], ...], ids: list[int] | None = None) -> dict:
    """Runs `runs` (the runs at `ids` among them, default all) on the cluster in batches; every
    finished batch goes into the journal at once. The batches' lines are made as they are
    submitted, a few per worker ahead, so a study of millions of runs holds only those in flight.
    Returns the timing and where the batches ran."""
    import cloudpickle
    from distributed import as_completed

    cloudpickle.register_pickle_by_value(sweep_task)
    function = cloudpickle.dumps(sweep_task.run_batch)
    ids = list(range(len(runs))) if ids is None else ids
    starts = iter(range(0, len(ids), batch_size))
    tag = f"{study.fingerprint()}-{uuid.uuid4().hex[:8]}"
    owner: dict[str, tuple[list[Run], int]] = {}

    def submit(batch: list[Run], attempt: int):
        key = f"cosim-batch-{tag}-{batch[0].id}-{attempt}"
        lines = [json.dumps({"id": r.id, "case": study.case, "set": r.assignments}) for r in batch]
        # The task loads the function from its by-value pickle first, so a worker runs it
        # without this package (Dask pickles a task's function by reference).
        task = (operator.call, (cloudpickle.loads, function), lines, native, fmus)
        fut = client.get({key: task}, key, sync=False)
        owner[fut.key] = (batch, attempt)
        return fut

    def submit_next(done) -> None:
        start = next(starts, None)
        if start is not None:
            done.add(submit([runs[i] for i in ids[start:start + batch_size]], 1))

    workers = len(client.scheduler_info().get("workers", {})) or 1
    written: set[int] = set()
    hosts: dict[str, int] = {}
    t0 = time.perf_counter()
    done = as_completed([])
    for _ in range(max(8, 4 * workers)):
        submit_next(done)
    for fut in done:
        batch, attempt = owner.pop(fut.key)
        if fut.status == "finished":
            answer = fut.result()
            rows = [row_of(r, _answer(r, text)) for r, text in zip(batch, answer["rows"])]
            where = f"{answer['host']}:{answer['pid']}"
            for row in rows:
                row["worker"] = where
            hosts[where] = hosts.get(where, 0) + len(batch)
        else:
            try:
                error = fut.exception()
            except BaseException as e:  # a cancelled task has no exception of its own
                error = e
            if attempt < TRIES:
                done.add(submit(batch, attempt + 1))
                fut.release()
                continue
            reason = f"{type(error).__name__}: {error}".splitlines()[0]
            rows = [failed_row(r, f"task failed {attempt} times: {reason}") for r in batch]
            for row in rows:
                row["worker"] = ""
        fut.release()
        submit_next(done)
        rows = [r for r in rows if r["id"] not in written]
        journal.append(rows)
        written.update(r["id"] for r in rows)
        if progress:
            progress.update(rows)
    return {"seconds": time.perf_counter() - t0, "batches": math.ceil(len(ids) / batch_size),
            "batch_size": batch_size, "processes": hosts}


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------


def _meta(study: Study, runs: int) -> dict:
    return {"fingerprint": study.fingerprint(), "study": str(study.path), "name": study.name,
            "case": str(study.case_path), "runs": runs, "text": study.text}


def prepare(study: Study, out: pathlib.Path, resume: bool) -> Journal:
    """Checks DIR against the study: a new study needs a DIR that holds none, --resume the same
    study; returns the journal."""
    meta_path, journal = out / META, Journal(out / JOURNAL)
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise UsageError(f"--out {out}: {META} cannot be read ({e}); choose another --out") from None
        if not resume:
            raise UsageError(f"--out {out} holds a study already ({meta.get('name')}): --resume continues it, or choose another --out")
        if meta.get("fingerprint") != study.fingerprint():
            raise UsageError(f"--resume: {out} holds another study ({meta.get('study')}, fingerprint {meta.get('fingerprint')}, "
                             f"this one {study.fingerprint()}): the study, its case or the FMUs' parameters changed")
    elif journal.path.exists():
        raise UsageError(f"--out {out}: {JOURNAL} without {META}; choose another --out")
    return journal


def claim(study: Study, out: pathlib.Path) -> None:
    """Marks DIR as the study's (once the study can run: a failed connection leaves DIR free)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / META).write_text(json.dumps(_meta(study, study.runs), indent=2) + "\n", encoding="utf-8")


def fmus_of(study: Study, plant: str | pathlib.Path, controller: str | pathlib.Path,
            actuator: str | pathlib.Path) -> tuple[tuple[str, str], ...]:
    """The (role, absolute path) of each FMU the study's runs load: the actuator only when its case
    has an actuator section."""
    paths = {"plant": plant, "controller": controller, contract.ACTUATOR: actuator}
    return tuple((role, str(pathlib.Path(paths[role]).resolve())) for role in study.parameters)


def preflight(study: Study, run: Run, native: str, fmus: tuple[tuple[str, str], ...]) -> None:
    """Runs one of the study's runs here, before any cluster: a case or value the native master
    cannot set up (an unknown name in the case file, a wrong type) is refused now, in one line."""
    answer = sweep_task.run_lines([json.dumps({"id": run.id, "case": study.case, "set": run.assignments})],
                                  native, fmus)
    sweep_task.forget(native, fmus)  # the workers run the rest
    result = _answer(run, answer["rows"][0])
    if result.get("status") == "Invalid":
        raise UsageError(f"{study.path}: run {run.id} cannot be set up: {result.get('message')}")


def run_study(study: Study, out: pathlib.Path, *, scheduler: str | None = None, workers: int | None = None,
              resume: bool = False, batch_size: int | None = None, native: str | pathlib.Path = DEFAULT_NATIVE,
              plant: str | pathlib.Path = DEFAULT_PLANT, controller: str | pathlib.Path = DEFAULT_CONTROLLER,
              actuator: str | pathlib.Path = DEFAULT_ACTUATOR, progress: bool = True, report: bool = True) -> dict:
    """Runs the study's missing runs and writes DIR's tables, summary and plots; returns what
    happened (runs, skipped, timing)."""
    native = pathlib.Path(native).resolve()
    if not native.exists():
        raise UsageError(f"{native} is missing: run ./build_fmu.sh (it builds cosim-native) or give --native")
    out = pathlib.Path(out)
    journal = prepare(study, out, resume)
    runs = study_mod.plan(study)
    kept = journal.read()
    stray = {i for i in kept if not 0 <= i < len(runs)}
    if stray:
        raise UsageError(f"--resume: {out}/{JOURNAL} has run ids the study does not ({min(stray)}...)")
    pending = [i for i in range(len(runs)) if i not in kept]
    del kept
    info = {"runs": len(runs), "skipped": len(runs) - len(pending), "ran": len(pending), "seconds": 0.0, "workers": 0}

    def banner():
        if progress:
            print(f"study {study.name}: {study.runs} runs ({study.grid_points} grid points x {study.samples} samples), "
                  f"{len(runs) - len(pending)} already in {out}; {info['workers']} workers", file=sys.stderr)

    if not pending:
        claim(study, out)
        banner()
    else:
        fmus = fmus_of(study, plant, controller, actuator)
        preflight(study, runs[pending[0]], str(native), fmus)
        client, cluster = connect(scheduler, workers)
        try:
            n_workers = len(client.scheduler_info()["workers"]) or 1
            info["workers"] = n_workers
            claim(study, out)
            banner()
            bar = Progress(len(runs), len(runs) - len(pending)) if progress else None
            try:
                info.update(run_pending(client, study, runs, journal, bar,
                                        batch_size_for(len(pending), n_workers, batch_size),
                                        str(native), fmus, ids=pending))
            finally:
                if bar:
                    bar.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    rows = journal.read()
    missing = [i for i in range(len(runs)) if i not in rows]
    if missing:
        raise RuntimeError(f"{len(missing)} runs have no row (first id {missing[0]}); --resume runs them")
    from cosim import study_report

    table = study_report.write_tables(study, [rows[i] for i in range(len(runs))], out)
    if report:
        study_report.write_summary(study, table, out, info)
    info["statuses"] = table["status"].value_counts().to_dict()
    return info


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2
        print(f"{self.prog}: {message} (see --help)", file=sys.stderr)
        sys.exit(2)


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(prog="python -m cosim.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="the study file (JSON)")
    ap.add_argument("--out", required=True, help="output folder: runs.parquet, runs.csv, summary.md, plots, runs.jsonl")
    ap.add_argument("--scheduler", help="a Dask scheduler's address (tcp://host:8786); default: a local cluster")
    ap.add_argument("--workers", type=int, help="local cluster: worker processes (default: one per core); "
                    "with --scheduler: wait for this many workers")
    ap.add_argument("--resume", action="store_true", help="keep the rows already in --out and run the others")
    ap.add_argument("--batch-size", type=int, help="runs per Dask task (default: about 8 tasks per worker, at most 50 runs)")
    ap.add_argument("--plant", default=str(DEFAULT_PLANT), help="plant FMU (default: dist/CompliantMechanism.fmu)")
    ap.add_argument("--controller", default=str(DEFAULT_CONTROLLER), help="controller FMU")
    ap.add_argument("--actuator", default=str(DEFAULT_ACTUATOR),
                    help="actuator FMU, for a case with an actuator section (default: dist/ElectromagneticActuator.fmu)")
    ap.add_argument("--native", default=str(DEFAULT_NATIVE), help="the cosim-native binary (default: target/release/cosim-native)")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    ap.add_argument("--debug", action="store_true", help="a traceback for every error")
    args = ap.parse_args(argv)
    try:
        for flag, value in (("--workers", args.workers), ("--batch-size", args.batch_size)):
            if value is not None and value < 1:
                raise UsageError(f"{flag}: {value} must be >= 1")
        for flag, path in (("--plant", args.plant), ("--controller", args.controller)):
            if not pathlib.Path(path).exists():
                raise UsageError(f"{flag}: {path} is missing (./build_fmu.sh builds the FMUs into dist/)")
        study = study_mod.load(args.study, args.plant, args.controller, args.actuator)
        info = run_study(study, pathlib.Path(args.out), scheduler=args.scheduler, workers=args.workers,
                         resume=args.resume, batch_size=args.batch_size, native=args.native,
                         plant=args.plant, controller=args.controller, actuator=args.actuator,
                         progress=not args.quiet)
    except (StudyError, UsageError) as e:
        if args.debug:
            raise
        print(f"{ap.prog}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\n{ap.prog}: interrupted; the finished rows are in {args.out}/{JOURNAL}, --resume runs the others",
              file=sys.stderr)
        return 130
    except Exception as e:  # not the user's mistake: still one line unless --debug
        if args.debug:
            raise
        print(f"{ap.prog}: {type(e).__name__}: {e} (--debug shows the traceback)", file=sys.stderr)
        return 1
    statuses = ", ".join(f"{n} {s}" for s, n in sorted(info["statuses"].items()))
    plural = "s" if info["workers"] != 1 else ""
    rate = f", {info['ran'] / info['seconds']:.1f} runs/s on {info['workers']} worker{plural}" if info["ran"] else ""
    print(f"{study.name}: {info['runs']} rows ({statuses}); ran {info['ran']}, kept {info['skipped']}{rate}; "
          f"wrote {args.out}/runs.parquet, runs.csv, summary.md")
    return 1 if "TaskFailed" in info["statuses"] else 0


if __name__ == "__main__":
    sys.exit(main())
