"""Figures like the paper's Fig. 7 (training data) and Fig. 8 (true vs. estimated distributions).

Reference frame (Sec. 5.1): origin = reference object, +y towards the robot, the angle theta is
measured from +y counter-clockwise, so a relative location (l, theta) is drawn at
x = -l sin(theta), y = l cos(theta).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rescam.evaluation.metrics import as_true_concept  # noqa: E402
from rescam.inference.estimate import PointEstimate  # noqa: E402

N_CLOUD = 300


def to_xy(distance, angle) -> tuple[np.ndarray, np.ndarray]:
    """(l, theta) -> (x, y) in the reference frame: x = -l sin(theta), y = l cos(theta)."""
    distance, angle = np.asarray(distance), np.asarray(angle)
    return -distance * np.sin(angle), distance * np.cos(angle)


def _cloud(ax, dist_mean, dist_sd, nu, kappa, label, color, rng):
    """Scatter N_CLOUD samples of N(l) x vM(theta) (eq. 2) and label the cloud with its word."""
    l = rng.normal(dist_mean, dist_sd, N_CLOUD)
    th = rng.vonmises(nu, kappa, N_CLOUD)
    x, y = to_xy(l, th)
    ax.scatter(x, y, s=6, alpha=0.45, color=color, edgecolors="none")
    lx, ly = to_xy(dist_mean * 1.45, nu)
    ax.text(lx, ly, label, ha="center", va="center", fontsize=10, weight="bold", color=color,
            bbox=dict(boxstyle="round,pad=0.2", fc="white", ec=color, alpha=0.85))


def _frame(ax, title, lim):
    """Axes decoration: reference object at the origin, arrow towards the robot (+y)."""
    ax.plot(0, 0, marker="s", color="black", ms=7)
    ax.annotate("robot", xy=(0, lim * 0.98), xytext=(0, lim * 0.8), ha="center", fontsize=8,
                arrowprops=dict(arrowstyle="->", color="gray"), color="gray")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)


def plot_distributions(true_specs, estimate: PointEstimate, path, seed: int = 0,
                       distance_mean: float = 1.0, distance_sd: float = 0.2) -> Path:
    """Fig. 8: panel A the true concepts (omitted when ``true_specs`` is None), panel B the
    estimated ones (nu_s, kappa_s, shared N(mu, 1/lam)), as 300-sample clouds labelled by word.

    True specs use their own distance mean/sd when given, else ``distance_mean``/``distance_sd``.
    """
    rng = np.random.default_rng(seed)
    color = _word_colors([as_true_concept(t).word for t in true_specs or []] + list(estimate.location_words))
    panels = 2 if true_specs else 1
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels, 5.2), squeeze=False)
    est_sd = 1.0 / np.sqrt(estimate.lam)
    lim = 1.8 * max(estimate.mu + 2 * est_sd, distance_mean + 2 * distance_sd)
    if true_specs:
        for spec in map(as_true_concept, true_specs):
            m = spec.distance_mean if spec.distance_mean is not None else distance_mean
            sd = spec.distance_sd if spec.distance_sd is not None else distance_sd
            _cloud(axes[0, 0], m, sd, spec.mean_angle, spec.kappa, spec.word, color[spec.word], rng)
        _frame(axes[0, 0], "(A) correct distributions", lim)
    ax = axes[0, -1]
    for s, word in enumerate(estimate.location_words):
        _cloud(ax, estimate.mu, est_sd, estimate.nu[s], estimate.kappa[s], word, color[word], rng)
    _frame(ax, f"({'B' if true_specs else 'A'}) estimated distributions "
               f"(S={len(estimate.weights)})", lim)
    return save_figure(fig, path)


def _word_colors(words) -> dict:
    """One colour per word, the same in both panels (a learned word keeps its true word's colour)."""
    cmap = plt.get_cmap("tab10")
    return {w: cmap(i % 10) for i, w in enumerate(dict.fromkeys(words))}


def plot_data(distance, angle, cand_mask, true_concept, true_reference, path,
              vocab_by_concept=None) -> Path:
    """Fig. 7: relative locations to every candidate of every scene; those to the true reference
    coloured by true concept, the others grey (absent truth: everything grey)."""
    distance, angle = np.asarray(distance), np.asarray(angle)
    mask = np.ones(distance.shape, bool) if cand_mask is None else np.asarray(cand_mask, bool)
    N, J = distance.shape
    conc = np.full(N, -1) if true_concept is None else np.asarray(true_concept)
    ref = np.full(N, -1) if true_reference is None else np.asarray(true_reference)
    is_ref = (np.arange(J)[None, :] == ref[:, None]) & (conc[:, None] >= 0) & mask
    x, y = to_xy(distance, angle)
    fig, ax = plt.subplots(figsize=(5.6, 5.6))
    other = mask & ~is_ref
    ax.scatter(x[other], y[other], s=5, color="0.7", edgecolors="none", label="non-reference")
    cmap = plt.get_cmap("tab10")
    for s in np.unique(conc[conc >= 0]):
        sel = is_ref & (conc[:, None] == s)
        name = vocab_by_concept[s] if vocab_by_concept is not None else f"concept {s}"
        ax.scatter(x[sel], y[sel], s=10, color=cmap(int(s) % 10), edgecolors="none", label=name)
    lim = float(np.max(np.abs(np.concatenate([x[mask], y[mask]])), initial=1.0)) * 1.05
    _frame(ax, "relative locations (training data)", lim)
    ax.legend(loc="lower right", fontsize=7, markerscale=2)
    return save_figure(fig, path)


def save_figure(fig, path) -> Path:
    """Lay out, write (dpi 120, folders made) and close ``fig``; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
