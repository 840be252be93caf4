"""The dual-arm study's report: figures like seed 002's Fig. 9-15 and a markdown table of this
simulation's figures beside the paper's (Table III, section III-D).

    results = run_sets((1, 2, 3))              # one process per set (concurrent.futures)
    write_report(results, "build/dualarm")     # report.md + PNGs (matplotlib, Agg)
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from host.studies.dualarm.study import PAPER, DualArmResult, run_dualarm


def run_sets(set_nos=(1, 2, 3), workers: int = 2, **options) -> list[DualArmResult]:
    """run_dualarm for each impedance set, side by side in `workers` processes."""
    set_nos = list(set_nos)
    if workers <= 1 or len(set_nos) == 1:
        return [run_dualarm(n, **options) for n in set_nos]
    with ProcessPoolExecutor(max_workers=min(workers, len(set_nos))) as pool:
        futures = [pool.submit(run_dualarm, n, **options) for n in set_nos]
        return [f.result() for f in futures]


def _figure(rows, cols, size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt, *plt.subplots(rows, cols, figsize=size, squeeze=False)


def _path_figure(res: DualArmResult, path: Path) -> None:
    """Fig. 9: the relative path, desired (dotted) and real; and the X_R-Y_R view of the writing
    (samples in contact)."""
    plt, fig, ax = _figure(1, 2, (11, 4.5))
    rec = res.records
    p, p_d = rec["p"] * 1e3, rec["p_d"] * 1e3
    fig.delaxes(ax[0, 0])
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.plot(*p_d.T, "k:", lw=1, label="desired")
    ax3.plot(*p.T, "r-", lw=0.8, label="real")
    ax3.set_xlabel("X_R (mm)"), ax3.set_ylabel("Y_R (mm)"), ax3.set_zlabel("Z_R (mm)")
    ax3.legend()
    ink = rec["contact_n"] > 0
    ax[0, 1].plot(p_d[:, 0], p_d[:, 1], "k:", lw=1)
    ax[0, 1].plot(np.where(ink, p[:, 0], np.nan), np.where(ink, p[:, 1], np.nan), "r-", lw=1.5)
    ax[0, 1].set_aspect("equal")
    ax[0, 1].set_xlabel("X_R (mm)"), ax[0, 1].set_ylabel("Y_R (mm)")
    ax[0, 1].set_title("in contact (ink)")
    fig.suptitle(f"{_title(res)}: relative path (seed 002 Fig. 9)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _errors_figure(res: DualArmResult, path: Path) -> None:
    """Fig. 10-like: errors of the relative position (mm) and orientation (deg) against time."""
    plt, fig, ax = _figure(2, 3, (12, 5.5))
    rec = res.records
    t = rec["t"]
    names = ("X_R", "Y_R", "Z_R", "alpha_R", "beta_R", "gamma_R")
    errs = np.hstack([rec["e"][:, :3] * 1e3, np.degrees(rec["rpy_err"])])
    for k in range(6):
        a = ax[k // 3, k % 3]
        a.plot(t, errs[:, k], lw=0.6)
        a.set_title(f"{names[k]} error ({'mm' if k < 3 else 'deg'})")
        a.set_xlabel("t (s)")
    fig.suptitle(f"{_title(res)}: tracking errors x_Rd - x_R")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _z_figure(results, path: Path) -> None:
    """Fig. 13-15: Z_R, the impedance error sigma_Z and the contact force f_R,Z for each set."""
    plt, fig, ax = _figure(3, 1, (11, 9))
    for res in results:
        rec = res.records
        t = rec["t"]
        label = f"{_title(res)} (K_Z {res.desired_stiffness_n_m:g} N/m)"
        ax[0, 0].plot(t, rec["p"][:, 2] * 1e3, lw=0.8, label=label)
        ax[1, 0].plot(t, rec["sigma_z"], lw=0.6, label=label)
        ax[2, 0].plot(t, rec["f_R"][:, 2], lw=0.8, label=label)
    first = results[0].records
    ax[0, 0].plot(first["t"], first["p_d"][:, 2] * 1e3, "k:", lw=1, label="desired")
    ax[0, 0].set_ylabel("Z_R (mm)  [Fig. 13]")
    ax[1, 0].set_ylabel("sigma_Z (N)  [Fig. 11, 14]")
    ax[2, 0].set_ylabel("f_R,Z (N)  [Fig. 12, 15]")
    ax[2, 0].set_xlabel("t (s)")
    for a in ax[:, 0]:
        a.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _row(name, ours, paper, fmt):
    return f"| {name} | {fmt.format(ours)} | {paper} |"


def summary_markdown(results) -> str:
    """The results table beside the paper's."""
    lines = ["| quantity | this simulation | seed 002 |", "| --- | --- | --- |"]
    for res in results:
        n = res.set_no
        paper_k = PAPER["realized_stiffness_n_m"][n]
        lines += [
            f"| **{_title(res)}** (K_Z {res.desired_stiffness_n_m:g} N/m) | | |",
            _row("realized stiffness (N/m)", res.realized_stiffness_n_m,
                 f"{PAPER['realized_stiffness_n_m'][n]}", "{:.2f}"),
            _row("stiffness error (%)", res.stiffness_error_pct,
                 f"{100 * (paper_k / res.desired_stiffness_n_m - 1):.2f}", "{:+.3f}"),
            _row("impedance error RMS (N), < 20 Hz", res.impedance_error_rms_n,
                 f"{PAPER['impedance_error_rms_n'][n]}", "{:.3f}"),
            _row("impedance error RMS (N), raw", res.impedance_error_rms_raw_n, "-", "{:.3f}"),
            _row("RMS error X, Y, Z (mm)", tuple(1e3 * np.array(res.rms_error_m)),
                 ", ".join(f"{1e3 * v:g}" for v in PAPER["rms_error_m"]) if n == 1 else "-",
                 "{0[0]:.4f}, {0[1]:.4f}, {0[2]:.2f}"),
            _row("RMS error alpha, beta, gamma (deg)", res.rms_error_deg,
                 ", ".join(f"{v:g}" for v in PAPER["rms_error_deg"]) if n == 1 else "-",
                 "{0[0]:.5f}, {0[1]:.5f}, {0[2]:.5f}"),
            _row("mean contact force (N)", res.contact_force_mean_n, "-", "{:.2f}"),
            _row("manipulability", (res.manipulability_min, res.manipulability_max),
                 "{:.3f} .. {:.3f}".format(*PAPER["manipulability"]), "{0[0]:.3f} .. {0[1]:.3f}"),
        ]
    return "\n".join(lines)


def _tag(res: DualArmResult) -> str:
    return f"set{res.set_no}_wire" if res.wire else f"set{res.set_no}"


def _title(res: DualArmResult) -> str:
    return f"set #{res.set_no}" + (" over the wire" if res.wire else "")


def write_report(results, out_dir) -> list[Path]:
    """report.md and the figures in out_dir; returns their paths, the markdown's first."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = ["# Dual-arm relative impedance control (seed 002), simulated", "",
          summary_markdown(results), ""]
    paths = []
    for res in results:
        for kind, draw in (("path", _path_figure), ("errors", _errors_figure)):
            name = f"{_tag(res)}_{kind}.png"
            draw(res, out / name)
            paths.append(out / name)
            md.append(f"![{_title(res)} {kind}]({name})")
    _z_figure(results, out / "z_force_sigma.png")
    paths.append(out / "z_force_sigma.png")
    md += ["![Z_R, impedance error, contact force](z_force_sigma.png)", ""]
    path = out / "report.md"
    path.write_text("\n".join(md))
    return [path, *paths]


def run_beside(set_no: int = 1, **options) -> list[DualArmResult]:
    """Set set_no model only and over the wire, in two processes: [model, wire]."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(run_dualarm, set_no, wire=w, **options) for w in (False, True)]
        return [f.result() for f in futures]
