"""A tuning session as `hilbridge tune` runs it, callable from Python: a plant, the design methods,
their experiments and verification steps on a device (or none: predictions only), the report.

    from host.tuning.session import plant_source, tune
    src = plant_source(motor="seed004")
    out = tune(src, device=dev)                  # dev: a connected host.device.Device
    for r in out.results:
        print(r.method, r.pid, r.loop.pm_deg, r.mismatch_pct)

The lockstep emulator is the CLI's (host.cli.emulators.lockstep_emulator: only the CLI starts a
sim_device); pass it, or any factory drives -> context manager of a Device, as `emulator`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from host.errors import RobotDescriptionError, UsageError
from host.tuning import METHODS


@dataclass
class PlantSource:
    """A plant to tune: the loop plant, a label, the drives an emulator needs (None for a bare
    transfer function), the Dynamixel ID to tune and the drive of that joint (None for a
    transfer function: what tune(robust=...) perturbs)."""

    g: object
    label: str
    drives: list | None
    dxl_id: int
    drive: object | None = None


def joint_drive(joint):
    """A robot joint's drive, built as the emulator builds it (motor_models.robot.joint_drive)."""
    from motor_models.robot import RobotDescriptionError
    from motor_models.robot import joint_drive as drive_of

    if joint.motor is None:
        raise UsageError(f"joint {joint.name} names no motor: there is no model to tune")
    try:
        return drive_of(joint.motor, joint.gear_ratio, joint.counts_per_rev, f"joint {joint.name}")
    except RobotDescriptionError as exc:
        raise UsageError(str(exc)) from None


def plant_source(
    motor: str | None = None,
    robot: str | Path | None = None,
    joint: str | int | None = None,
    tf: Sequence[str] | None = None,
    dxl_id: int | None = None,
) -> PlantSource:
    """The plant of a motor preset, of a robot description's joint (its ID or name: its motor
    preset and gear ratio; the robot's drives when its motors sit on IDs 1..N), or of transfer
    function coefficients tf = (num, den), counts per PWM unit, highest power first (text as
    the CLI takes it). UsageError "plant: ..." naming what is wrong (RobotDescriptionError for a
    robot description that cannot be read)."""
    from host.robot import load_robot
    from host.tuning import plant as tune_plant
    from motor_models.presets import get_drive

    if robot and not motor:
        if joint is None:
            raise UsageError("plant: a robot needs a joint (its ID or name)")
        try:
            rob = load_robot(robot)
        except RobotDescriptionError as exc:  # the file's fault, not the call's
            raise RobotDescriptionError(f"plant: {exc}") from None
    try:
        if motor:
            drive = get_drive(motor)
            return PlantSource(tune_plant.from_drive(drive), motor, [drive], dxl_id or 1, drive)
        if robot:
            key = int(joint) if isinstance(joint, int) or joint.isdigit() else joint
            j = rob.joint(key)
            drives = None
            if rob.ids == list(range(1, len(rob.ids) + 1)) and all(x.motor for x in rob.joints):
                drives = [joint_drive(x) for x in rob.joints]
            drive = joint_drive(j)
            g = tune_plant.from_drive(drive)
            return PlantSource(g, f"{rob.name} joint {j.name}", drives, j.id, drive)
        if tf is None:
            raise UsageError("give a motor preset, a robot and joint, or tf = (num, den)")
        num, den = (tune_plant.parse_coefficients(x) for x in tf)
        g = tune_plant.from_coefficients(num, den)
        return PlantSource(g, f"G(s) = ({tf[0]}) / ({tf[1]})", None, dxl_id or 1)
    except (KeyError, ValueError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        raise UsageError(f"plant: {msg}") from None


class Recorder:
    """Experiments that keep what they returned (the report shows the raw experiments)."""

    def __init__(self, inner):
        self.inner = inner
        self.open_loop = None  # (pwm, t, counts)
        self.relay_result = None

    def open_loop_step(self, pwm, t_end):
        t, y = self.inner.open_loop_step(pwm, t_end)
        self.open_loop = (pwm, t, y)
        return t, y

    def relay(self, d, eps=None):
        r = self.inner.relay(d) if eps is None else self.inner.relay(d, eps)
        self.relay_result = r
        return r

    def __getattr__(self, name):  # step(), fw, ... of the wrapped experiments
        return getattr(self.inner, name)


@dataclass
class Outcome:
    """What a session found: per method its design, checks, prediction and (with a device) its
    measurement (host.tuning.methods.MethodResult), and the report's files."""

    plant: str
    device: str
    step_counts: float
    results: list
    measured: bool  # the experiments ran on a device
    report_paths: list[Path] = field(default_factory=list)
    robust: object | None = None  # host.studies.montecarlo.RobustPick, with tune(robust=...)

    @property
    def failed(self) -> list:
        """The methods that gave no design or whose design could not be run on the device."""
        return [r for r in self.results if r.pid is None or r.measure_error]

    def as_dict(self) -> dict:
        """The CLI's --json."""
        out = {
            "plant": self.plant,
            "device": self.device,
            "step_counts": self.step_counts,
            "methods": [r.as_dict() for r in self.results],
        }
        if self.robust is not None:
            out["robust"] = self.robust.as_dict()
        return out


def with_seed_choice(spec, drive):
    """spec with coefficient-match's Kp and w, where it leaves them unset, as the seed chooses
    them for the drive's motor (host.tuning.coefficient_match.seed_choice); spec itself without a
    drive."""
    from host.tuning import coefficient_match

    if drive is None:
        return spec
    kp, wn = coefficient_match.seed_choice(drive)
    return replace(spec, match_kp=kp if spec.match_kp is None else spec.match_kp,
                   match_wn_rad_s=wn if spec.match_wn_rad_s is None else spec.match_wn_rad_s)


def tune(
    source: PlantSource,
    methods: Sequence[str] = METHODS,
    spec=None,
    step_counts: float = 200.0,
    device=None,
    device_label: str | None = None,
    emulator: Callable | None = None,
    report_dir: str | Path | None = None,
    robust=None,
) -> Outcome:
    """Design by each method, check each design on the sampled loop, predict its step and, on a
    device, measure it (host.tuning.methods.run); with report_dir, write the report there
    (host.tuning.report).

    device: a connected host.device.Device to run the experiments on; or emulator: a factory
    drives -> context manager yielding a Device on emulated firmware, opened on source.drives for
    the session (and, in the report, for the seed's gains); neither: the model's experiments and
    predictions only. spec: a host.tuning.methods.TuneSpec (default TuneSpec()). ValueError when a
    specification cannot be met by any design.

    robust: a host.studies.montecarlo.RobustSpec: each design is also run on the lockstep
    firmware against plants perturbed within its tolerance (a Monte Carlo over source.drive),
    and Outcome.robust picks the design that holds across that spread, its worst case stated."""
    from host.tuning import methods as tune_methods

    spec = with_seed_choice(tune_methods.TuneSpec() if spec is None else spec, source.drive)
    if emulator is not None and source.drives is None:
        raise UsageError("an emulator needs the plant's drives (a transfer function has none)")
    if robust is not None and source.drive is None:
        raise UsageError("robust: a spread of plants needs the joint's drive (a transfer "
                         "function has none)")
    with contextlib.ExitStack() as stack:
        if emulator is not None:
            device = stack.enter_context(emulator(source.drives))
            label = "emulator (lockstep)"
        elif device is not None:
            label = f"{device.client.transport.channel} (realtime)"
        else:
            label = "model only"
        label = device_label or label
        if device is not None:
            from host.tuning.experiments import DeviceExperiments

            experiments = DeviceExperiments(device, source.dxl_id)
        else:
            experiments = tune_methods.ModelExperiments(source.g, tune_methods.FirmwareLoop())
        recorder = Recorder(experiments)
        results = tune_methods.run(
            source.g,
            methods,
            spec,
            step_counts=step_counts,
            experiments=recorder,
            measure=device is not None,
        )
        outcome = Outcome(source.label, label, step_counts, results, measured=device is not None)
        if robust is not None:
            from host.studies import montecarlo

            outcome.robust = montecarlo.robust_check(source.drive, results, robust, step_counts,
                                                     source.label)
        if report_dir is not None:
            from host.tuning import report

            outcome.report_paths = report.write(
                Path(report_dir),
                report.Context(
                    plant=source.g,
                    label=source.label,
                    device=label,
                    spec=spec,
                    step_counts=step_counts,
                    results=results,
                    open_loop=recorder.open_loop,
                    relay=recorder.relay_result,
                ),
                emulator=emulator,
            )
    return outcome
