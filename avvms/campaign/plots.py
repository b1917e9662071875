"""A campaign's plots (matplotlib, Agg), docs/campaign.md §5: per phase a box plot of each tracking error (max and
RMS against the plant's truth) per controller, and, when the runs recorded the plant's drawn factors, per phase
the error against the factors most correlated with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avvms.campaign.worker import STATUS_OK
from avvms.scenarios.report import PAPER_BOUNDS, SCORED_PHASES

TRACKING_PREFIXES = ("vehicle_", "ee_", "joint_")  # report figures of the tracking errors (docs/paper.md §4)
TOP_FACTORS = 4  # factor scatter plots per phase


def _pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use: the CLI stays light)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Write `fig` to `path` (PNG) and release it."""
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    _pyplot().close(fig)
    return path


def _tracking_figures(results: list[dict], phase: str) -> list[str]:
    names = {n.split(".", 1)[1] for r in results for n in r["figures"] if n.startswith(f"{phase}.")}
    return sorted(n for n in names if n.startswith(TRACKING_PREFIXES) and ("_max_" in n or "_rms_" in n))


def error_boxplots(results: list[dict], controllers: list[str], out_dir: Path) -> list[Path]:
    """`errors_<phase>.png`: one panel per tracking error of the phase, one box per controller (the runs that
    finished), the paper's bound as a dashed line."""
    plt, ok = _pyplot(), [r for r in results if r["status"] == STATUS_OK]
    paths = []
    for phase in SCORED_PHASES:
        names = _tracking_figures(ok, phase)
        if not names:
            continue
        fig, axes = plt.subplots(1, len(names), figsize=(2.6 * len(names), 3.6), squeeze=False)
        for ax, name in zip(axes[0], names, strict=True):
            data = [[r["figures"][f"{phase}.{name}"] for r in ok
                     if r["controller"] == c and f"{phase}.{name}" in r["figures"]] for c in controllers]
            ax.boxplot(data, tick_labels=controllers)
            bound = PAPER_BOUNDS.get(phase, {}).get(name)
            if bound is not None:
                ax.axhline(bound, color="r", ls="--", lw=0.8, label="paper bound")
            ax.set_title(name, fontsize=8)
            ax.tick_params(labelsize=7)
        fig.suptitle(f"{phase}: tracking errors against the plant's truth, {len(ok)} runs")
        paths.append(_save(fig, out_dir / f"errors_{phase}.png"))
    return paths


def most_correlated(results: list[dict], figure: str, top: int = TOP_FACTORS) -> list[tuple[str, float]]:
    """The drawn factors with the largest |Pearson correlation| with `figure` over `results` (name, r), at most
    `top`; factors that do not vary are left out."""
    rows = [r for r in results if r.get("factors") and figure in r["figures"]]
    if len(rows) < 3:
        return []
    y = np.array([r["figures"][figure] for r in rows])
    scored = []
    for name in sorted({n for r in rows for n in r["factors"]}):
        pairs = [(r["factors"][name], yi) for r, yi in zip(rows, y, strict=True) if name in r["factors"]]
        x, yy = np.array(pairs).T if pairs else (np.array([]), np.array([]))
        if x.size >= 3 and np.std(x) > 0 and np.std(yy) > 0:
            scored.append((name, float(np.corrcoef(x, yy)[0, 1])))
    return sorted(scored, key=lambda item: -abs(item[1]))[:top]


def factor_scatter(results: list[dict], controllers: list[str], out_dir: Path) -> list[Path]:
    """`factors_<phase>.png`: the phase's first bounded error (docs/paper.md §2) against each of its most correlated
    drawn factors, one colour per controller; nothing when no run recorded factors."""
    plt, ok = _pyplot(), [r for r in results if r["status"] == STATUS_OK and r.get("factors")]
    paths = []
    for phase in SCORED_PHASES:
        figure = next((f"{phase}.{n}" for n in PAPER_BOUNDS.get(phase, {})), None)
        top = most_correlated(ok, figure) if figure else []
        if not top:
            continue
        fig, axes = plt.subplots(1, len(top), figsize=(3.0 * len(top), 3.2), squeeze=False)
        for ax, (name, r_value) in zip(axes[0], top, strict=True):
            for c in controllers:
                pts = [(r["factors"][name], r["figures"][figure]) for r in ok
                       if r["controller"] == c and name in r["factors"] and figure in r["figures"]]
                if pts:
                    ax.scatter(*zip(*pts, strict=True), s=10, label=c)
            ax.set_xlabel(name, fontsize=7)
            ax.set_title(f"r = {r_value:+.2f}", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0][0].set_ylabel(figure, fontsize=7)
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{phase}: error against the drawn factors most correlated with it")
        paths.append(_save(fig, out_dir / f"factors_{phase}.png"))
    return paths


def write_campaign_plots(results: list[dict], controllers: list[str], out_dir: Path) -> list[Path]:
    """Every campaign plot into `out_dir`; returns their paths."""
    return error_boxplots(results, controllers, out_dir) + factor_scatter(results, controllers, out_dir)
