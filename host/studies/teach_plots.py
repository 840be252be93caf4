"""The teach study's figures (seed 000 Fig. 4-6): reaction force and position error against time,
the end-effector path with the hand's points and the points taught."""

from __future__ import annotations

from pathlib import Path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_force_error(res, path: Path) -> Path:
    """Fig. 4 and 5: |F| on the hand and |x_hand - x_ee| over the scenario, the hand's arrivals
    at its points marked."""
    plt = _pyplot()
    log = res.log
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    a.plot(log.t_s, log.reaction_force_n, lw=1)
    a.set_ylabel("reaction force on the hand (N)")
    b.plot(log.t_s, log.position_error_m * 1e3, lw=1, color="tab:red")
    b.set_ylabel("position error (mm)")
    b.set_xlabel("t (s)")
    for k, t in enumerate(res.hand.arrival_s(), start=1):
        for ax in (a, b):
            ax.axvline(t, color="0.7", lw=0.6)
        a.annotate(f"P{k}", (t, a.get_ylim()[1]), fontsize=8, ha="center", va="bottom")
    f = res.figures
    fig.suptitle(f"teach by hand, {f['mode']} ({f['terms']}): median "
                f"{f['reaction_force_median_n']:.1f} N, peak {f['reaction_force_peak_n']:.1f} N",
                fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_path(res, path: Path) -> Path:
    """Fig. 6: the end effector's path (and the hand's target), the hand's points, the points
    taught."""
    plt = _pyplot()
    log = res.log
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*log.target_m.T, lw=0.8, color="0.6", label="hand")
    ax.plot(*log.ee_m.T, lw=1.2, color="tab:blue", label="end effector")
    pts = list(zip(*res.hand.points_m, strict=True))
    ax.scatter(*pts, color="k", marker="o", label="hand's points")
    for k, p in enumerate(res.hand.points_m, start=1):
        ax.text(*p, f" P{k}", fontsize=8)
    if res.taught:
        ax.scatter(*zip(*(p.xyz_m for p in res.taught), strict=True), color="tab:red",
                   marker="x", s=50, label="taught")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
