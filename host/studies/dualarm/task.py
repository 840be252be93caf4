"""The writing task of seed 002 section III-B: the tool writes "JOY" in the X_R-Y_R plane of the
plate, 0-66 s, from fifth-order polynomial segments, orientation [alpha, beta, gamma] =
[pi, 0, 0] throughout (the tool's axis against the plate's normal).

Each segment is a line or a circular arc traversed rest to rest with the quintic
    s(tm) = 10 tm^3 - 15 tm^4 + 6 tm^5,   tm = (t - t0) / (t1 - t0)
(host/trajectory.py has the same shape without its second derivative, which the impedance
law's feed-forward x_Rd'' needs). The paper's 27 segments are not given; this task has 22
(docs/dualarm.md draws them): five pen-down strokes (J's bar, J's stem and hook, O, Y's left
arm and stem, Y's right arm) with a descent before and a lift after each, so ten contact
transitions as in the paper, timed so that the paper's steady intervals (t = 8-10, 16-22,
30-40, 48-52, 58-60 s) fall inside strokes. Free flight at Z_R = plate surface + 20 mm; in
contact the desired Z_R is 15 mm past the surface ("set to exceed the position of the plate").
Lengths in m, Sigma_R coordinates (its origin under the plate's centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.studies.dualarm.relative import rpy_matrix

ORIENTATION_RPY = (np.pi, 0.0, 0.0)
STEADY_WINDOWS_S = ((8.0, 10.0), (16.0, 22.0), (30.0, 40.0), (48.0, 52.0), (58.0, 60.0))
DURATION_S = 66.0
FREE_ABOVE_M = 0.020
PRESS_BELOW_M = 0.015


def quintic(tm):
    """s, ds/dtm, d2s/dtm2 of the rest-to-rest quintic (tm clipped to [0, 1])."""
    tm = np.clip(tm, 0.0, 1.0)
    return (tm**3 * (10.0 - 15.0 * tm + 6.0 * tm * tm), 30.0 * tm * tm * (1.0 - tm) ** 2,
            60.0 * tm * (1.0 - tm) * (1.0 - 2.0 * tm))


@dataclass(frozen=True)
class Line:
    start: tuple[float, float, float]
    end: tuple[float, float, float]

    def at(self, s):
        """Point, d/ds and d2/ds2 at path parameter s in [0, 1]."""
        a, b = np.asarray(self.start), np.asarray(self.end)
        return a + (b - a) * s, b - a, np.zeros(3)

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.subtract(self.end, self.start)))


@dataclass(frozen=True)
class Arc:
    """Circle of `radius` about `centre` (x, y) at height z, from angle a0 to a1 (rad)."""

    centre: tuple[float, float]
    radius: float
    a0: float
    a1: float
    z: float

    def at(self, s):
        span = self.a1 - self.a0
        a = self.a0 + span * s
        c, sn = np.cos(a), np.sin(a)
        p = np.array([self.centre[0] + self.radius * c, self.centre[1] + self.radius * sn,
                      self.z])
        dp = self.radius * span * np.array([-sn, c, 0.0])
        ddp = -self.radius * span**2 * np.array([c, sn, 0.0])
        return p, dp, ddp

    @property
    def start(self):
        return tuple(self.at(0.0)[0])

    @property
    def end(self):
        return tuple(self.at(1.0)[0])

    @property
    def length_m(self) -> float:
        return abs(self.a1 - self.a0) * self.radius


@dataclass(frozen=True)
class Segment:
    t0: float
    t1: float
    path: Line | Arc
    contact: bool


@dataclass(frozen=True)
class Reference:
    """Desired relative pose, twist and its rate at one instant (Sigma_R)."""

    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    a: np.ndarray


class WritingTask:
    """Piecewise quintic relative trajectory; before the first segment and between segments the
    reference holds still."""

    def __init__(self, segments: list[Segment], orientation_rpy=ORIENTATION_RPY):
        for prev, seg in zip(segments, segments[1:], strict=False):
            if seg.t0 < prev.t1 - 1e-12:
                raise ValueError(f"segments overlap at t = {seg.t0:g} s")
            if not np.allclose(prev.path.end, seg.path.start, atol=1e-9):
                raise ValueError(f"the path jumps at t = {seg.t0:g} s")
        self.segments = segments
        self.R = rpy_matrix(orientation_rpy)
        self._t0 = np.array([s.t0 for s in segments])

    @property
    def duration_s(self) -> float:
        return self.segments[-1].t1

    def __call__(self, t: float) -> Reference:
        k = int(np.searchsorted(self._t0, t, side="right")) - 1
        seg = self.segments[max(k, 0)]
        T = seg.t1 - seg.t0
        s, ds, dds = quintic((t - seg.t0) / T)
        p, dp, ddp = seg.path.at(s)
        v = np.zeros(6)
        a = np.zeros(6)
        v[:3] = dp * ds / T
        a[:3] = ddp * (ds / T) ** 2 + dp * dds / T**2
        return Reference(p, self.R, v, a)

    def in_contact(self, t: float) -> bool:
        """Whether the reference is a pen-down stroke at t (descents and lifts are not)."""
        return any(s.contact and s.t0 <= t <= s.t1 for s in self.segments)


def joy_task(surface_z_m: float) -> WritingTask:
    """The 22-segment "JOY" of this study for a plate surface at Z_R = surface_z_m."""
    up, down = surface_z_m + FREE_ABOVE_M, surface_z_m - PRESS_BELOW_M
    mm = 1e-3
    strokes = [  # (descent t0, t1), [(t1 of each piece, piece)], lift t1
        ((3.0, 6.0), [(11.0, ("line", (-90, 30), (-50, 30)))], 12.2),
        ((13.5, 15.0), [(18.5, ("line", (-70, 30), (-70, -15))),
                        (22.1, ("arc", (-85, -15), 15, 0.0, -np.pi))], 23.2),
        ((26.8, 28.4), [(41.0, ("arc", (0, 0), 30, 0.75 * np.pi, 2.75 * np.pi))], 42.1),
        ((45.0, 46.6), [(49.6, ("line", (50, 30), (75, 0))),
                        (52.5, ("line", (75, 0), (75, -30)))], 53.7),
        ((55.9, 57.2), [(61.0, ("line", (75, 0), (100, 30)))], 62.2),
    ]

    def piece(spec, z):
        if spec[0] == "line":
            (x0, y0), (x1, y1) = spec[1], spec[2]
            return Line((x0 * mm, y0 * mm, z), (x1 * mm, y1 * mm, z))
        _, c, r, a0, a1 = spec
        return Arc((c[0] * mm, c[1] * mm), r * mm, a0, a1, z)

    segments: list[Segment] = []
    here = None
    for (d0, d1), pieces, lift in strokes:
        first = piece(pieces[0][1], down)
        above = (first.start[0], first.start[1], up)
        if here is not None:
            segments.append(Segment(segments[-1].t1, d0, Line(here, above), False))
        segments.append(Segment(d0, d1, Line(above, first.start), False))
        t = d1
        for t_end, spec in pieces:
            p = piece(spec, down)
            segments.append(Segment(t, t_end, p, True))
            t = t_end
        end = segments[-1].path.end
        here = (end[0], end[1], up)
        segments.append(Segment(t, lift, Line(end, here), False))
    segments.append(Segment(segments[-1].t1, DURATION_S, Line(here, (0.0, 0.0, up)), False))
    return WritingTask(segments)
