"""Running a scenario and writing what it produced: one MCAP log and its metrics JSON."""

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .controllers import display_name
from .errors import InputError, SoloSimError
from .logging.mcap_log import McapLog, software_versions, video_stream
from .metrics import compute_metrics
from .scenario import Scenario
from .sim import RunResult, run, scenario_vehicle


class Interrupted(SoloSimError):
    """Ctrl-C during a run: the log was closed properly under a .partial.mcap name."""

    exit_code = 130

    def __init__(self, partial: Path, simulated_s: float) -> None:
        super().__init__(f"interrupted at t = {simulated_s:.2f} s of simulation; "
                         f"partial log: {partial}")  # fmt: skip
        self.partial = partial


@dataclass(frozen=True)
class VideoOptions:
    """``--video``: frames per second of simulation time and frame size in pixels."""

    fps: int = 30
    width: int = 1280
    height: int = 720
    overlay: bool = True


@dataclass
class RunOutput:
    scenario: Scenario
    result: RunResult
    metrics: dict[str, Any]
    log_path: Path | None
    metrics_path: Path | None
    video_path: Path | None = None


def log_stem(scn: Scenario) -> str:
    raw = f"{scn.name}_{display_name(scn.controller.name)}_seed{scn.seed}"
    return re.sub(r"[^A-Za-z0-9._-]+", "-", raw)


def prepare_out_dir(out_dir: Path, option: str = "--out") -> Path:
    """Create ``out_dir`` (and parents); a path that cannot be a folder is an input error."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"{option}: cannot create the output folder {out_dir}: {exc.strerror or exc}"
        ) from None
    if not os.access(out_dir, os.W_OK):
        raise InputError(f"{option}: the output folder {out_dir} is not writable")
    return out_dir


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def run_scenario(
    scn: Scenario,
    out_dir: Path | None,
    metrics_name: str | None = "metrics.json",
    video: VideoOptions | None = None,
    on_block=None,
    block_s: float | None = None,
) -> RunOutput:
    """Run ``scn``; with ``out_dir``, write ``<stem>.mcap`` and (unless None) ``metrics_name``.

    The log is written as the run goes (``McapLog``), so a killed run keeps all but its last
    0.25 s. With ``video``, also ``<stem>.mp4``, rendered afterwards from the recorded poses (so it
    cannot change the simulation), and the same frames on ``/camera/follow`` in the MCAP.
    Ctrl-C closes the log as ``<stem>.partial.mcap`` and raises ``Interrupted``.
    """
    kwargs = {} if block_s is None else {"block_s": block_s}
    if out_dir is None:
        result = run(scn, on_block, **kwargs)
        metrics = compute_metrics(result.trace, result.vehicle.rotor_max_thrust_n)
        return RunOutput(scn, result, metrics, None, None)
    # The vehicle is built (and cached) by run() too; building it first checks it before any
    # output exists, and gives the log the model for /scene before the first block arrives.
    model = scenario_vehicle(scn).model
    out_dir = prepare_out_dir(out_dir)
    versions = software_versions()
    stem = log_stem(scn)
    log_path = out_dir / f"{stem}.mcap"
    meta = {
        "scenario_name": scn.name,
        "scenario_file": scn.source,
        "scenario_toml": scn.text,
        "seed": str(scn.seed),
        "controller": scn.controller.name,
        "plant": scn.plant.preset,
        "duration_s": repr(scn.duration_s),
        **{f"version_{k}": v for k, v in versions.items()},
    }
    log = McapLog(log_path, model, meta, plant_channels=not scn.plant.is_paper)
    reached = [0.0]

    def each_block(block) -> None:
        log.log_block(block)
        reached[0] = float(block["t_s"][-1])
        if on_block is not None:
            on_block(block)

    try:
        result = run(scn, each_block, **kwargs)
    except KeyboardInterrupt:
        partial = log.interrupt({"status": "interrupted", "reason": "Ctrl-C",
                                 "simulated_s": repr(reached[0])})  # fmt: skip
        raise Interrupted(partial, reached[0]) from None
    except BaseException:
        log.discard()
        raise
    metrics = compute_metrics(result.trace, result.vehicle.rotor_max_thrust_n)
    video_path = None
    if video is not None:
        from .render import render_run

        clip = render_run(model, result.trace, out_dir / f"{stem}.mp4", video.fps,
                          (video.width, video.height), video.overlay)  # fmt: skip
        log.log([video_stream(clip.frame_log_time_ns, clip.annexb)])
        video_path = clip.path
    log.finish({"status": result.status, "reason": result.reason or ""})
    if metrics_name is None:
        return RunOutput(scn, result, metrics, log_path, None, video_path)
    metrics_path = out_dir / metrics_name
    _write_json(
        metrics_path,
        {
            "scenario": scn.name,
            "scenario_file": scn.source,
            "controller": scn.controller.name,
            "seed": scn.seed,
            "status": result.status,
            "reason": result.reason,
            "log": log_path.name,
            "metrics": metrics,
            "versions": versions,
        },
    )
    return RunOutput(scn, result, metrics, log_path, metrics_path, video_path)
