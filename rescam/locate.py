"""Location words <-> relative locations from a learned run (paper Appendix A, eq. 24, and its reverse).

Both directions use the posterior draws in a run directory's ``posterior.nc`` (written by
``rescam learn``), not only the point estimate. For draw d with occupied concepts s (those with
N_ds = #{n : C_dn = s} > 0) the generative model of a new (location x', word w) pair is

    p(x', w | theta_d) = sum_s  p(w | phi_ds) * p(s | d) * p(x' | s, theta_d),
    p(s | d)           = N_ds / N                                  (CRP weight of eq. 24; the
                                                                    new-concept term is dropped)
    p(x' | s, theta_d) = vM(theta | nu_ds, kappa_ds) * N(l | mu_d, 1/lam_d) * (1 / l)

where (l, theta) are the distance and angle of x' = (x, y) in the reference object's frame
(docs/scene-format.md: theta = atan2(-x, y), +y towards the robot) and 1/l is the Jacobian of the
polar -> Cartesian change of variables (dl dtheta = dx dy / l). Posterior averaging is done on the
joint, which is the coherent posterior predictive:

    describe:  p(w | x', D) = mean_d p(x', w | theta_d) / sum_w' mean_d p(x', w' | theta_d)   (eq. 24)
    locate:    p(x' | w, D) = mean_d p(x', w | theta_d) / mean_d p(w | theta_d),
               p(w | theta_d) = sum_s phi_ds[w] N_ds / N.

Label switching does not matter: every draw sums over its own labels. ``describe`` can also use the
point estimate (``method="point"``: :func:`rescam.inference.estimate.location_word_posterior`).
See docs/describe-locate.md.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rescam.inference.estimate import location_word_posterior, log_normal, log_vonmises, point_estimate

__all__ = ["RunPosterior", "LocateResult", "load_posterior", "word_probabilities", "describe", "locate",
           "describe_object", "object_category_probabilities",
           "save_heatmap", "find_scene", "local_to_world"]

_SITES = ("C", "pi", "mu", "lam", "nu", "kappa", "phi", "psi")
_OBJECT_SITES = ("C_O", "nu_O", "phi_O", "omega")
_PAIR_CHUNK = 64  # (draw, concept) pairs evaluated at once on a grid
_POINT_CHUNK = 256  # points evaluated at once by word_probabilities


# ---------------------------------------------------------------------------------------------
# Loading a run
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunPosterior:
    """The posterior draws of a run, chains flattened (D draws, S concept slots, V words).

    ``weights`` [D, S] = N_ds / N from C; ``pairs`` are the occupied (draw, slot) pairs.
    """

    run_dir: Path
    vocab: tuple[str, ...]
    samples: dict[str, np.ndarray]
    weights: np.ndarray
    partition: str
    location_words: tuple[str, ...]

    @property
    def n_draws(self) -> int:
        return int(self.weights.shape[0])

    def word_index(self, word: str) -> int:
        """Index of ``word`` in the vocabulary; ValueError naming it and the learned words otherwise."""
        try:
            return self.vocab.index(word)
        except ValueError:
            raise ValueError(
                f"unknown word {word!r}: not in the vocabulary of run {self.run_dir}; learned location "
                f"words: {', '.join(self.location_words) or '(none)'}; vocabulary: {', '.join(self.vocab)}"
            ) from None


def _read_posterior(run_dir: Path) -> RunPosterior:
    import arviz as az

    path = run_dir / "posterior.nc"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: not a run directory (no posterior.nc); make one with rescam learn")
    post = az.from_netcdf(str(path)).posterior
    missing = [k for k in _SITES if k not in post]
    if missing:
        raise ValueError(f"{path}: posterior lacks site(s) {missing}")
    samples = {}
    for k in _SITES + tuple(k for k in _OBJECT_SITES if k in post):   # ReSCAM+O runs add the object sites
        a = np.asarray(post[k].values)
        samples[k] = a.reshape((-1,) + a.shape[2:])
    if "word" not in post.coords:
        raise ValueError(f"{path}: posterior has no 'word' coordinate (the vocabulary)")
    vocab = tuple(str(w) for w in post.coords["word"].values)
    C = samples["C"].astype(np.int64)
    D, N = C.shape
    S = samples["nu"].shape[1]
    counts = np.zeros((D, S))
    np.add.at(counts, (np.repeat(np.arange(D), N), C.ravel()), 1.0)
    partition = "vi"
    cfg_path = run_dir / "config.toml"
    if cfg_path.is_file():
        from rescam.config import load_config

        partition = load_config(cfg_path).estimate.partition
    words: tuple[str, ...] = ()
    metrics_path = run_dir / "metrics.json"
    if metrics_path.is_file():
        words = tuple(json.loads(metrics_path.read_text()).get("location_words", ()))
    if not words:
        est = point_estimate(samples, vocab, partition)
        words = est.location_words
    return RunPosterior(run_dir, vocab, samples, counts / N, partition, tuple(dict.fromkeys(words)))


@lru_cache(maxsize=8)
def _cached(path: str, mtime_ns: int) -> RunPosterior:
    return _read_posterior(Path(path))


def load_posterior(run_dir: str | Path | RunPosterior) -> RunPosterior:
    """The posterior of a run directory (cached while ``posterior.nc`` is unchanged)."""
    if isinstance(run_dir, RunPosterior):
        return run_dir
    run_dir = Path(run_dir)
    nc = run_dir / "posterior.nc"
    if not nc.is_file():
        raise FileNotFoundError(f"{run_dir}: not a run directory (no posterior.nc); make one with rescam learn")
    return _cached(str(run_dir.resolve()), nc.stat().st_mtime_ns)


# ---------------------------------------------------------------------------------------------
# Location -> word (eq. 24)
# ---------------------------------------------------------------------------------------------

def _polar(x, y) -> tuple[np.ndarray, np.ndarray]:
    """(distance, angle in [0, 2 pi)) of local points, angle = atan2(-x, y) (docs/scene-format.md)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    return np.hypot(x, y), np.mod(np.arctan2(-x, y), 2.0 * np.pi)


def _log_joint_pairs(post: RunPosterior, dist: np.ndarray, ang: np.ndarray, d: np.ndarray,
                     s: np.ndarray) -> np.ndarray:
    """log [p(s|d) vM(theta | nu_ds, kappa_ds) N(l | mu_d, 1/lam_d)] for pairs (d, s) x points: [P, M]."""
    sm = post.samples
    nu = sm["nu"][d, s].astype(np.float64)[:, None]
    kappa = sm["kappa"][d, s].astype(np.float64)[:, None]
    mu = sm["mu"][d].astype(np.float64)[:, None]
    lam = sm["lam"][d].astype(np.float64)[:, None]
    return (np.log(post.weights[d, s])[:, None] + log_vonmises(ang[None, :], nu, kappa)
            + log_normal(dist[None, :], mu, lam))


def _occupied(post: RunPosterior) -> tuple[np.ndarray, np.ndarray]:
    return np.nonzero(post.weights > 0)


def word_probabilities(run_dir, x, y, *, method: str = "posterior") -> np.ndarray:
    """p(w | x', D) of eq. (24) for M local points (x, y) (metres, reference frame): [M, V], rows sum to 1.

    ``method="posterior"`` averages the joint over every posterior draw (module docstring);
    ``"point"`` uses the point estimate (:func:`rescam.inference.estimate.location_word_posterior`).
    """
    post = load_posterior(run_dir)
    dist, ang = _polar(np.ravel(x), np.ravel(y))
    dist, ang = np.broadcast_arrays(dist, ang)
    if method == "point":
        est = point_estimate(post.samples, post.vocab, post.partition)
        return location_word_posterior(est, dist, ang)
    if method != "posterior":
        raise ValueError(f"method: must be 'posterior' or 'point', got {method!r}")
    d, s = _occupied(post)
    phi = post.samples["phi"][d, s].astype(np.float64)          # [P, V]
    out = np.empty((dist.shape[0], len(post.vocab)))
    for i in range(0, dist.shape[0], _POINT_CHUNK):
        sl = slice(i, i + _POINT_CHUNK)
        lj = _log_joint_pairs(post, dist[sl], ang[sl], d, s)    # [P, m]; the 1/l Jacobian cancels
        lj -= lj.max(axis=0, keepdims=True)
        out[sl] = np.exp(lj).T @ phi
    return out / out.sum(axis=1, keepdims=True)


def describe(run_dir, x: float, y: float, *, method: str = "posterior") -> list[tuple[str, float]]:
    """The location words for the relative location (x, y) (metres, reference object's frame, +y towards
    the robot), most probable first: [(word, p(word | x', D)), ...] over the whole vocabulary (eq. 24)."""
    p = word_probabilities(run_dir, [x], [y], method=method)[0]
    vocab = load_posterior(run_dir).vocab
    order = np.argsort(-p, kind="stable")
    return [(vocab[int(i)], float(p[i])) for i in order]


def _object_samples(post: RunPosterior) -> dict:
    if "phi_O" not in post.samples:
        raise ValueError(f"{post.run_dir}: not a ReSCAM+O run (no object words); learn with --method rescam+o")
    return post.samples


def describe_object(run_dir, category: int) -> list[tuple[str, float]]:
    """Eq. (25): the object words for a recognised object category, most probable first:
    [(word, p(word | O = category, D)), ...] (posterior mean over the draws) of a ReSCAM+O run."""
    from rescam.inference.estimate import object_word_table

    post = load_posterior(run_dir)
    table = object_word_table(_object_samples(post))
    if not 0 <= int(category) < table.shape[0]:
        raise ValueError(f"--category: must be in 0..{table.shape[0] - 1}, got {category}")
    p = table[int(category)]
    order = np.argsort(-p, kind="stable")
    return [(post.vocab[int(i)], float(p[i])) for i in order]


def object_category_probabilities(run_dir, word: str) -> np.ndarray:
    """p(O = o | object word, D) for every recognised category o (the reverse of eq. 25): per draw
    sum_k omega_k[o] nu^O_k phi^O_k[word], normalised, averaged over the draws."""
    from rescam.inference.estimate import object_word_joint

    post = load_posterior(run_dir)
    w = post.word_index(word)
    joint = object_word_joint(_object_samples(post))[:, :, w]          # [D, K]
    return np.mean(joint / np.maximum(joint.sum(axis=1, keepdims=True), 1e-300), axis=0)


# ---------------------------------------------------------------------------------------------
# Word -> location (the reverse of eq. 24)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LocateResult:
    """Posterior predictive density p(x' | word, D) on a grid of local points.

    ``xs`` [nx], ``ys`` [ny] cell centres (metres, reference frame); ``density`` [ny, nx] (per m^2, rows
    are y); ``mass`` the probability inside the grid; ``word_probability`` p(word | D) = mean_d sum_s
    phi_ds[w] N_ds/N; the peak is the grid cell with the largest density p(x, y | w), and the polar peak
    the cell with the largest p(l, theta | w) = l * p(x, y | w) (no Jacobian; the Cartesian peak lies
    slightly nearer the object: for one concept at l = (mu + sqrt(mu^2 - 4 sd^2)) / 2). ``world`` (when a scene was
    given): ``reference`` index, ``object`` and ``robot`` world points, ``peak`` world point, and the grid
    in world coordinates ``grid_x``/``grid_y`` [ny, nx].
    """

    word: str
    xs: np.ndarray
    ys: np.ndarray
    density: np.ndarray
    peak_x: float
    peak_y: float
    peak_angle_deg: float
    peak_distance: float
    peak_density: float
    polar_peak_angle_deg: float
    polar_peak_distance: float
    mass: float
    word_probability: float
    n_draws: int
    world: dict[str, Any] | None = field(default=None)

    def to_dict(self) -> dict:
        """JSON-friendly summary (no grid arrays)."""
        out = {k: getattr(self, k) for k in ("word", "peak_x", "peak_y", "peak_angle_deg", "peak_distance",
                                             "peak_density", "polar_peak_angle_deg", "polar_peak_distance", "mass", "word_probability", "n_draws")}
        out["grid"] = {"nx": int(self.xs.size), "ny": int(self.ys.size),
                       "x": [float(self.xs[0]), float(self.xs[-1])], "y": [float(self.ys[0]), float(self.ys[-1])]}
        if self.world is not None:
            out["world"] = {k: (v if isinstance(v, int) else [float(t) for t in v])
                            for k, v in self.world.items() if k in ("reference", "object", "robot", "peak")}
        return out


def _grid_axes(post: RunPosterior, grid, extent: float | None) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(grid, (int, np.integer)):
        n = int(grid)
        if n < 2:
            raise ValueError(f"grid: need at least 2 cells per axis, got {n}")
        if extent is None:
            mu = float(np.mean(post.samples["mu"]))
            sd = float(np.mean(1.0 / np.sqrt(post.samples["lam"])))
            extent = math.ceil((abs(mu) + 4.0 * sd) * 10.0) / 10.0
        if not extent > 0:
            raise ValueError(f"extent: must be > 0, got {extent}")
        h = 2.0 * extent / n
        axis = -extent + h * (np.arange(n) + 0.5)          # cell centres; origin is a centre only for odd n
        return axis, axis.copy()
    try:
        xs, ys = (np.asarray(a, dtype=np.float64).ravel() for a in grid)
    except (TypeError, ValueError):
        raise ValueError("grid: an int (cells per axis) or a pair (xs, ys) of 1-D arrays") from None
    if xs.size < 2 or ys.size < 2 or np.any(np.diff(xs) <= 0) or np.any(np.diff(ys) <= 0):
        raise ValueError("grid: xs and ys must be increasing with at least 2 points each")
    return xs, ys


def find_scene(scene_file, scene_id: str | int):
    """The scene of a scene file (path or SceneSet) by id, or by index when ``scene_id`` is an int."""
    from rescam.scenes import SceneSet, load_scenes

    scenes = scene_file if isinstance(scene_file, SceneSet) else load_scenes(scene_file)
    if isinstance(scene_id, (int, np.integer)):
        if not 0 <= scene_id < len(scenes.scenes):
            raise ValueError(f"scene: index {scene_id} out of range (the file has {len(scenes.scenes)} scenes)")
        return scenes.scenes[int(scene_id)]
    ids = scenes.scene_ids() if callable(scenes.scene_ids) else scenes.scene_ids
    if scene_id not in ids:
        raise ValueError(f"scene: no scene with id {scene_id!r} (ids: {', '.join(ids[:10])}"
                         f"{', ...' if len(ids) > 10 else ''})")
    return scenes.scenes[ids.index(scene_id)]


def _geometry(scene) -> tuple[np.ndarray, np.ndarray, Any]:
    """(robot [2], objects [J, 2], truth reference or None) of a Scene, Geometry or mapping."""
    truth_ref = None
    if hasattr(scene, "utterance"):                       # a Scene
        name = scene.id or "scene"
        truth_ref = scene.truth.reference if scene.truth is not None else None
        if scene.geometry is None:
            raise ValueError(f"{name}: no world geometry (the scene is in relative 'candidates' form), "
                             "so there are no world coordinates to map to")
        scene = scene.geometry
    if isinstance(scene, Mapping):
        robot, objects = scene.get("robot"), scene.get("objects")
    else:
        robot, objects = getattr(scene, "robot", None), getattr(scene, "objects", None)
    if robot is None or objects is None:
        raise ValueError("scene: need a Scene with geometry, a Geometry, or a mapping with 'robot' and 'objects'")
    return (np.asarray(robot, dtype=np.float64).reshape(2),
            np.asarray(objects, dtype=np.float64).reshape(-1, 2), truth_ref)


def local_to_world(local, robot, obj) -> np.ndarray:
    """Eq. (1): world point(s) [..., 2] of local point(s) x' [..., 2] in the frame of the object at ``obj``
    whose +y axis points to ``robot``: X = x^O + x'_x (f_y, -f_x) + x'_y f, f = (robot - x^O)/|robot - x^O|.
    Inverse of :func:`rescam.scenes.relative_location`."""
    robot = np.asarray(robot, dtype=np.float64)
    obj = np.asarray(obj, dtype=np.float64)
    f = robot - obj
    norm = np.linalg.norm(f)
    if norm == 0:
        raise ValueError("the robot stands on the reference object: its frame is undefined")
    f = f / norm
    local = np.asarray(local, dtype=np.float64)
    return obj + local[..., :1] * np.array([f[1], -f[0]]) + local[..., 1:2] * f


def locate(run_dir, word: str, *, grid: int | tuple = 200, extent: float | None = None,
           scene=None, reference: int | None = None, object_word: str | None = None) -> LocateResult:
    """Where a speaker saying ``word`` stands relative to the reference object: p(x' | word, D) on a grid.

    ``grid``: cells per axis of the square [-extent, extent]^2 (metres; default extent
    ceil10(|mu| + 4 sd) of the posterior means), or a pair (xs, ys) of increasing 1-D arrays.
    ``scene`` (a Scene with geometry, a Geometry, or a mapping with 'robot' and 'objects') with
    ``reference`` (object index; default: the scene's truth.reference, or 0 when there is one object)
    adds world coordinates (eq. 1). ``object_word`` (a ReSCAM+O run and a scene whose geometry has
    ``categories``) picks the reference instead: the object whose recognised category is the most
    probable for that word (:func:`object_category_probabilities`). Unknown ``word``: ValueError
    naming it and the learned words.
    """
    if object_word is not None:
        if scene is None or reference is not None:
            raise ValueError("object: give a scene (for its objects' categories) and no reference index")
        reference = _reference_of_object(run_dir, object_word, scene)
    post = load_posterior(run_dir)
    w = post.word_index(word)
    xs, ys = _grid_axes(post, grid, extent)
    gx, gy = np.meshgrid(xs, ys)                            # [ny, nx]
    dist, ang = _polar(gx.ravel(), gy.ravel())
    d, s = _occupied(post)
    c = post.samples["phi"][d, s, w].astype(np.float64)    # p(w | phi_ds); p(s|d) is in the log joint
    p_word = float(np.sum(c * post.weights[d, s]) / post.n_draws)
    dens = np.zeros(dist.shape[0])
    for i in range(0, d.size, _PAIR_CHUNK):
        sl = slice(i, i + _PAIR_CHUNK)
        lj = _log_joint_pairs(post, dist, ang, d[sl], s[sl])
        dens += c[sl] @ np.exp(lj)
    # Jacobian 1/l of (l, theta) -> (x, y); clamp at the origin (the density diverges there when N(0) > 0)
    h = min(np.min(np.diff(xs)), np.min(np.diff(ys)))
    dens = dens / np.maximum(dist, h / 4.0) / post.n_draws
    dens = (dens / p_word if p_word > 0 else np.zeros_like(dens)).reshape(gx.shape)
    k = np.unravel_index(int(np.argmax(dens)), dens.shape)
    px, py = float(xs[k[1]]), float(ys[k[0]])
    pd, pa = _polar(px, py)
    kp = np.unravel_index(int(np.argmax(dens * dist.reshape(gx.shape))), dens.shape)
    qd, qa = _polar(xs[kp[1]], ys[kp[0]])
    cell = np.outer(np.gradient(ys), np.gradient(xs))
    world = None
    if scene is not None:
        robot, objects, truth_ref = _geometry(scene)
        j = reference if reference is not None else truth_ref
        if j is None:
            if objects.shape[0] != 1:
                raise ValueError(f"reference: give the reference object index (the scene has "
                                 f"{objects.shape[0]} objects and no truth.reference)")
            j = 0
        if not 0 <= int(j) < objects.shape[0]:
            raise ValueError(f"reference: must be in [0, {objects.shape[0]}), got {j}")
        j = int(j)
        wg = local_to_world(np.stack([gx, gy], axis=-1), robot, objects[j])
        world = {"reference": j, "object": objects[j], "robot": robot, "objects": objects,
                 "peak": local_to_world(np.array([px, py]), robot, objects[j]),
                 "grid_x": wg[..., 0], "grid_y": wg[..., 1]}
    elif reference is not None:
        raise ValueError("reference: only meaningful with a scene")
    return LocateResult(word=word, xs=xs, ys=ys, density=dens, peak_x=px, peak_y=py,
                        peak_angle_deg=float(np.degrees(pa)) % 360.0, peak_distance=float(pd),
                        peak_density=float(dens[k]), polar_peak_angle_deg=float(np.degrees(qa)) % 360.0,
                        polar_peak_distance=float(qd), mass=float(np.sum(dens * cell)),
                        word_probability=p_word, n_draws=post.n_draws, world=world)


def _reference_of_object(run_dir, object_word: str, scene) -> int:
    geometry = scene.geometry if hasattr(scene, "utterance") else scene
    cats = geometry.get("categories") if isinstance(geometry, Mapping) else getattr(geometry, "categories", None)
    if not cats:
        raise ValueError("object: the scene's geometry lists no object categories")
    p = object_category_probabilities(run_dir, object_word)
    score = [p[c] if 0 <= c < len(p) else 0.0 for c in cats]
    return int(np.argmax(score))


def save_heatmap(result: LocateResult, path: str | Path) -> Path:
    """Write a PNG of ``result.density``: the reference frame (object at the origin, robot along +y), and,
    when ``result.world`` is set, a second panel in world coordinates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = 2 if result.world is not None else 1
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 4.6), squeeze=False)
    ax = axes[0, 0]
    mesh = ax.pcolormesh(result.xs, result.ys, result.density, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="density (1/m$^2$)")
    ax.plot(0, 0, "ws", ms=8, mec="k", label="reference object")
    ax.annotate("", xy=(0, 0.9 * result.ys[-1]), xytext=(0, 0),
                arrowprops=dict(arrowstyle="->", color="w", lw=1.2))
    ax.text(0.03 * result.xs[-1], 0.9 * result.ys[-1], "robot", color="w", va="top")
    ax.plot(result.peak_x, result.peak_y, "r+", ms=12, mew=2,
            label=f"peak {result.peak_angle_deg:.0f}$^\\circ$, {result.peak_distance:.2f} m")
    ax.set(xlabel="x' (m)", ylabel="y' (m), +y towards the robot", aspect="equal",
           title=f"p(x' | '{result.word}')")
    ax.legend(loc="lower left", fontsize=8)
    if result.world is not None:
        wd = result.world
        ax = axes[0, 1]
        ax.pcolormesh(wd["grid_x"], wd["grid_y"], result.density, shading="gouraud", cmap="viridis")
        ax.plot(wd["objects"][:, 0], wd["objects"][:, 1], "ws", ms=7, mec="k", label="objects")
        ax.plot(*wd["object"], "ys", ms=9, mec="k", label=f"reference {wd['reference']}")
        ax.plot(*wd["robot"], "co", ms=9, mec="k", label="robot")
        ax.plot(*wd["peak"], "r+", ms=12, mew=2, label="peak")
        ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title="world coordinates")
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
