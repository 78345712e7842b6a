"""The experiment grid: Experiment I (section 5.1) repeated over methods x J x trials.

An experiment TOML has an ``[experiment]`` table (methods, J values, trials, seeds), optional
``[rescam]`` overrides of a :class:`~rescam.config.RescamConfig`, an optional ``[language]``
:class:`~rescam.scenes.simulate.SimulationSpec`, and optional ``[[conditions]]``: named settings
(each with its own ``language`` and ``rescam`` overrides) that the grid repeats, e.g. Appendix B's
distance means x MH lengths (``configs/appendixB.toml``). :func:`run_grid` runs every pending cell
(condition, method, J, trial) with :func:`rescam.trial.run_trial`, locally or on Dask, and writes
to DIR::

    trials.jsonl     one row per finished trial, appended (flush + fsync) the moment it finishes
    failures.jsonl   method, n_candidates, trial, seed, error, traceback of each failed trial
    experiment.toml  the experiment actually run (config file merged into [rescam])
    table.csv        every finished row, sorted by method order, J, trial (lists/dicts as JSON)
    progress.json    done / failed / total, elapsed seconds

A rerun resumes: finished cells are skipped, failed ones retried. See docs/experiments.md.
"""

from __future__ import annotations

import faulthandler
import importlib
import json
import math
import multiprocessing
import os
import threading
import time
import tomllib
import traceback
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing, contextmanager, nullcontext
from pathlib import Path
from typing import Annotated, Any, Callable, Iterator, Literal, NamedTuple

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from pydantic_core import PydanticCustomError
from tqdm import tqdm

from rescam.config import ConfigError, RescamConfig, _format_error
from rescam.inference.iterative import METHODS
from rescam.scenes.simulate import SimulationSpec
from rescam.trial import ROW_KEYS, run_trial, trial_scenes, trial_seed

__all__ = ["ExperimentConfig", "ExperimentTable", "Cell", "load_experiment", "experiment_from_dict",
           "experiment_to_toml", "cells", "run_grid", "read_rows", "write_table", "TRIAL_FN_ENV"]

TRIALS, FAILURES, EXPERIMENT, TABLE, PROGRESS = (
    "trials.jsonl", "failures.jsonl", "experiment.toml", "table.csv", "progress.json")

#: Trials a local worker process runs before it is replaced (bounds its memory, see _new_pool).
TASKS_PER_WORKER = 16

#: Testing hook: ``module:function`` of a cheap trial function used when ``trial_fn`` is not given.
TRIAL_FN_ENV = "RESCAM_GRID_TRIAL_FN"

MethodName = Literal[tuple(METHODS)]  # type: ignore[valid-type]


def _unique(values: list) -> list:
    dupes = sorted({v for v in values if values.count(v) > 1})
    if dupes:
        raise PydanticCustomError("duplicate", "duplicate values {dupes}", {"dupes": dupes})
    return values


class ExperimentTable(BaseModel):
    """The ``[experiment]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
    name: str
    methods: list[MethodName] = Field(min_length=1)
    candidates: list[Annotated[int, Field(ge=1)]] = Field(min_length=1)   # J values
    trials: Annotated[int, Field(ge=1)]
    # trial indices first_trial .. first_trial + trials - 1: a trial's seeds derive from its index,
    # so a grid of first_trial = 10 reruns (or extends) trials 10-19 of a grid of the same base seed
    first_trial: Annotated[int, Field(ge=0)] = 0
    base_seed: Annotated[int, Field(ge=0)] = 0
    per_concept: Annotated[int, Field(ge=1)] | None = None            # None: the language's
    # a [[conditions]] name: `rescam report` pairs every other condition with it, trial by trial
    baseline: str | None = None

    _no_duplicates = field_validator("methods", "candidates")(_unique)


class Condition(BaseModel):
    """One ``[[conditions]]`` entry: a name and overrides merged into ``[language]`` / ``[rescam]``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(min_length=1)
    language: dict[str, Any] = {}
    rescam: dict[str, Any] = {}


class ExperimentConfig(BaseModel):
    """A whole experiment file: ``[experiment]``, ``[rescam]`` (merged config), ``[language]``,
    ``[[conditions]]``."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    experiment: ExperimentTable
    rescam: RescamConfig = RescamConfig()
    language: SimulationSpec | None = None    # None: Experiment I (Tables 4-6)
    conditions: list[Condition] = []          # none: one unnamed condition, the settings above

    @field_validator("conditions")
    @classmethod
    def _distinct_names(cls, value: list[Condition]) -> list[Condition]:
        _unique([c.name for c in value])
        return value

    def settings(self, condition: str = "") -> tuple[RescamConfig, SimulationSpec | None]:
        """The config and language of one condition (``""``: the experiment without conditions).

        The name must be one of the grid's cells: ``""`` in a config with conditions would give
        settings that no row of the grid was run with (the base settings), so it is refused."""
        names = [c.name for c in self.conditions]
        if condition not in (names or [""]):
            given = f"{condition!r} is not one of its conditions" if condition else "no condition was given"
            raise ValueError(f"condition: {given}; experiment {self.experiment.name!r} has "
                             + (", ".join(names) if names else "no conditions (give none)"))
        if not condition:
            return self.rescam, self.language
        cond = self.conditions[names.index(condition)]
        cfg = RescamConfig.model_validate(_merge(self.rescam.model_dump(), cond.rescam))
        base = (self.language or _experiment1()).model_dump()
        lang = SimulationSpec.model_validate(_merge(base, cond.language)) if cond.language else self.language
        return cfg, lang


def _experiment1() -> SimulationSpec:
    from rescam.scenes.simulate import EXPERIMENT1

    return EXPERIMENT1


class Cell(NamedTuple):
    """One trial of the grid; also the key of its row (``condition`` is ``""`` without conditions)."""

    method: str
    n_candidates: int
    trial: int
    condition: str = ""


# --- loading and writing the experiment --------------------------------------------------------

def _read_toml(path: Path, source: str) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{source}: file not found: {path}") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{source}: invalid TOML: {err}") from None


def _merge(base: Any, over: Any) -> Any:
    """``over`` on top of ``base``, table by table."""
    if not (isinstance(base, dict) and isinstance(over, dict)):
        return over
    return {**base, **{k: _merge(base[k], v) if k in base else v for k, v in over.items()}}


def experiment_from_dict(data: dict, source: str = "experiment") -> ExperimentConfig:
    """Validate a parsed experiment file; errors are one line naming the key."""
    try:
        exp = ExperimentConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_error(err, source).replace("Value error, ", "")) from None
    for i, cond in enumerate(exp.conditions):     # each condition's merged settings must validate too
        try:
            exp.settings(cond.name)
        except ValidationError as err:
            raise ConfigError(_format_error(err, f"{source}: conditions[{i}] ({cond.name})")
                              .replace("Value error, ", "")) from None
    names = [c.name for c in exp.conditions]
    if exp.experiment.baseline is not None and exp.experiment.baseline not in names:
        raise ConfigError(f"{source}: experiment.baseline: {exp.experiment.baseline!r} is not one of the "
                          f"[[conditions]] ({', '.join(map(repr, names)) or 'there are none'})")
    return exp


def load_experiment(path: str | Path) -> ExperimentConfig:
    """Load an experiment TOML. Two keys of ``[experiment]`` name other files, relative to it:
    ``config``, the base of ``[rescam]``, and ``language``, an experiment file whose ``[language]``
    is the base of this one's (so a comparison config says only what it changes)."""
    path = Path(path)
    return _experiment_from_data(_read_toml(path, str(path)), path)


class CellInputs(NamedTuple):
    """What the grid gives Algorithm 1 for one cell (see :func:`cell_inputs`)."""
    cfg: RescamConfig
    spec: SimulationSpec            # the language of the scenes
    scenes: Any                     # rescam.scenes.SceneSet
    data_seed: int                  # the simulated recognizer's lattices
    seed: int                       # the segmenter's and the kernel's


def cell_inputs(config: str | Path, condition: str, method: str, n_candidates: int, trial: int) -> CellInputs:
    """The settings, scenes and seeds of one cell of an experiment config: what its grid row was
    computed from, for scripts that rerun a cell their own way (``experiments/list_selection.py``,
    ``fragment_posterior.py --cell``, ...)."""
    exp = load_experiment(config)
    cfg, language = exp.settings(condition)
    spec, scenes, dseed, seed = trial_scenes(method, n_candidates, trial, exp.experiment.base_seed, language,
                                             exp.experiment.per_concept)
    return CellInputs(cfg, spec, scenes, dseed, seed)


def _experiment_from_data(data: dict, path: Path) -> ExperimentConfig:
    """:func:`load_experiment` of the already-read TOML ``data`` of ``path``."""
    table = data.get("experiment")
    if isinstance(table, dict) and "config" in table:
        table = dict(table)
        base = table.pop("config")
        if not isinstance(base, str):
            raise ConfigError(f"{path}: experiment.config: must be the path of a config TOML, got {base!r}")
        base_cfg = _read_toml(path.parent / base, f"{path}: experiment.config")
        data = {**data, "experiment": table, "rescam": _merge(base_cfg, data.get("rescam", {}))}
    if isinstance(table, dict) and "language" in table:
        table = dict(table)
        data = {**data, "experiment": table, "language": _base_language(path, table.pop("language"), data)}
    return experiment_from_dict(data, str(path))


def _base_language(path: Path, ref: Any, data: dict) -> dict:
    """``experiment.language``: the ``[language]`` of the experiment file ``ref`` names, with this
    file's own ``[language]`` keys (if any) on top."""
    source = f"{path}: experiment.language"
    if not isinstance(ref, str):
        raise ConfigError(f"{source}: must be the path of an experiment TOML, got {ref!r}")
    other = path.parent / ref
    if other.resolve() == path.resolve():
        raise ConfigError(f"{source}: names this file itself")
    other_data = _read_toml(other, source)
    other_table = other_data.get("experiment")
    if isinstance(other_table, dict) and "language" in other_table:
        raise ConfigError(f"{source}: {other} takes its language from another file; name that file instead")
    base = other_data.get("language")
    if not isinstance(base, dict):
        raise ConfigError(f"{source}: {other} has no [language] table")
    return _merge(base, data.get("language", {}))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan" if v != v else "inf" if v > 0 else "-inf"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return str(v)


def _toml_tables(node: dict, prefix: str) -> list[str]:
    scalars = {k: v for k, v in node.items() if not isinstance(v, dict)}
    lines = [f"[{prefix}]", *(f"{k} = {_toml_value(v)}" for k, v in scalars.items()), ""] if scalars else []
    for k, v in node.items():
        if isinstance(v, dict):
            lines += _toml_tables(v, f"{prefix}.{k}" if prefix else k)
    return lines


def experiment_to_toml(exp: ExperimentConfig) -> str:
    """The experiment as TOML that :func:`load_experiment` reads back to an equal experiment."""
    head = "# The experiment actually run (rescam experiment); its config file is merged into [rescam].\n"
    data = exp.model_dump(mode="json", exclude_none=True)
    conditions = data.pop("conditions", [])
    lines = _toml_tables(data, "")
    for cond in conditions:                   # an array of tables, each entry on one line
        lines += ["[[conditions]]", *(f"{k} = {_toml_value(v)}" for k, v in cond.items()), ""]
    return head + "\n".join(lines)


def _with_trials(exp: ExperimentConfig, trials: int) -> ExperimentConfig:
    data = exp.model_dump(exclude_none=True)
    data["experiment"]["trials"] = trials
    return experiment_from_dict(data, "trials override")


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys where two nested dicts differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(a.keys() | b.keys()) for d in _differences(a.get(k), b.get(k), f"{prefix}{k}.")]
    return [] if a == b else [prefix.rstrip(".")]


def _check_stored(out: Path, exp: ExperimentConfig, force: bool) -> None:
    """Refuse to mix results of different experiments unless ``force``; ``trials`` may differ, and
    ``baseline``, which only the report reads."""
    path = out / EXPERIMENT
    if force or not path.exists():
        return
    raw = _read_toml(path, str(path))
    stored, new = (e.model_dump(mode="json") for e in (_experiment_from_data(raw, path), exp))
    for table in (stored["experiment"], new["experiment"]):
        del table["trials"], table["baseline"]
    diff = _differences(stored, new)
    if diff:
        raise ConfigError(f"{path}: the results in {out} come from another experiment (it differs in "
                          f"{', '.join(diff)}); use another output directory, or --force to run there anyway")
    # A key the stored file lacks was added to the config after these results were written: loading
    # filled in today's default, so the comparison above cannot tell whether the stored rows ran with it
    unset = _unset(new["rescam"], raw.get("rescam", {}), "rescam.")
    if unset:
        warnings.warn(f"{path} has no value for {', '.join(unset)} (keys added after these results were "
                      f"written); cells still to run use these defaults, which may not be what the stored rows "
                      f"ran with. Write the value that was run into {path} to make this explicit", stacklevel=3)


def _unset(full: dict, raw: dict, prefix: str) -> list[str]:
    """``key = value`` for each (dotted) key of ``full`` that the raw table ``raw`` does not have
    (except the unset ones, None)."""
    out = []
    for k, v in full.items():
        if v is None:           # unset: TOML has no null, so a file never holds it
            continue
        if k not in raw:
            out.append(f"{prefix}{k} = {json.dumps(v)}")
        elif isinstance(v, dict) and isinstance(raw[k], dict):
            out += _unset(v, raw[k], f"{prefix}{k}.")
    return out


# --- cells and rows ----------------------------------------------------------------------------

def cells(exp: ExperimentConfig) -> list[Cell]:
    """Every cell in run order: J as given, then trial, then condition, then method (early
    results span methods and conditions)."""
    e = exp.experiment
    conds = [c.name for c in exp.conditions] or [""]
    trials = range(e.first_trial, e.first_trial + e.trials)
    return [Cell(m, j, t, c) for j in e.candidates for t in trials for c in conds for m in e.methods]


def _key(row: dict) -> Cell:
    return Cell(row["method"], int(row["n_candidates"]), int(row["trial"]), row.get("condition") or "")


def _parse(line: bytes | str) -> dict | None:
    try:
        row = json.loads(line)
    except ValueError:
        return None
    return row if isinstance(row, dict) else None


def read_rows(out: str | Path) -> list[dict]:
    """The rows of ``DIR/trials.jsonl``; a cut (malformed) last line is dropped."""
    path = Path(out) / TRIALS
    lines = [(n, line) for n, line in enumerate(path.read_text().splitlines(), 1) if line.strip()] \
        if path.exists() else []
    rows = []
    for i, (n, line) in enumerate(lines):
        row = _parse(line)
        if row is None and i < len(lines) - 1:
            raise ValueError(f"{path}:{n}: malformed row (only the last line may be cut)")
        if row is not None:
            rows.append(row)
    return rows


def _repair(path: Path) -> None:
    """Cut a malformed last line of ``trials.jsonl`` off, so appends start on a fresh line."""
    if not path.exists():
        return
    data = path.read_bytes()
    body = data.rstrip(b"\n")
    start = body.rfind(b"\n") + 1
    with open(path, "r+b") as f:
        if body[start:] and _parse(body[start:]) is None:
            f.truncate(start)
        elif data and not data.endswith(b"\n"):
            f.seek(0, os.SEEK_END)
            f.write(b"\n")
        f.flush()
        os.fsync(f.fileno())


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_table(out: str | Path) -> pd.DataFrame:
    """Write ``DIR/table.csv`` (rows by method order of ``experiment.toml``, J, trial) and return it.

    Columns are :data:`~rescam.trial.ROW_KEYS` then any others, sorted; list and dict values are
    JSON in the CSV and Python objects in the returned frame."""
    out = Path(out)
    exp_path = out / EXPERIMENT
    order = load_experiment(exp_path).experiment.methods if exp_path.exists() else []
    rank = {m: i for i, m in enumerate(order)}
    rows = {_key(r): r for r in read_rows(out)}
    rows = [rows[k] for k in sorted(rows, key=lambda c: (c.condition, rank.get(c.method, len(rank)), c.method,
                                                           c.n_candidates, c.trial))]
    columns = list(ROW_KEYS) + sorted({k for r in rows for k in r} - set(ROW_KEYS))
    encoded = [{k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in r.items()} for r in rows]
    _write_atomic(out / TABLE, pd.DataFrame(encoded, columns=columns).to_csv(index=False))
    return pd.DataFrame(rows, columns=columns)


# --- running -----------------------------------------------------------------------------------

TrialFn = Callable[..., dict]


def _trial_fn_from_env() -> TrialFn | None:
    spec = os.environ.get(TRIAL_FN_ENV)
    if not spec:
        return None
    module, _, name = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as err:
        raise ValueError(f"{TRIAL_FN_ENV}: cannot load {spec!r} (expected module:function): {err}") from None


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: a daemon thread ends this worker as soon as its parent is gone (SIGKILL too).
    A worker that dies of a fatal signal writes its Python traceback to stderr (faulthandler)."""
    faulthandler.enable()
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


Jobs = list[tuple[Cell, dict]]


def _in_process(fn: TrialFn, jobs: Jobs) -> Iterator[tuple[Cell, Future]]:
    for cell, kwargs in jobs:
        fut: Future = Future()
        try:
            fut.set_result(fn(**kwargs))
        except Exception as err:  # noqa: BLE001 (recorded in failures.jsonl)
            fut.set_exception(err)
        yield cell, fut


def _new_pool(workers: int) -> ProcessPoolExecutor:
    # workers are replaced after TASKS_PER_WORKER trials, as a backstop: every MCMC.run (TRUEWORDS)
    # leaves a compiled program in JAX's caches (fit._bound_memory_maps clears them past a limit).
    # Algorithm 1's fits go through fit.run_chains, traced once per shape per process, so a worker
    # that lives longer reuses those traces: replacing it every few trials cost a new trace and a
    # cache load per shape (about 2 s each, several shapes per trial)
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),),
                               max_tasks_per_child=TASKS_PER_WORKER)


def _local_pool(fn: TrialFn, jobs: Jobs, workers: int) -> Iterator[tuple[Cell, Future]]:
    """At most ``workers`` trials in flight; if a worker dies (the pool breaks), only the trials in
    flight fail and a fresh pool takes the rest."""
    todo, running, pool = list(reversed(jobs)), {}, None
    try:
        while todo or running:
            if pool is None:
                pool = _new_pool(workers)
            while todo and len(running) < workers:
                cell, kwargs = todo.pop()
                try:
                    running[pool.submit(fn, **kwargs)] = (cell, pool)
                except BrokenProcessPool:  # a worker died since the last wait: this pool takes no more work
                    todo.append((cell, kwargs))    # never started: it goes to the fresh pool
                    pool.shutdown(cancel_futures=True)
                    pool = _new_pool(workers)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                cell, owner = running.pop(fut)
                broken |= owner is pool and isinstance(fut.exception(), BrokenProcessPool)
                yield cell, fut
            if broken:
                pool.shutdown(cancel_futures=True)
                pool = None
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


@contextmanager
def _dask_client(scheduler: Any) -> Iterator[Any]:
    """A ``distributed.Client`` for an address, a cluster or a client (closed after if made here)."""
    from distributed import Client

    if isinstance(scheduler, Client):
        yield scheduler
        return
    try:
        client = Client(scheduler)
    except OSError as err:
        raise ValueError(f"scheduler: cannot connect to {scheduler!r}: {err}") from None
    with client:
        yield client


def _dask(fn: TrialFn, jobs: Jobs, client: Any) -> Iterator[tuple[Cell, Any]]:
    from distributed import as_completed as dask_completed

    futures = [client.submit(fn, **kwargs, pure=False) for _, kwargs in jobs]
    by_key = {fut.key: cell for fut, (cell, _) in zip(futures, jobs)}
    try:
        for fut in dask_completed(futures):
            yield by_key[fut.key], fut
    finally:
        client.cancel(futures)


class _Recorder:
    """Appends rows and failures as they come (flush + fsync), updates progress.json and the bar."""

    def __init__(self, out: Path, exp: ExperimentConfig, done: int, pending: int, show: bool):
        self.out, self.base_seed = out, exp.experiment.base_seed
        self.done, self.failed, self.total = done, 0, done + pending
        self.start = time.perf_counter()
        self.rows = open(out / TRIALS, "a", encoding="utf-8")
        self.failures = open(out / FAILURES, "a", encoding="utf-8")
        self.bar = tqdm(total=pending, desc=exp.experiment.name, unit="trial", disable=not show)
        self._progress()
        self.bar.refresh()

    def add(self, cell: Cell, fut: Any) -> None:
        try:
            row = fut.result()
            if isinstance(row, dict) and cell.condition:
                row = {**row, "condition": cell.condition}
            if not isinstance(row, dict) or _key(row) != cell:
                raise ValueError(f"the trial function returned something other than the row of {cell}")
            line = json.dumps(row)
        except Exception as err:  # noqa: BLE001 (a failed trial is recorded, then retried on a rerun)
            self.failed += 1
            _append(self.failures, json.dumps({
                **cell._asdict(), "seed": trial_seed(self.base_seed, *cell[:3]),
                "error": f"{type(err).__name__}: {err}", "traceback": "".join(traceback.format_exception(err))}))
        else:
            self.done += 1
            _append(self.rows, line)
        self._progress()
        self.bar.update(1)

    def _progress(self) -> None:
        self.bar.set_postfix_str(f"done {self.done}/{self.total}, failed {self.failed}", refresh=False)
        _write_atomic(self.out / PROGRESS, json.dumps({
            "done": self.done, "failed": self.failed, "total": self.total,
            "elapsed": round(time.perf_counter() - self.start, 3)}, indent=2))

    def close(self) -> None:
        self.bar.close()
        self.rows.close()
        self.failures.close()


def _append(f, line: str) -> None:
    f.write(line + "\n")
    f.flush()
    os.fsync(f.fileno())


def _jobs(exp: ExperimentConfig, pending: list[Cell]) -> Jobs:
    """Keyword arguments of the trial function per cell; a condition's settings replace the
    experiment's. Seeds do not depend on the condition: every condition of a (J, trial) sees the
    same random streams (a paired design across conditions too)."""
    settings = {name: exp.settings(name) for name in {c.condition for c in pending}}
    jobs = []
    for c in pending:
        cfg, lang = settings[c.condition]
        jobs.append((c, {"method": c.method, "n_candidates": c.n_candidates, "trial": c.trial,
                         "base_seed": exp.experiment.base_seed, "config": cfg.model_dump(),
                         "language": None if lang is None else lang.model_dump(),
                         "per_concept": exp.experiment.per_concept}))
    return jobs


def _prepare(out: Path, exp: ExperimentConfig, force: bool, selected: list[Cell]) -> Jobs:
    """Check and write ``experiment.toml``, repair ``trials.jsonl``; the jobs of the unfinished
    ``selected`` cells."""
    out.mkdir(parents=True, exist_ok=True)
    _check_stored(out, exp, force)
    _write_atomic(out / EXPERIMENT, experiment_to_toml(exp))
    _repair(out / TRIALS)
    finished = {_key(r) for r in read_rows(out)}
    return _jobs(exp, [c for c in selected if c not in finished])


def select_cells(exp: ExperimentConfig, methods=None, candidates=None, conditions=None) -> list[Cell]:
    """The cells of a sub-grid (``methods``, ``candidates`` and ``conditions`` must be part of the
    experiment)."""
    e = exp.experiment
    for name, chosen, allowed in (("methods", methods, e.methods), ("candidates", candidates, e.candidates),
                                  ("conditions", conditions, [c.name for c in exp.conditions])):
        extra = [x for x in (chosen or ()) if x not in allowed]
        if extra:
            raise ValueError(f"{name}: {extra} not in the experiment's {name} {allowed}")
    return [c for c in cells(exp) if (not methods or c.method in methods)
            and (not candidates or c.n_candidates in candidates) and (not conditions or c.condition in conditions)]


def _outcomes(fn: TrialFn, jobs: Jobs, workers: int | None, client: Any) -> Iterator[tuple[Cell, Any]]:
    """(cell, finished future) pairs from Dask, a spawn pool, or this process (one worker)."""
    if not jobs:
        return iter(())
    if client is not None:
        return _dask(fn, jobs, client)
    workers = min(workers or os.cpu_count() or 1, len(jobs))
    return _in_process(fn, jobs) if workers == 1 else _local_pool(fn, jobs, workers)


def run_grid(experiment: ExperimentConfig | str | Path, out: str | Path, *, trials: int | None = None,
             workers: int | None = None, scheduler: Any = None, progress: bool = True, force: bool = False,
             trial_fn: TrialFn | None = None, methods=None, candidates=None, conditions=None) -> pd.DataFrame:
    """Run every unfinished cell of the grid into ``out``; return the table (see the module docstring).

    ``trials`` overrides ``experiment.trials``; ``workers`` (default: one per CPU; 1 runs in this
    process) are local spawn processes; ``scheduler`` (a Dask address, ``Client`` or cluster) runs
    on Dask instead. ``trial_fn`` (default: $RESCAM_GRID_TRIAL_FN, else :func:`run_trial`) must be a
    picklable top-level function with the signature of :func:`run_trial`. ``methods`` / ``candidates``
    / ``conditions`` run only that sub-grid (results go to the same rows; the rest stays to do)."""
    exp = experiment if isinstance(experiment, ExperimentConfig) else load_experiment(experiment)
    if trials is not None:
        exp = _with_trials(exp, trials)
    if scheduler is not None and workers is not None:
        raise ValueError("workers: local workers and a Dask scheduler exclude each other; give one")
    if workers is not None and workers < 1:
        raise ValueError(f"workers: must be >= 1, got {workers}")
    fn = trial_fn or _trial_fn_from_env() or run_trial
    out = Path(out)
    with nullcontext() if scheduler is None else _dask_client(scheduler) as client:
        selected = select_cells(exp, methods, candidates, conditions)
        jobs = _prepare(out, exp, force, selected)
        with closing(_Recorder(out, exp, len(selected) - len(jobs), len(jobs), progress)) as rec:
            for cell, fut in _outcomes(fn, jobs, workers, client):
                rec.add(cell, fut)
    return write_table(out)
