"""`hilbridge tune --report DIR`: report.md and a self-contained report.html (figures inlined) with
PNG figures (matplotlib, Agg backend) next to them.

Sections: the methods' table; step responses predicted vs measured; control effort; Bode plot of
each loop with its margins; closed-loop poles; the experiments (open-loop step and its fit, relay
cycle); what each method trades; seed 004 reproduced (host.tuning.seed).
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from host.tuning import discrete, seed
from host.tuning.discrete import FirmwareLoop
from host.tuning.gains import PID

TRADES = {
    "zn-open": (
        "Ziegler-Nichols reaction curve: one open-loop PWM step, fitted to an integrating "
        "first-order-plus-dead-time model, and the 1942 table (P 1/a; PI 0.9/a, Ti = 3.3 L; PID "
        "1.2/a, Ti = 2 L, Td = L/2, a = R L). Cheap and model-free, but tuned for quarter-"
        "amplitude decay: expect large overshoot and a phase margin well under 45 deg; on a fast "
        "motor the apparent dead time is a few ticks, so the fit's L (and with it every gain) is "
        "sensitive to the sampling and the encoder's quantisation."
    ),
    "zn-closed": (
        "Ziegler-Nichols ultimate-gain rule (Kp = 0.6 Ku, Ti = Tu/2, Td = Tu/8) with Ku, Tu from "
        "the sampled model's gain margin. Fastest rise of the five; the price is the smallest "
        "margins (a few dB of gain margin, single-digit phase margin on the 1 kHz loop), ringing, "
        "and the largest PWM: it is the design nearest to saturation and to instability."
    ),
    "relay": (
        "Astrom-Hagglund relay test on the device (Goal PWM +-d with hysteresis, run from the "
        "host) then the gentler Tyreus-Luyben rule (Kp = Ku/2.2, Ti = 2.2 Tu, Td = Tu/6.3). No "
        "model needed and robust margins; the identified Ku, Tu are those of the loop the host "
        "closes through the link, i.e. the plant plus the link's sampling delay, so the gains come "
        "out gentler than the plant alone would allow (slower rise, little overshoot)."
    ),
    "pole": (
        "Pole placement (seed 004 IV.ii): Ki, Kd from the chosen Kp so that the dominant pair "
        "sits where the overshoot and settling specification puts it; Kp is the smallest "
        "non-negative one whose remaining poles are 3x further left. Response shape by design, "
        "but it needs a model and ignores the zeros the PID adds, so the overshoot comes out "
        "above the second-order figure asked for."
    ),
    "margin": (
        "Loop shaping like MATLAB's pidtune: the phase margin asked for at the largest crossover "
        "where the sampled loop keeps GM >= 6 dB and Ms <= 2. Robustness by design (the margin "
        "holds on the discretised loop within 1 deg); the step's shape follows from it, with a "
        "slower integral tail than the pole-placement design."
    ),
    "coefficient-match": (
        "Seed 004's table 1 (which the seed calls Z-N): the PID numerator Kd (s^2 + Kp/Kd s + "
        "Ki/Kd) matched to a second-order prototype s^2 + 2 zeta w s + w^2, so Ki = Kp w/(2 zeta), "
        "Kd = Kp/(2 zeta w). It places the controller's zeros and nothing else: the plant enters "
        "only through the choice of w (the seed's sqrt(K), the torque constant read as rad^2/s^2), "
        "so neither margins nor the response are designed. On a fast motor at 1 kHz the "
        "derivative it asks for is far too large."
    ),
}


@dataclass
class Context:
    plant: object
    label: str
    device: str
    spec: object
    step_counts: float
    results: list
    open_loop: tuple | None = None  # (pwm, t, counts) of the zn-open experiment
    relay: object | None = None  # RelayResult
    fw: FirmwareLoop = FirmwareLoop()


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _layout(fig, left=0.7, right=0.2, bottom=0.55, top=0.4, wgap=0.8, hgap=0.8) -> None:
    """Fixed margins and gaps between the axes, in inches (tight_layout measured every text's
    extent for them: a third of each figure's time)."""
    width, height = fig.get_size_inches()
    rows, cols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    ax_w = (width - left - right - (cols - 1) * wgap) / cols
    ax_h = (height - bottom - top - (rows - 1) * hgap) / rows
    fig.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=wgap / ax_w,
        hspace=hgap / ax_h,
    )


def _save(fig, path: Path, **layout) -> None:
    """_layout(fig, **layout), save at the report's resolution and close."""
    _layout(fig, **layout)
    fig.savefig(path, dpi=90)
    _plt().close(fig)


def _designed(ctx: Context) -> list:
    return [r for r in ctx.results if r.pid is not None]


def _grid(plt, n: int, title: str):
    cols = min(n, 3)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig, list(axes.flat)


def fig_responses(ctx: Context, steps_path: Path, effort_path: Path) -> None:
    """The step responses and the control effort, predicted vs measured, one panel per method:
    one figure drawn twice (its axes, and the tick objects matplotlib makes for them, serve
    both)."""
    plt = _plt()
    res = _designed(ctx)
    fig, axes = _grid(plt, len(res), "")
    _layout(fig, top=0.6, hgap=0.75, wgap=0.75)
    for effort, path in ((False, steps_path), (True, effort_path)):
        fig.suptitle(("Control effort" if effort else "Step response") + ": predicted vs measured")
        drawn = []
        for ax, r in zip(axes, res, strict=False):
            p = r.response
            y = p.u if effort else p.y
            drawn += ax.plot(p.t * 1e3, y, color="C0", label="predicted", lw=1.6)
            if r.measured is not None:
                m = r.measured
                y = m.u if effort else m.y
                drawn += ax.plot(
                    m.t * 1e3, y, ".", color="C1", ms=2.5, label="measured", alpha=0.7
                )
            if effort:
                drawn += [
                    ax.axhline(s * ctx.fw.pwm_limit, color="0.5", ls=":", lw=1) for s in (1, -1)
                ]
            else:
                drawn.append(ax.axhline(ctx.step_counts, color="0.5", ls="--", lw=1))
            sub = f"mismatch {r.mismatch_pct:.2f} %" if r.mismatch_pct is not None else "predicted"
            ax.set_title(f"{r.method}: {sub}", fontsize=10)
            ax.set_xlabel("time (ms)")
            ax.set_ylabel("PWM (885 = 100 %)" if effort else "position (counts)")
            ax.grid(True, alpha=0.3)
            ax.relim()
            ax.autoscale_view()
        drawn.append(axes[0].legend(fontsize=8))
        fig.savefig(path, dpi=90)
        for artist in drawn:
            artist.remove()
    plt.close(fig)


def fig_bode(ctx: Context, path: Path) -> None:
    plt = _plt()
    fig, (am, ap) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    nyq = math.pi / ctx.fw.dt_s
    w = np.geomspace(1.0, nyq * 0.999, 800)
    for r in _designed(ctx):
        h = discrete.SampledLoop.of(ctx.plant, r.pid, ctx.fw).at(w)
        mag = 20 * np.log10(np.abs(h))
        ph = np.degrees(np.unwrap(np.angle(h)))
        ph -= 360.0 * np.round((ph[0] + 90.0) / 360.0)  # start near -90 (integrator)
        (line,) = am.semilogx(w, mag, label=r.method)
        ap.semilogx(w, ph, color=line.get_color())
        wc = r.loop.wc_rad_s
        if math.isfinite(wc) and wc > 0:
            ap.plot([wc], [-180 + r.loop.pm_deg], "o", color=line.get_color(), ms=5)
            ap.annotate(
                f"PM {r.loop.pm_deg:.0f}",
                (wc, -180 + r.loop.pm_deg),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
                color=line.get_color(),
            )
        wpc = r.loop.wpc_rad_s
        if math.isfinite(r.loop.gm_db) and math.isfinite(wpc) and 0 < wpc < nyq:
            am.plot([wpc], [-r.loop.gm_db], "s", color=line.get_color(), ms=5)
    am.axhline(0, color="k", lw=0.8)
    ap.axhline(-180, color="k", lw=0.8)
    am.set_ylabel("|L| (dB)")
    ap.set_ylabel("arg L (deg)")
    ap.set_xlabel(f"frequency (rad/s), up to Nyquist {nyq:.0f} rad/s")
    am.set_ylim(-40, 60)
    ap.set_ylim(-300, -60)
    am.legend(fontsize=8, ncol=3)
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    fig.suptitle(
        "Loop gain L(z) = C(z) G(z) on the 1 kHz loop\n(dots: phase margin at the "
        "crossover; squares: gain margin at the phase crossover)",
        fontsize=10,
    )
    _save(fig, path, left=0.8, top=0.7, hgap=0.2)


def fig_poles(ctx: Context, path: Path) -> None:
    """Closed-loop poles of the sampled loops, mapped to s = ln(z)/dt (readable near z = 1)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    markers = "os^Dv"
    for i, r in enumerate(_designed(ctx)):
        z = r.loop.poles
        z = z[np.abs(z) > 1e-9]
        s = np.log(z.astype(complex)) / ctx.fw.dt_s
        s = s[np.abs(s.imag) < 0.9 * math.pi / ctx.fw.dt_s]  # z < 0: sampling artefacts
        ax.plot(s.real, s.imag, markers[i % 5], mfc="none", label=r.method)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xscale("symlog", linthresh=50)
    ax.set_xlabel("Re s (1/s), symlog")
    ax.set_ylabel("Im s (rad/s)")
    ax.set_title(
        "Closed-loop poles (discrete loop, s = ln z / dt; poles at z < 0 not shown)", fontsize=10
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path, left=0.8)


def fig_experiments(ctx: Context, path: Path) -> bool:
    plt = _plt()
    panels = [p for p in (ctx.open_loop, ctx.relay) if p is not None]
    if not panels:
        return False
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.6), squeeze=False)
    axes = list(axes.flat)
    if ctx.open_loop is not None:
        from host.tuning import fopdt

        pwm, t, y = ctx.open_loop
        ax = axes.pop(0)
        ax.plot(t * 1e3, y, ".", ms=2.5, label="recorded")
        fit = fopdt.ipdt_fit(t, y, pwm)
        ax.plot(
            t * 1e3,
            fit.response(t, pwm),
            label=(f"IPDT fit: Kv {fit.Kv:.4g}, L {fit.L * 1e3:.2f} ms, T {fit.T * 1e3:.2f} ms"),
        )
        ax.set_title(f"open-loop step, Goal PWM 0 -> {pwm:g} (mode 16)", fontsize=10)
        ax.set_xlabel("time (ms)")
        ax.set_ylabel("counts")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    if ctx.relay is not None:
        rl = ctx.relay
        ax = axes.pop(0)
        ax.plot(rl.t * 1e3, rl.y, lw=1, label="position - r (counts)")
        ax2 = ax.twinx()
        ax2.step(rl.t * 1e3, rl.u, where="post", color="C1", lw=0.8, alpha=0.6)
        ax2.set_ylabel("PWM", color="C1")
        ax.set_title(
            f"relay d={rl.d:g}, eps={rl.eps:g}: Ku {rl.Ku:.3g}, Tu {rl.Tu * 1e3:.1f} ms, "
            f"loop delay {rl.loop_delay_s * 1e3:.2f} ms",
            fontsize=9,
        )
        ax.set_xlabel("time (ms)")
        ax.set_ylabel("counts")
        ax.grid(True, alpha=0.3)
    _save(fig, path, right=0.75 if ctx.relay is not None else 0.2)
    return True


def fig_seed(found: seed.Findings, path: Path) -> None:
    plt = _plt()
    fig, axes = _grid(plt, len(found.runs), "Seed 004 gains on the seed's motor, in the "
                                            "firmware's units (200-count step)")
    for ax, run in zip(axes, found.runs, strict=False):
        p = run.predicted
        ax.plot(p.t * 1e3, p.y, label="seed004 model (predicted)")
        if run.measured is not None:
            ax.plot(run.measured.t * 1e3, run.measured.y, ".", ms=2, label="emulator (measured)")
        ax.axhline(found.step_counts, color="0.5", ls="--", lw=1)
        ax.set_title(f"{run.name}: {'stable' if run.check.stable else 'UNSTABLE'}", fontsize=10)
        ax.set_xlabel("time (ms)")
        ax.set_ylabel("counts")
        lim = max(3 * found.step_counts, float(np.max(np.abs(p.y[: p.y.size // 3]))))
        ax.set_ylim(-lim, lim)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    _save(fig, path, top=0.65, wgap=0.75, hgap=0.75)


# -- text ----------------------------------------------------------------------------------------


def _f(x, spec=".3g"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-" if x is None or math.isnan(x) else ("inf" if x > 0 else "-inf")
    return format(x, spec)


def method_rows(ctx: Context) -> tuple[list[str], list[list[str]]]:
    head = [
        "method",
        "rule",
        "Kp",
        "Ki",
        "Kd",
        "P/I/D table",
        "PM deg",
        "GM dB",
        "wc rad/s",
        "rise ms",
        "overshoot %",
        "settling ms",
        "ss err",
        "u peak",
        "mismatch %",
    ]
    rows = []
    for r in ctx.results:
        if r.pid is None:
            rows.append([r.method, "error: " + r.error] + [""] * (len(head) - 2))
            continue
        d = r.as_dict()
        tab = d["table"]
        m, p = r.measured_step, r.step

        def both(a, b, scale=1.0, spec=".1f", m=m):
            return _f(a * scale, spec) + ("" if m is None else " / " + _f(b * scale, spec))

        rows.append(
            [
                r.method,
                r.pid.method,
                _f(r.pid.kp, ".4g"),
                _f(r.pid.ki, ".4g"),
                _f(r.pid.kd, ".4g"),
                "out of range" if "error" in tab else "/".join(str(v) for v in tab.values()),
                _f(r.loop.pm_deg, ".1f"),
                _f(r.loop.gm_db, ".1f"),
                _f(r.loop.wc_rad_s, ".0f"),
                both(p.rise_s, m and m.rise_s, 1e3),
                both(p.overshoot_pct, m and m.overshoot_pct),
                both(p.settling_s, m and m.settling_s, 1e3, ".0f"),
                both(p.steady_state_error, m and m.steady_state_error, 1, ".2f"),
                both(p.u_peak, m and m.u_peak, 1, ".0f"),
                _f(r.mismatch_pct, ".2f") + (" (saturated)" if r.saturated else ""),
            ]
        )
    return head, rows


def _table1_text(t1) -> str:
    """The paragraph on Table 1's arithmetic (host.tuning.coefficient_match)."""
    from host.tuning import coefficient_match as cm

    def gains(row):
        parts = []
        for name, exact, cut, printed, holds in zip(("Kp", "Ki", "Kd"), row.recomputed, row.cut,
                                                    row.printed, row.holds, strict=True):
            value = (f"{float(exact):.8g}" if exact == cut
                     else f"{float(exact):.7f} (cut: {float(cut):g})")
            parts.append(f"{name} {value}: " + (f"= printed {printed:g}" if holds
                                                else f"printed {printed:g}, does NOT follow"))
        return "; ".join(parts)

    lo, hi = (float(a) for a in t1.alpha_for_printed_kd)
    gap = 100.0 * (t1.limits.printed[2] / float(t1.limits.recomputed[2]) - 1.0)
    return (
        "**Table 1 (section IV.i): coefficient matching, not Ziegler-Nichols.** The seed writes "
        "the PID as Kd (s^2 + Kp/Kd s + Ki/Kd)/s and matches it to the prototype w^2/(s^2 + "
        "2 eps w s + w^2): w^2 = Ki/Kd, 2 eps w = Kp/Kd, so Ki = Kp w/(2 eps) and Kd = "
        f"Kp/(2 eps w): the controller's zeros at the prototype's poles. Kp = {cm.TABLE1_KP}, "
        f"eps = {cm.TABLE1_ZETA}, w = {cm.TABLE1_WN} (sqrt({cm.SEED_K}) = "
        f"{t1.wn_unrounded:.6f}, the numerator K of theta/V: the torque constant 26.1 mNm/A "
        f"read as rad^2/s^2). Recomputed in exact rationals, plant row: {gains(t1.plant)}. "
        f"Limits row (Ki = eps w/(2 eps_plant), Kd = alpha/(2 eps_plant w), eps = "
        f"{cm.TABLE1_EPS}, alpha = {cm.TABLE1_ALPHA}): {gains(t1.limits)}. The seed cuts its "
        "digits (3.0950170 printed 3.09501; rounding gives 3.09502). The printed limits Kd is "
        f"{gap:.2f} % above what its inputs give; it is what alpha = {lo:.6f}..{hi:.6f} gives "
        f"(printed {cm.TABLE1_ALPHA}, cut), or w = sqrt({cm.SLIP_K}) (0.0261 read as "
        f"{cm.SLIP_K}: alpha/(2 w) = {t1.slip_kd:.7f}, rounded): our readings, the seed says "
        "neither, nor what eps and alpha limit. `hilbridge tune --methods coefficient-match` "
        "runs the rule on any plant (Kp, w, zeta: --match-kp, --match-wn, --match-zeta; by "
        "default the seed's choice on a motor)."
    )


def _tail(resp, u_limit: float) -> str:
    """The end of a step (its last tenth): mean position, peak-to-peak, time at the PWM limit."""
    n = max(1, resp.y.size // 10)
    y, u = resp.y[-n:], resp.u[-n:]
    sat = 100.0 * float(np.mean(np.abs(u) >= u_limit))
    return (f"{float(np.mean(y)):.0f} +- {float(np.ptp(y)) / 2:.0f} counts, PWM at its limit "
            f"{sat:.0f} % of the time")


def _table1_runs_text(found: seed.Findings, u_limit: float) -> str:
    """What Table 1's gains did on the seed's motor (from the runs, not assumed)."""
    parts = []
    for run in (r for r in found.runs if r.name.startswith("table 1")):
        what = "stable" if run.check.stable else "UNSTABLE"
        lost = f", but rounds {' and '.join(run.lost)} to 0" if run.lost else ""
        fits = ("does not fit the control table" if isinstance(run.table, str)
                else f"fits the control table's ranges{lost}")
        end = f"the step ends at {_tail(run.predicted, u_limit)} (predicted)"
        if run.measured is not None:
            diff = run.mismatch_pct(found.step_counts)
            end += ("; the emulated firmware's step is the same, count for count" if diff == 0
                    else f"; on the emulator {_tail(run.measured, u_limit)} (RMS difference "
                         f"{diff:.2f} % of the step)")
        parts.append(f"the {run.name.removeprefix('table 1 ')} row {fits}; the sampled loop is "
                     f"{what} (PM {run.check.pm_deg:.1f} deg, GM {_f(run.check.gm_db, '.1f')} "
                     f"dB) and {end}")
    plant_row = next(r for r in found.runs if r.name == "table 1 plant")
    held = plant_row.fw if isinstance(plant_row.table, str) else PID.from_table(plant_row.table)
    no_d = discrete.check(found.loop_plant, PID(held.kp, held.ki, 0.0))
    return (f"**Table 1's gains on the seed's motor** ({found.step_counts:g}-count step, "
            f"{found.runs[0].predicted.t[-1] * 1e3:.0f} ms): " + "; ".join(parts) + ". Its "
            "zeros sit at s = -0.16 rad/s whatever the plant, and the derivative Kp/(2 eps w) "
            f"is what breaks the loop: the same Kp with Kd = 0 is "
            f"{'stable' if no_d.stable else 'UNSTABLE'} (PM {no_d.pm_deg:.1f} deg). As with the "
            "Ziegler-Nichols gains, a 1 kHz loop on a 6 ms motor cannot carry that derivative: "
            "the loop runs away into a limit cycle at the PWM limit, short of the goal.")


def seed_text(found: seed.Findings) -> list[str]:
    """Paragraphs (markdown) of the seed reproduction."""
    out = [] if found.table1 is None else [_table1_text(found.table1)]
    zn_lines = []
    for L, T, printed, pid in found.zn_rows:
        zn_lines.append(
            f"L = {L:g} s, T = {T:g} s: seed Kp {printed[0]:g}, Ki {printed[1]:g}, Kd "
            f"{printed[2]:g}; recomputed (table 2, PID row, K = 1) Kp {pid.kp:.4f}, Ki "
            f"{pid.ki:.4f}, Kd {pid.kd:.4f}"
        )
    out.append(
        "**Ziegler-Nichols numbers (section IV.i).** " + "; ".join(zn_lines) + ". They "
        "hold, but only for a process gain K = 1: table 2 leaves K out (in general every "
        "gain divides by K)."
    )
    rc = found.reaction
    out.append(
        "**Where L and T come from.** The seed's L and T are seconds; the seed motor's own "
        f"reaction curve (IPDT fit of the model's V -> rad step) has Kv = {rc.Kv:.4g} rad/s/V, "
        f"dead time L = {rc.L * 1e3:.3f} ms and lag T = {rc.T * 1e3:.2f} ms (apparent dead time "
        f"{(rc.L + rc.T) * 1e3:.2f} ms): the seed's L, T are not this motor's, and the motor "
        "transfer function of its section III is not either: printed "
        "0.0261/(s[1.537e-8 s^2 + 4.125e-4 s + 0.020064]); with its own table (J = 5.8 g cm^2 = "
        "5.8e-7 kg m^2) the coefficients are J L = 1.537e-10, J R = 4.118e-6 and Kt Ke = 6.80e-4."
    )
    pp = ", ".join(_f(p.real, ".6g") for p in np.sort_complex(found.pole_poles))
    pm = ", ".join(f"{p:.4g}" for p in found.pole_poles_motor)
    out.append(
        "**Pole-placement example (section IV.ii).** Kp = 50, Ki = -2406.44, Kd = -1.012 on the "
        f"seed's T.F = 1/(s^2 + 26834.23 s + 1305596.1277): closed-loop poles {pp} -- one is in "
        "the right half plane, so the loop is unstable (it drifts away slowly, which a short "
        "simulation hides; the seed's 'response time 0.0234' cannot be the response of this loop). "
        f"On the real motor model (theta/V, with its integrator) the same gains give poles {pm}: "
        "unstable too. Negative integral and derivative gains cannot be written to the control "
        "table (Position I/D Gain are 0..16383), so the firmware cannot run them at all."
    )
    lines = []
    for run in found.runs:
        tab = run.table if isinstance(run.table, str) else "/".join(map(str, run.table.values()))
        m = seed.figures(run, found.step_counts)
        fig = ""
        if m is not None and run.check.stable:
            fig = f", rise {m.rise_s * 1e3:.1f} ms, overshoot {m.overshoot_pct:.1f} %"
        meas = "" if run.measured is None else "; measured on the emulator (lockstep)"
        lost = f" ({', '.join(run.lost)} rounded to 0)" if run.lost else ""
        lines.append(
            f"- {run.name}: SI Kp {run.si.kp:.4g} V/rad, Ki {run.si.ki:.4g} V/(rad s), Kd "
            f"{run.si.kd:.4g} V s/rad -> firmware Kp {run.fw.kp:.4g} PWM/count, Ki "
            f"{run.fw.ki:.4g} PWM/(count s), Kd {run.fw.kd:.4g} PWM s/count; table {tab}{lost}; "
            f"sampled loop {'stable' if run.check.stable else 'UNSTABLE'} (PM "
            f"{run.check.pm_deg:.1f} deg){fig}{meas}. {run.note}"
        )
    out.append(
        "**The seed's gains on the seed's motor, correct units.** The seed's gains are for "
        "theta/V (V/rad); the firmware's loop plant is c theta/V with c = counts/rad x V_supply / "
        "885, so the same controller is C/c in the firmware's units:\n\n"
        + "\n".join(lines)
        + "\n\nThe Ziegler-Nichols gains, designed for a process with seconds of dead time, put a "
        "derivative of ~0.4 PWM s/count on a motor with a 6 ms time constant at 1 kHz: the "
        "sampled loop is unstable and the step rings at the PWM limit, in the prediction and on "
        "the emulator alike. The seed's numbers do not hold for its motor."
    )
    if any(r.name.startswith("table 1") for r in found.runs):
        out.append(_table1_runs_text(found, FirmwareLoop().pwm_limit))
    return out


def _md_table(head, rows) -> str:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _html_table(head, rows) -> str:
    th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    trs = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{trs}</table>"


def _md_to_html(text: str) -> str:
    """The few markdown forms the paragraphs use: **bold** lead-ins and '- ' bullet lines."""
    import re

    parts = []
    for block in text.split("\n\n"):
        esc = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", html.escape(block))
        if all(line.startswith("- ") for line in esc.splitlines()):
            items = "".join(f"<li>{line[2:]}</li>" for line in esc.splitlines())
            parts.append(f"<ul>{items}</ul>")
        else:
            parts.append(f"<p>{esc}</p>")
    return "".join(parts)


def write(out_dir: Path, ctx: Context, emulator=None) -> list[Path]:
    """Write the report into out_dir; returns [report.md, report.html]. emulator: a factory
    (host.cli.emulators.lockstep_emulator) to measure the seed's gains on, or None (model only)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = []
    fig_responses(ctx, out_dir / "steps.png", out_dir / "effort.png")
    figs.append(("steps.png", "Step responses, predicted (line) vs measured (dots)"))
    figs.append(("effort.png", "Control effort (PWM), predicted vs measured"))
    fig_bode(ctx, out_dir / "bode.png")
    figs.append(("bode.png", "Bode plot of each loop with its phase margin"))
    fig_poles(ctx, out_dir / "poles.png")
    figs.append(("poles.png", "Closed-loop poles"))
    if fig_experiments(ctx, out_dir / "experiments.png"):
        figs.append(("experiments.png", "The experiments: open-loop step and relay test"))
    found = seed.reproduce(ctx.step_counts, emulator=emulator)
    fig_seed(found, out_dir / "seed004.png")

    head, rows = method_rows(ctx)
    s = ctx.spec
    intro = (
        f"Plant: {ctx.label}. Device: {ctx.device}. Step: {ctx.step_counts:g} counts, no profile. "
        f"Specification: {s.kind}, phase margin {s.pm_deg:g} deg, crossover "
        f"{'chosen' if s.wc is None else f'{s.wc:g} rad/s'}, overshoot {s.overshoot_pct:g} %, "
        f"settling {'from the margin design' if s.settling_s is None else f'{s.settling_s:g} s'}."
        " Gains in the firmware's units (PWM per count); the table column is the raw Position "
        "P/I/D Gain (Kp = P/128, Ki = I/16, Kd = D/16384). Figures with two values are "
        "predicted / measured; mismatch is RMS(predicted - measured) as % of the step."
    )
    relay_note = ""
    if ctx.relay is not None:
        r = ctx.relay
        relay_note = (
            f"Relay test: d = {r.d:g} PWM, eps = {r.eps:g} counts -> Ku = {r.Ku:.4g} PWM/count, "
            f"Tu = {r.Tu * 1e3:.2f} ms; the host closed the relay loop with a mean delay of "
            f"{r.loop_delay_s * 1e3:.2f} ms (sample to applied PWM), which the limit cycle "
            "includes."
        )
    trades = [f"**{m}.** {TRADES[m]}" for m in TRADES if any(r.method == m for r in ctx.results)]
    seed_paras = seed_text(found)

    md = ["# hilbridge tune report", "", intro, "", _md_table(head, rows), ""]
    if relay_note:
        md += [relay_note, ""]
    for name, cap in figs:
        md += [f"## {cap}", "", f"![{cap}]({name})", ""]
    md += ["## What each method trades", ""] + [t + "\n" for t in trades]
    md += ["## Seed 004 reproduced", ""] + [p + "\n" for p in seed_paras]
    md += ["![Seed 004 gains on the seed motor](seed004.png)", ""]
    md_path = out_dir / "report.md"
    md_path.write_text("\n".join(md))

    def img(name, cap):
        data = base64.b64encode((out_dir / name).read_bytes()).decode()
        return (
            f'<figure><img alt="{html.escape(cap)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(cap)}</figcaption></figure>"
        )

    body = [f"<h1>hilbridge tune report</h1><p>{html.escape(intro)}</p>", _html_table(head, rows)]
    if relay_note:
        body.append(f"<p>{html.escape(relay_note)}</p>")
    for name, cap in figs:
        body.append(f"<h2>{html.escape(cap)}</h2>{img(name, cap)}")
    body.append("<h2>What each method trades</h2>" + "".join(_md_to_html(t) for t in trades))
    body.append("<h2>Seed 004 reproduced</h2>" + "".join(_md_to_html(p) for p in seed_paras))
    body.append(img("seed004.png", "Seed 004 gains on the seed motor"))
    style = (
        "body{font-family:sans-serif;max-width:1300px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #bbb;padding:3px 6px}"
        "img{max-width:100%}figcaption{font-size:12px;color:#555}"
    )
    html_path = out_dir / "report.html"
    html_path.write_text(
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>hilbridge tune report</title>"
        f"<style>{style}</style></head><body>{''.join(body)}</body></html>"
    )
    return [md_path, html_path]
