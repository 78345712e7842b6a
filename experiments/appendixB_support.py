"""How often does eq. (2)'s support alone fix the reference object in an Appendix B grid?

Under eq. (2) a non-reference candidate's distance is U(0, e), so a candidate farther than e
cannot be a distractor: in a scene where exactly one candidate lies beyond e, that candidate is the
reference whatever mu, lam and the concepts are. Our simulator draws distractors from
U(0.1, 5.0) m (Fig. 7) and the default e is 5 m, so once the mean distance to the reference is a
few standard deviations (0.2 m, Table 4) above 5 m, every scene's reference is fixed this way.
This script counts those scenes in the grid's own data (same seeds as the grid: the data seed
depends on the base seed, J and trial only), per condition, for the condition's own e.

Run from the repository root (a few seconds; no sampling)::

    .venv/bin/python experiments/appendixB_support.py configs/appendixB.toml \\
        [--out experiments/results/appendixB/support.md]

It prints a Markdown table (condition, distance mean, e, mean and range over trials of the share
of scenes whose reference is the only candidate beyond e) and writes it to ``--out`` if given.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rescam.grid import load_experiment
from rescam.trial import trial_scenes


def forced_share(scenes, e: float) -> float:
    """Share of scenes whose true reference is the only candidate with distance > e."""
    forced = []
    for scene in scenes.scenes:
        beyond = [j for j, c in enumerate(scene.candidates) if c.distance > e]
        forced.append(beyond == [scene.truth.reference])
    return float(np.mean(forced))


def support_table(config: Path) -> list[dict]:
    exp = load_experiment(config)
    table = exp.experiment
    rows, done = [], {}   # conditions that differ only in the run length share their data: count once
    for cond in exp.conditions or [None]:
        name = cond.name if cond else ""
        cfg, lang = exp.settings(name)
        e = cfg.model.distractor_max_distance
        for j in table.candidates:
            key = (lang.model_dump_json() if lang else "", e, j)
            if key not in done:
                done[key] = [forced_share(trial_scenes(table.methods[0], j, t, table.base_seed, lang,
                                                       table.per_concept)[1], e) for t in range(table.trials)]
            shares = done[key]
            rows.append({"condition": name, "J": j, "distance_mean": lang.distance_mean if lang else None,
                         "e": e, "mean": np.mean(shares), "min": np.min(shares), "max": np.max(shares),
                         "trials": len(shares)})
    return rows


def markdown(rows: list[dict], config: Path) -> str:
    lines = [f"## Scenes whose reference is fixed by eq. (2)'s support (`{config}`)\n",
             "Share of scenes in which the true reference is the only candidate farther than e "
             "(so no other candidate can be it); mean (min-max) over the grid's trials.\n",
             "| condition | J | distance mean [m] | e [m] | share of scenes | trials |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['condition']} | {r['J']} | {r['distance_mean']:g} | {r['e']:g} | "
                     f"{r['mean']:.3f} ({r['min']:.3f}-{r['max']:.3f}) | {r['trials']} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", type=Path, help="experiment TOML with [[conditions]] (e.g. configs/appendixB.toml)")
    ap.add_argument("--out", type=Path, help="also write the table here (Markdown)")
    args = ap.parse_args(argv)
    text = markdown(support_table(args.config), args.config)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
