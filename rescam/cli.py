"""The ``rescam`` command line (typer). ``rescam --help`` lists the subcommands."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

# rich_markup_mode=None: help texts name TOML tables ("[experiment]", "[[conditions]]"), which rich
# markup would swallow as tags.
app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="ReSCAM: learn relative spatial concepts and their words from utterances.")

# Errors a user can fix: printed as one line, exit code 2, nothing written.
_USER_ERRORS: tuple[type[Exception], ...] = (ValueError, FileNotFoundError)


def _fail(err: Exception) -> None:
    typer.echo(f"error: {err}", err=True)
    raise typer.Exit(2)


@app.command()
def simulate(
    experiment: int = typer.Option(1, help="1: Experiment I (section 5.1); 2: Experiment II (section 6.1)."),
    candidates: int = typer.Option(3, help="J, the number of candidate reference objects per scene."),
    seed: int = typer.Option(0, help="Random seed; the same seed writes the same file."),
    out: Path = typer.Option(..., help="Scene file to write (rescam-scenes/1 JSON)."),
    distance_mean: Optional[float] = typer.Option(
        None, help="Mean distance to the reference object in metres (default: Table 4's 1.0; Appendix B "
                   "varies it from 1 to 10)."),
):
    """Write a simulated data set (Tables 4-7, Fig. 7) in the rescam-scenes/1 format."""
    _simulate(experiment, candidates, seed, out, distance_mean)


def _simulate(experiment: int, candidates: int, seed: int, out: Path, distance_mean: float | None) -> None:
    """``rescam simulate`` as a plain function (``demo`` calls it: a Typer command called as a
    function gets Typer's ``OptionInfo`` for every argument left out)."""
    from rescam.scenes import save_scenes
    from rescam.scenes.simulate import EXPERIMENT1, EXPERIMENT2, simulate as simulate_scenes

    try:
        if candidates < 1:
            raise ValueError(f"--candidates: must be >= 1, got {candidates}")
        if experiment not in (1, 2):
            raise ValueError(f"--experiment: must be 1 or 2, got {experiment}")
        spec = EXPERIMENT1 if experiment == 1 else EXPERIMENT2
        if distance_mean is not None:
            if not math.isfinite(distance_mean) or distance_mean <= 0:
                raise ValueError(f"--distance-mean: must be a finite number > 0, got {distance_mean}")
            spec = spec.model_copy(update={"distance_mean": float(distance_mean)})
        scenes = simulate_scenes(spec, candidates, seed)
    except _USER_ERRORS as err:
        _fail(err)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_scenes(scenes, out)
    typer.echo(f"wrote {len(scenes.scenes)} scenes with J={candidates} to {out}")


@app.command()
def learn(
    data: Path = typer.Option(..., help="Scene file (rescam-scenes/1 JSON)."),
    method: str = typer.Option("truewords", help="Method of Table 9: baseline, mi, clm, rescam (Algorithm 1) "
                                                 "or truewords (the transcripts are the words); or rescam+o "
                                                 "(Algorithm 1 with object words, section 4)."),
    out: Path = typer.Option(..., help="Run directory to write (metrics.json, posterior.nc, ...)."),
    config: Optional[Path] = typer.Option(None, help="TOML config (default: the paper's settings)."),
    seed: Optional[int] = typer.Option(None, help="Random seed (default: inference.seed of the config)."),
    chains: Optional[int] = typer.Option(None, help="Number of vectorised chains (default: config)."),
    objects: bool = typer.Option(False, "--objects", help="With truewords: learn with the ReSCAM+O model "
                                                          "(object words and categories too, section 4)."),
):
    """Learn concepts, words and reference objects; write metrics, posterior, diagnostics, figure."""
    _learn(data, method, out, config, seed, chains, objects)


def _learn(data: Path, method: str, out: Path, config: Path | None = None, seed: int | None = None,
           chains: int | None = None, objects: bool = False) -> None:
    """``rescam learn`` as a plain function (see :func:`_simulate`)."""
    from rescam.config import load_config
    from rescam.learn import learn as run_learn
    from rescam.learn import write_run
    from rescam.scenes import load_scenes

    try:
        overrides = {"inference.num_chains": chains} if chains is not None else {}
        if seed is not None:
            overrides["inference.seed"] = seed
        cfg = load_config(config, overrides)
        result = run_learn(load_scenes(data), cfg, method, base_dir=data.parent, progress=True, objects=objects)
    except _USER_ERRORS as err:
        _fail(err)
    paths = write_run(result, out, cfg)
    _print_summary(result.metrics, paths)


def _print_summary(m: dict, paths: dict) -> None:
    rows = [("ARI", m.get("ari")), ("reference accuracy", m.get("reference_accuracy")),
            ("PAR", m.get("par")), ("PAR of the true model", m.get("par_oracle")),
            ("concepts", m["n_concepts"])]
    for name, value in rows:
        if value is not None:
            typer.echo(f"{name:>21}: {value:.3f}" if isinstance(value, float) else f"{name:>21}: {value}")
    angles = ", ".join(f"{w} {a:.0f} deg" for w, a in zip(m["location_words"], m["mean_angles_deg"]))
    typer.echo(f"{'learned words':>21}: {angles}")
    typer.echo(f"{'distance mean':>21}: {m['mu']:.3f} m")
    typer.echo(f"{'seconds':>21}: {m['seconds']:.1f}")
    typer.echo(f"{'figure':>21}: {paths['figure']}")
    typer.echo(f"{'metrics':>21}: {paths['metrics']}")


@app.command()
def demo(
    out: Path = typer.Option(Path("runs/demo"), help="Where the demo writes its data and run."),
    candidates: int = typer.Option(3, help="J of the simulated Experiment I."),
    seed: int = typer.Option(0, help="Seed of the data and the sampler."),
    method: str = typer.Option("rescam", help="Method of Table 9 (default: ReSCAM, Algorithm 1)."),
):
    """The main job on built-in data: simulate Experiment I and learn it with ReSCAM (Algorithm 1)."""
    out.mkdir(parents=True, exist_ok=True)
    data = out / "experiment1.json"
    _simulate(experiment=1, candidates=candidates, seed=seed, out=data, distance_mean=None)
    _learn(data=data, method=method, out=out / method, seed=seed)


@app.command(name="config")
def show_config(
    config: Optional[Path] = typer.Argument(None, help="A TOML config to validate (default: the paper's)."),
):
    """Print the full config (defaults filled in) after validating it."""
    from rescam.config import config_to_toml, load_config

    try:
        typer.echo(config_to_toml(load_config(config)))
    except _USER_ERRORS as err:
        _fail(err)


@app.command()
def experiment(
    config: Path = typer.Argument(..., help="Experiment TOML: [experiment], optional [rescam], [language] "
                                            "and [[conditions]]."),
    out: Path = typer.Option(..., help="Results directory (trials.jsonl, table.csv, ...); rerun to resume."),
    trials: Optional[int] = typer.Option(None, help="Trials per (method, J) (default: the config's)."),
    workers: Optional[int] = typer.Option(None, help="Local worker processes (default: one per CPU core)."),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address (tcp://HOST:8786) instead "
                                                      "of local workers."),
    force: bool = typer.Option(False, "--force", help="Run even if --out holds a different experiment's results."),
    progress: bool = typer.Option(True, help="Show a progress bar."),
    methods: Optional[list[str]] = typer.Option(None, "--method", help="Run only these methods (repeatable)."),
    candidates: Optional[list[int]] = typer.Option(None, "--candidates", help="Run only these J (repeatable)."),
    conditions: Optional[list[str]] = typer.Option(None, "--condition",
                                                   help="Run only these [[conditions]] (repeatable)."),
):
    """An experiment grid: [conditions x] methods x J x trials, one row per trial, resumable
    (docs/experiments.md)."""
    import json

    from rescam.grid import run_grid

    try:
        table = run_grid(config, out, trials=trials, workers=workers, scheduler=scheduler,
                         progress=progress, force=force, methods=methods, candidates=candidates,
                         conditions=conditions)
    except _USER_ERRORS as err:
        _fail(err)
    _print_grid_summary(table)
    for label, name in (("table", "table.csv"), ("rows", "trials.jsonl"), ("failures", "failures.jsonl"),
                        ("progress", "progress.json"), ("experiment", "experiment.toml")):
        typer.echo(f"{label:>10}: {out / name}")
    state = json.loads((out / "progress.json").read_text())
    if state["done"] < state["total"]:
        typer.echo(f"{state['total'] - state['done']} of {state['total']} trials not finished "
                   f"({state['failed']} failed, see failures.jsonl); rerun to retry them", err=True)
        raise typer.Exit(1)


def _print_grid_summary(table) -> None:
    import pandas as pd

    metrics = ["ari", "par", "reference_accuracy"]
    condition = table["condition"].fillna("") if "condition" in table else ""
    values = table[metrics].apply(pd.to_numeric, errors="coerce").assign(
        condition=condition, method=table["method"], J=table["n_candidates"])
    width = max([len(c) for c in values["condition"]] + [0])
    head = f"{'condition':<{width}} " if width else ""
    typer.echo(f"{head}{'method':<10} {'J':>3} {'n':>4} {'ARI':>7} {'PAR':>7} {'ref.acc':>7}")
    for (cond, method, j), g in values.groupby(["condition", "method", "J"], sort=False):
        means = " ".join("      -" if pd.isna(v) else f"{v:7.3f}" for v in g[metrics].mean())
        typer.echo(f"{f'{cond:<{width}} ' if width else ''}{method:<10} {j:>3} {len(g):>4} {means}")


_LATTICE_FORMATS = {".slf": "slf", ".lat": "slf", ".htk": "slf", ".fst": "fst", ".txt": "fst"}


@app.command()
def lattice(
    file: Path = typer.Argument(..., help="Lattice file: HTK SLF (.slf/.lat/.htk) or OpenFst text (.fst/.txt)."),
    n: int = typer.Option(10, "--n", help="How many best paths to print."),
    acoustic_scale: float = typer.Option(1.0, help="Weight of the acoustic log score."),
    lm_scale: float = typer.Option(1.0, help="Weight of the language-model log score."),
    format: str = typer.Option("auto", "--format", help="auto (by extension), slf or fst."),
):
    """Print the N-best paths of a lattice file: rank, log score, labels."""
    from rescam.lexicon.openfst import read_fst_text
    from rescam.lexicon.slf import read_slf

    try:
        fmt = format if format != "auto" else _LATTICE_FORMATS.get(file.suffix.lower())
        if fmt not in ("slf", "fst"):
            raise ValueError(f"--format: {format!r} is not auto, slf or fst" if format != "auto" else
                             f"{file}: cannot tell the format from the extension {file.suffix!r}; "
                             "give --format slf or --format fst")
        if n < 1:
            raise ValueError(f"--n: must be >= 1, got {n}")
        lat = (read_slf if fmt == "slf" else read_fst_text)(file)
        best = lat.nbest(n, acoustic_scale=acoustic_scale, lm_scale=lm_scale)
    except _USER_ERRORS as err:
        _fail(err)
    for rank, (labels, score) in enumerate(best, start=1):
        typer.echo(f"{rank:>3}  {score:12.4f}  {' '.join(labels) if labels else '(empty)'}")


@app.command()
def segment(
    data: Path = typer.Option(..., help="Scene file (rescam-scenes/1 JSON); scenes may name lattice files."),
    out: Path = typer.Option(..., help="Directory to write: list_KK.txt, lists.npz, segmentation.json, config.toml."),
    lists: Optional[int] = typer.Option(None, help="K, the number of lists (default: segmentation.lists = 10)."),
    config: Optional[Path] = typer.Option(None, help="TOML config (default: the paper's settings)."),
    seed: Optional[int] = typer.Option(None, help="Random seed (default: inference.seed of the config)."),
    sweeps: Optional[int] = typer.Option(None, help="Gibbs sweeps per list (default: segmentation.sweeps)."),
    text: bool = typer.Option(False, "--text", help="Segment the 1-best transcripts (spaces removed), not lattices."),
    progress: bool = typer.Option(True, help="Show a progress bar."),
):
    """Unsupervised word segmentation: K candidate word-sequence lists (Sec. 3.3.1).

    Lattices come from the simulated recognizer unless the scenes name lattice files."""
    import json
    import time

    from rescam.config import config_to_toml, load_config
    from rescam.lexicon.pipeline import segment_scenes
    from rescam.scenes import load_scenes

    try:
        overrides = {} if sweeps is None else {"segmentation.sweeps": sweeps}
        if lists is not None:
            overrides["segmentation.lists"] = lists
        cfg = load_config(config, overrides)
        scenes = load_scenes(data)
        seed = cfg.inference.seed if seed is None else seed
        t0 = time.perf_counter()
        word_lists, seg = segment_scenes(scenes, cfg, seed=seed, text=text, base_dir=data.parent,
                                         progress=progress)
        seconds = time.perf_counter() - t0
    except _USER_ERRORS as err:
        _fail(err)
    word_lists.write(out)
    (out / "config.toml").write_text(config_to_toml(cfg))
    summary = {
        "data": str(data), "input": "text" if text else "lattices", "seed": seed, "lists": len(word_lists.words),
        "utterances": len(word_lists.names), "sweeps": seg.chains[0].sweeps_done, "seconds": round(seconds, 3),
        "segments": int(len(seg.corpus.seg_word)), "vocabulary": len(word_lists.vocab),
        "hyperparameters": seg.hyperparameters(), "log_z_last": [ch.log_z[-1] for ch in seg.chains],
    }
    (out / "segmentation.json").write_text(json.dumps(summary, indent=2))
    typer.echo(f"wrote {summary['lists']} lists of {summary['utterances']} utterances to {out} "
               f"({summary['sweeps']} sweeps, {seconds:.1f} s)")
    for k in range(min(3, len(word_lists.words))):
        typer.echo(f"  list {k}: " + " | ".join(" ".join(u) for u in word_lists.words[k][:3]))


@app.command()
def diagnose(
    run_dirs: list[Path] = typer.Argument(..., help="Run directories written by `rescam learn` (one or more)."),
    out: Optional[Path] = typer.Option(None, help="Report directory (default: RUN_DIR/diagnostics; "
                                                  "required for several runs)."),
    rhat: float = typer.Option(1.01, help="R-hat threshold (rank-normalised split R-hat below it)."),
    ess: float = typer.Option(100.0, help="Bulk-ESS threshold (total over chains)."),
):
    """Convergence report: R-hat, bulk/tail ESS, trace and rank plots, a verdict per quantity.

    Several run directories (e.g. burn-in 50/500, iterations 100/1000) give one comparison table."""
    from rescam.diagnose import diagnose as run_diagnose
    from rescam.diagnose import diagnose_many

    try:
        if len(run_dirs) == 1:
            rep = run_diagnose(run_dirs[0], out, rhat_threshold=rhat, ess_threshold=ess)
            typer.echo(f"{'converged' if rep.converged else 'NOT converged'}; report: {rep.report_path}")
        else:
            if out is None:
                raise ValueError("--out: required when comparing several runs")
            rep = diagnose_many(run_dirs, out, rhat_threshold=rhat, ess_threshold=ess)
            typer.echo(f"comparison of {len(run_dirs)} runs written to {out}")
    except _USER_ERRORS as err:
        _fail(err)


@app.command()
def describe(
    run_dir: Path = typer.Argument(..., help="Run directory written by `rescam learn`."),
    x: Optional[float] = typer.Option(None, help="Relative location x' (m), in the reference object's frame (eq. 1)."),
    y: Optional[float] = typer.Option(None, help="Relative location y' (m); +y points towards the robot."),
    category: Optional[int] = typer.Option(None, help="ReSCAM+O: a recognised object category; prints its "
                                                      "object words (eq. 25) instead."),
    method: str = typer.Option("posterior", help="posterior (average over draws) or point (the point estimate)."),
    top: int = typer.Option(5, help="How many words to print."),
):
    """The location word for a new relative location (Appendix A, eq. 24), or with --category the
    object word for a recognised object (eq. 25, ReSCAM+O runs)."""
    from rescam.locate import describe as run_describe
    from rescam.locate import describe_object

    try:
        if category is not None:
            if x is not None or y is not None:
                raise ValueError("--category: give either a relative location (--x, --y) or a category, not both")
            words = describe_object(run_dir, category)
        elif x is None or y is None:
            raise ValueError("--x and --y: both are needed (or --category for an object word)")
        elif method not in ("posterior", "point"):
            raise ValueError(f"--method: {method!r} is not posterior or point")
        else:
            words = run_describe(run_dir, x, y, method=method)
    except _USER_ERRORS as err:
        _fail(err)
    for word, p in words[:top]:
        typer.echo(f"{p:8.4f}  {word}")


@app.command()
def locate(
    run_dir: Path = typer.Argument(..., help="Run directory written by `rescam learn`."),
    word: str = typer.Option(..., help="A learned word, e.g. migi."),
    out: Optional[Path] = typer.Option(None, help="Heat-map PNG to write (default: RUN_DIR/locate_WORD.png)."),
    grid: int = typer.Option(200, help="Grid cells per axis."),
    data: Optional[Path] = typer.Option(None, help="Scene file, for world coordinates (with --scene)."),
    scene: Optional[str] = typer.Option(None, help="Scene id in --data whose geometry gives world coordinates."),
    reference: Optional[int] = typer.Option(None, help="Candidate index of the reference object in --scene."),
    object_word: Optional[str] = typer.Option(None, "--object", help="ReSCAM+O: an object word, e.g. terebi; "
                                              "the reference is the object of --scene it most probably names."),
):
    """Where the speaker means by WORD: the posterior predictive density of the relative location.

    The reverse of `describe`, which the paper does not have. Prints the peak and writes a heat map."""
    import json

    from rescam.locate import find_scene, save_heatmap
    from rescam.locate import locate as run_locate

    try:
        if (data is None) != (scene is None):
            raise ValueError("--data and --scene: give both for world coordinates, or neither")
        sc = find_scene(data, scene) if data is not None else None
        if object_word is not None and sc is None:
            raise ValueError("--object: needs --data and --scene (the objects whose categories it chooses from)")
        res = run_locate(run_dir, word, grid=grid, scene=sc, reference=reference, object_word=object_word)
    except _USER_ERRORS as err:
        _fail(err)
    png = save_heatmap(res, out or run_dir / f"locate_{word}.png")
    typer.echo(json.dumps(res.to_dict(), indent=2, default=float))
    typer.echo(f"heat map: {png}")


@app.command()
def report(
    results: Path = typer.Argument(..., metavar="DIR", help="Results directory of a grid run (holds trials.jsonl)."),
    out: Optional[Path] = typer.Option(None, help="Report directory (default: DIR/report)."),
    trial: Optional[str] = typer.Option(None, help="Trial of Fig. 8 and Table 10 as METHOD:J:TRIAL, e.g. "
                                                   "rescam:3:0 (default: ReSCAM, smallest J, lowest trial)."),
    baseline: Optional[str] = typer.Option(None, metavar="CONDITION",
                                           help="Pair every other [[conditions]] entry with this one, trial by "
                                                "trial (default: the grid's experiment.baseline)."),
):
    """Grid report: mean/sd table, Tukey's tests, Figs. 8-9, Table 10, compute time (report.md)."""
    from rescam.evaluation.report import write_report

    try:
        path = write_report(results, out, trial=trial, baseline=baseline)
    except _USER_ERRORS as err:
        _fail(err)
    typer.echo(str(path))


if __name__ == "__main__":  # pragma: no cover
    app()
