"""Fig. 18: animations of the virtual prototype in the two passive exercise modes.

The paper shows its Simscape prototype moving the foot in plantar/dorsiflexion and in
inversion/eversion, driven by its PC. Here the Drake prototype (with the foot of
scenarios.md welded to the MP) tracks the smooth-started sinusoids of scenarios.md with one
of the project's digital controllers (default: the PC, 1 kHz, nominal model: the foot is
the controller's uncertainty, as in the paper), and the run is recorded in Meshcat and saved
as a self-contained HTML page (``Meshcat.StaticHtml``) that plays offline in a browser.

``simulate(motion, ...)`` runs one motion and returns its log; ``record_animation`` writes
one HTML file; ``main`` is the command line::

    rspm animate --out results/animation [--overwrite]   # both motions, 5 s
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from rspm_drake.control.laws import CONTROLLER_KINDS
from rspm_drake.io import check_writable, staged_directory, write_text_atomic
from rspm_drake.model.params import RobotParams
from rspm_drake.model.trajectory import SmoothSinusoid
from rspm_drake.reports.prototype_validation import FOOT
from rspm_drake.simulation.closed_loop import ClosedLoop, add_closed_loop, make_plant
from rspm_drake.systems.controllers import DigitalController

# scenarios.md: phi (plantar/dorsiflexion) 20°, theta (inversion/eversion) 15°, 0.25 Hz,
# 1 s smooth start. One ramp plus one period shows the whole motion.
MOTIONS = {
    "dorsiflexion": SmoothSinusoid(axis=0, amplitude=np.radians(20.0), frequency_hz=0.25),
    "inversion": SmoothSinusoid(axis=1, amplitude=np.radians(15.0), frequency_hz=0.25),
}
TITLES = {
    "dorsiflexion": "Fig. 18(b): dorsiflexion / plantarflexion",
    "inversion": "Fig. 18(a): inversion / eversion",
}
DEFAULT_DURATION_S = 5.0
CAMERA_IN_WORLD = np.array([0.5, -0.6, 0.38])  # m, looking at the mechanism from the front
CAMERA_TARGET = np.array([0.0, 0.0, 0.05])


@dataclass
class AnimationRun:
    """The log of one recorded motion, at the controller's period."""

    motion: str
    t: np.ndarray  # (N,) s
    x: np.ndarray  # (N, 3) rad, measured orientation
    x_d: np.ndarray  # (N, 3) rad, desired
    tau: np.ndarray  # (N, 3) N·m
    max_loop_error_m: float

    @property
    def max_error_deg(self) -> float:
        """The largest tracking error ||x - x_d|| of the run (deg)."""
        return float(np.degrees(np.linalg.norm(self.x - self.x_d, axis=1).max()))


def _motion(name: str) -> SmoothSinusoid:
    if name not in MOTIONS:
        raise ValueError(f"motion = {name!r} is not valid; expected one of {list(MOTIONS)}")
    return MOTIONS[name]


def simulate(
    motion: str,
    *,
    duration_s: float = DEFAULT_DURATION_S,
    controller: str = "pc",
    params: RobotParams | None = None,
    time_step: float = 5e-4,
    foot: bool = True,
    meshcat: Meshcat | None = None,
) -> AnimationRun:
    """Run one Fig. 18 motion on the prototype; with ``meshcat`` it is drawn there too.

    Parameters
    ----------
    motion : str
        "dorsiflexion" or "inversion" (:data:`MOTIONS`).
    duration_s : float
        Simulated time, s (> 0).
    controller : str
        The controller's kind ("ctc", "smc", "smc_tde", "pc"), with its default gains and
        period.
    params : RobotParams, optional
        The robot of both the prototype and the controller's model; default: the paper's.
    time_step : float
        The prototype's time step, s.
    foot : bool
        Weld the foot of scenarios.md to the MP (the controller's model does not know it).
    meshcat : pydrake.geometry.Meshcat, optional
        Draws the prototype there.

    Raises
    ------
    ValueError
        Unknown motion or controller, or a non-positive duration.
    SimulationError
        The prototype's loops came apart.
    """
    trajectory = _motion(motion)
    if controller not in CONTROLLER_KINDS:
        raise ValueError(
            f"controller = {controller!r} is not valid; expected one of {list(CONTROLLER_KINDS)}"
        )
    if not duration_s > 0.0:
        raise ValueError(f"duration_s = {duration_s} s is not valid; expected > 0")
    params = RobotParams.paper() if params is None else params
    builder = DiagramBuilder()
    loop = add_closed_loop(
        builder,
        plant=make_plant(
            "prototype",
            params,
            time_step_s=time_step,
            payload=FOOT if foot else None,
            meshcat=meshcat,
        ),
        controller=DigitalController(controller, params),
        trajectory=trajectory,
    )
    loop.add_loggers(builder, loop.controller.period_s, ("state", "tau", "loop_error"))
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    x0, xdot0, _ = trajectory.evaluate(0.0)
    loop.set_initial_state(context, x0, xdot0)
    simulator.Initialize()
    simulator.AdvanceTo(duration_s)
    return _animation_run(motion, trajectory, loop, context)


def _animation_run(motion: str, trajectory, loop: ClosedLoop, context) -> AnimationRun:
    """The AnimationRun read from the loop's loggers after the run."""
    states = loop.loggers["state"].FindLog(context)
    t = states.sample_times()
    return AnimationRun(
        motion=motion,
        t=t,
        x=states.data()[:3].T,
        x_d=trajectory.evaluate(t)[0],
        tau=loop.loggers["tau"].FindLog(context).data().T,
        max_loop_error_m=float(loop.loggers["loop_error"].FindLog(context).data().max()),
    )


def record_animation(
    motion: str,
    path,
    *,
    duration_s: float = DEFAULT_DURATION_S,
    controller: str = "pc",
    params: RobotParams | None = None,
    overwrite: bool = False,
) -> tuple[Path, AnimationRun]:
    """Simulate ``motion`` while recording it in Meshcat; write the self-contained HTML.

    Refuses to replace an existing file unless ``overwrite``; writes atomically.

    Parameters
    ----------
    motion : str
        "dorsiflexion" or "inversion" (:data:`MOTIONS`).
    path : str or Path
        The HTML file written.
    duration_s, controller, params : optional
        As :func:`simulate`'s (the foot welded to the MP).
    overwrite : bool
        Replace an existing file at ``path``.

    Returns
    -------
    path : Path
    run : AnimationRun
        The recorded motion's log.

    Raises
    ------
    FileExistsError
        ``path`` exists and not ``overwrite``.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    meshcat = Meshcat()
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetCameraPose(CAMERA_IN_WORLD, CAMERA_TARGET)
    meshcat.StartRecording(set_visualizations_while_recording=False)
    run = simulate(
        motion, duration_s=duration_s, controller=controller, params=params, meshcat=meshcat
    )
    meshcat.StopRecording()
    meshcat.PublishRecording()
    write_text_atomic(path, meshcat.StaticHtml())
    return path, run


def build_parser() -> argparse.ArgumentParser:
    """The options of ``rspm animate``."""
    parser = argparse.ArgumentParser(
        prog="animate", description="Fig. 18: Meshcat HTML animations of the virtual prototype."
    )
    parser.add_argument("--out", required=True, help="output folder (must be new or empty)")
    parser.add_argument(
        "--motion", choices=[*MOTIONS, "both"], default="both", help="which motion (both)"
    )
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, help="s (5)")
    parser.add_argument("--controller", choices=CONTROLLER_KINDS, default="pc")
    parser.add_argument("--robot", default=None, help="robot YAML file (default: the paper's)")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    return parser


def _summary_line(motion: str, path: Path, run: AnimationRun, controller: str) -> str:
    """One printed line per recording: the page, its size, the tracking and loop errors."""
    return (
        f"{TITLES[motion]}: {path} ({path.stat().st_size / 1e6:.1f} MB); {controller} max "
        f"||e|| = {run.max_error_deg:.3f}°, max loop error {run.max_loop_error_m * 1e6:.2f} µm"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``rspm animate``: 0 when every page was written, 2 on bad input or an existing --out."""
    args = build_parser().parse_args(argv)
    motions = list(MOTIONS) if args.motion == "both" else [args.motion]
    try:
        params = RobotParams.paper() if args.robot is None else RobotParams.from_yaml(args.robot)
        check_writable(args.out, args.overwrite)
        recorded = []
        with staged_directory(args.out, args.overwrite) as stage:
            for motion in motions:
                path, run = record_animation(
                    motion,
                    stage / f"fig18_{motion}.html",
                    duration_s=args.duration,
                    controller=args.controller,
                    params=params,
                )
                recorded.append((motion, path.name, run))
    except (ValueError, FileExistsError) as e:
        print(f"animate: error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    print(
        "\n".join(_summary_line(m, out / name, run, args.controller) for m, name, run in recorded)
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
