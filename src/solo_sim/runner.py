"""Running a scenario and writing what it produced: one MCAP log and its metrics JSON."""

import dataclasses
import hashlib
import json
import math
import os
import re
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import interrupts
from .controllers import ControllerError, display_name
from .errors import InputError, SoloSimError, printable
from .files import staged, write_text
from .logging.mcap_log import McapLog, software_versions, video_stream
from .metrics import compute_metrics
from .scenario import Scenario
from .sim import RunResult, run, scenario_vehicle
from .trace import N_COLUMNS, Trace


class Interrupted(SoloSimError):
    """A stop request (Ctrl-C, SIGTERM) during a run: the log was closed properly under a
    ``.partial.mcap`` name, holding the ticks of ``flown``, or, if it came while the finished run
    was being written out (``flown`` None), after the whole of it was written. Exit status 128 +
    the signal's number."""

    def __init__(self, log: Path, flown: Trace | None) -> None:
        what = (
            f"after the run finished; its log and metrics are complete: {log}"
            if flown is None
            else f"at {_reached(flown)}; partial log: {log}"
        )
        super().__init__(f"interrupted ({interrupts.signal_name()}) {what}")
        self.partial = log
        self.exit_code = interrupts.exit_status()


def _reached(flown: Trace) -> str:
    """How much a stopped run simulated: the time its last tick took it to, and the ticks."""
    n = len(flown)
    return f"t = {n / flown.control_rate_hz:.3f} s of simulation ({n} tick{'s' * (n != 1)})"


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


# File names are limited to 255 bytes; this leaves room for the controller, the seed and the
# longest suffix (".recovered.mcap", a temporary file's prefix and random part).
_NAME_BYTES = 120


def file_stem(name: str) -> str:
    """A file-name part for a free-text ``name``: letters and digits of any script, ``.``, ``_``
    and ``-`` kept, every other run of characters (spaces, symbols, emoji, control characters)
    one ``-``. A name that had to be changed or shortened gets 8 hex digits of its hash, so two
    different names never give one file (``"😀🚁"`` and ``"🚀"`` would both be ``"-"``)."""
    slug = re.sub(r"[^\w.-]+", "-", name)
    short = slug.encode()[:_NAME_BYTES].decode(errors="ignore")
    if short == name and not name.startswith("."):
        return name
    digest = hashlib.sha256(name.encode(errors="surrogatepass")).hexdigest()[:8]
    return f"{short.lstrip('.')}~{digest}"


def plant_part(preset: str) -> str:
    """``_<preset>`` in an output's name for a plant other than the paper's, so that the same
    command on two plants into one folder keeps both outputs; nothing for the paper's (the
    names as they always were)."""
    return "" if preset == "paper" else f"_{preset}"


def log_stem(scn: Scenario) -> str:
    """``<scenario>_<controller>[_<plant>]_seed<N>``: the name of a run's log (and video)."""
    # A callback's display name can be "<lambda>": no leading or trailing "-" in the name.
    ctl = re.sub(r"[^\w.-]+", "-", display_name(scn.controller.name)).strip("-") or "controller"
    return f"{file_stem(scn.name)}_{ctl}{run_plant_part(scn)}_seed{scn.seed}"


def run_plant_part(scn: Scenario) -> str:
    """:func:`plant_part` of a run: a vehicle file's name (``_<vehicle>``) when one flies it."""
    return flown_part(scn.plant.preset, scn.vehicle_name)


def flown_part(preset: str, vehicle_name: str) -> str:
    """:func:`plant_part`, or ``_<vehicle>`` for a vehicle file's name (not empty)."""
    return f"_{file_stem(vehicle_name)}" if vehicle_name else plant_part(preset)


def flown_on(preset: str, vehicle_name: str) -> str:
    """What a run flew, in a sentence: ``the solo plant``, or ``the vehicle quad (solo plant)``
    for a vehicle file's."""
    if not vehicle_name:
        return f"the {preset} plant"
    return f"the vehicle {printable(vehicle_name)} ({preset} plant)"


def metrics_file_name(scn: Scenario) -> str:
    """``metrics.json``, or ``metrics_<plant>.json`` for a plant other than the paper's: the
    metrics of the last run written to a folder on that plant (the file names its log)."""
    return f"metrics{run_plant_part(scn)}.json"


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


@contextmanager
def out_folder(out_dir: Path, option: str = "--out") -> Iterator[Path]:
    """``prepare_out_dir(out_dir)`` for the block. If the block fails, the folders made here are
    removed again while they are empty, so a run that fails before writing anything (a
    controller whose ``__init__`` raises) leaves no empty ``--out`` behind."""
    out_dir = Path(out_dir)
    made = [p for p in (out_dir, *out_dir.parents) if not p.exists()]  # deepest first
    prepare_out_dir(out_dir, option)
    try:
        yield out_dir
    except BaseException:
        for p in made:
            try:
                p.rmdir()
            except OSError:  # something was written in it (a partial log): kept
                break
        raise


def _json_safe(value: Any) -> Any:
    """JSON has no infinity or NaN: a non-finite number is written as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def _json_text(payload: dict[str, Any]) -> str:
    return json.dumps(_json_safe(payload), indent=2, allow_nan=False) + "\n"


def _non_finite(metrics: dict[str, Any], prefix: str = "") -> str | None:
    """The first metric that is not a finite number, as a dotted name (an undefined metric, such
    as a settling time never reached, is None, not NaN)."""
    for k, v in metrics.items():
        if isinstance(v, dict):
            if found := _non_finite(v, f"{prefix}{k}."):
                return found
        elif isinstance(v, float) and not math.isfinite(v):
            return f"{prefix}{k}"
    return None


def _metrics(trace: Trace, vehicle, scn: Scenario) -> dict[str, Any]:
    firmware = scn.plant.motors if scn.plant.allocation == "firmware" else None
    return compute_metrics(trace, vehicle.rotor_max_thrust_n, firmware)


def _checked(result: RunResult, metrics: dict[str, Any]) -> RunResult:
    """A run whose metrics overflowed (huge but finite gains) diverged, whatever its trace."""
    bad = _non_finite(metrics)
    if result.status != "ok" or bad is None:
        return result
    why = f"the metric {bad} is not finite (the run's values overflowed)"
    return dataclasses.replace(result, status="diverged", reason=why)


def run_scenario(
    scn: Scenario,
    out_dir: Path | None,
    write_metrics: bool = True,
    video: VideoOptions | None = None,
    on_block=None,
    block_s: float | None = None,
) -> RunOutput:
    """Run ``scn``; with ``out_dir``, write ``<stem>.mcap`` and, with ``write_metrics``, the
    metrics file (``metrics_file_name``).

    The log is written as the run goes (``McapLog``, on its own thread), so a killed run keeps
    all but its last 0.5 s at most. With ``video``, also ``<stem>.mp4``, rendered afterwards
    from the recorded poses (so it cannot change the simulation), and the same frames on
    ``/camera/follow`` in the MCAP.
    A stop request (Ctrl-C, SIGTERM) at any moment closes the log as ``<stem>.partial.mcap``
    (with a metrics file of status ``interrupted``) and raises ``Interrupted``; the log and
    its metrics reach their final names together, after both are whole.
    """
    kwargs = {} if block_s is None else {"block_s": block_s}
    if out_dir is None:
        result = run(scn, on_block, **kwargs)
        metrics = _metrics(result.trace, result.vehicle, scn)
        return RunOutput(scn, _checked(result, metrics), metrics, None, None)
    # The vehicle is built (and cached) by run() too; building it first checks it before any
    # output exists, and gives the log the model for /scene before the first block arrives.
    vehicle = scenario_vehicle(scn)
    out_dir = prepare_out_dir(out_dir)
    versions = software_versions()
    stem = log_stem(scn)
    log_path = out_dir / f"{stem}.mcap"
    metrics_path = out_dir / metrics_file_name(scn) if write_metrics else None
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
    log = McapLog(log_path, vehicle.model, meta, plant_channels=not scn.plant.is_paper)
    blocks: list[np.ndarray] = []  # views of the run's rows: what a stop leaves to measure

    def each_block(block) -> None:
        log.log_block(block)
        blocks.append(block.data)
        if on_block is not None:
            on_block(block)

    def summary(result: RunResult, metrics: dict[str, Any], log_name: str) -> str:
        return _json_text({
            "scenario": scn.name,
            "scenario_file": scn.source,
            "controller": scn.controller.name,
            "plant": scn.plant.preset,
            "seed": scn.seed,
            "status": result.status,
            "reason": result.reason,
            "log": log_name,
            "metrics": metrics,
            "versions": versions,
        })  # fmt: skip

    result: RunResult | None = None
    committed = False
    try:
        result = run(scn, each_block, **kwargs)
        metrics = _metrics(result.trace, result.vehicle, scn)
        result = _checked(result, metrics)
        video_path = None
        if video is not None:
            from .render import render_run

            clip = render_run(vehicle.model, result.trace, out_dir / f"{stem}.mp4", video.fps,
                              (video.width, video.height), video.overlay)  # fmt: skip
            log.log([video_stream(clip.frame_log_time_ns, clip.annexb)])
            video_path = clip.path
        # Held: a second signal must not cut the finished log in two (milliseconds).
        with interrupts.deferred(), interrupts.held():
            log.close({"status": result.status, "reason": result.reason or ""})
            if metrics_path is None:
                log.commit()
            else:
                with staged(metrics_path) as tmp:
                    tmp.write_text(summary(result, metrics, log_path.name), encoding="utf-8")
                    log.commit()
            committed = True
    except KeyboardInterrupt:
        if committed:
            raise Interrupted(log_path, None) from None
        with interrupts.held():  # closing the partial log: it must end whole, whatever comes
            flown = result.trace if result is not None else _so_far(blocks, scn)
            simulated_s = len(flown) / flown.control_rate_hz
            partial = log.interrupt({"status": "interrupted", "reason": interrupts.signal_name(),
                                     "simulated_s": repr(simulated_s)})  # fmt: skip
            if metrics_path is not None:
                why = f"{interrupts.signal_name()} at {_reached(flown)}"
                stopped = RunResult(flown, vehicle, "interrupted", why, 0.0)
                metrics = _metrics(flown, vehicle, scn) if len(flown) else {}
                write_text(metrics_path, summary(stopped, metrics, partial.name))
        raise Interrupted(partial, flown) from None
    except BaseException:
        log.discard()
        raise
    return RunOutput(scn, result, metrics, log_path, metrics_path, video_path)


def run_one_of_many(scn: Scenario, out_dir: Path | None, **kwargs: Any) -> RunOutput:
    """``run_scenario``, for a command that flies many runs and reports each: a controller that
    fails before its first tick (its ``__init__`` or ``reset`` raised) gives a run of status
    ``failed`` with no ticks, no log and no metrics, and the other runs go on."""
    try:
        return run_scenario(scn, out_dir, **kwargs)
    except ControllerError as exc:
        vehicle = scenario_vehicle(scn)
        trace = _so_far([], scn)
        result = RunResult(trace, vehicle, "failed", str(exc), 0.0)
        return RunOutput(scn, result, _metrics(trace, vehicle, scn), None, None)


def not_ok(runs: Iterable[RunOutput]) -> list[str]:
    """Each run that did not finish ok, as the last line of a command that flies many names it:
    ``disturbance with pd.py:PD on the solo plant: diverged (roll or pitch left ...)``."""
    lines = []
    for o in runs:
        if o.result.status == "ok":
            continue
        ctl = display_name(o.scenario.controller.name)
        # A controller's failure names the controller first: said once is enough here.
        why = (o.result.reason or "").removeprefix(f"controller {ctl}: ")
        on = flown_on(o.scenario.plant.preset, o.scenario.vehicle_name)
        lines.append(f"{printable(o.scenario.name)} with {ctl} on {on}: {o.result.status}"
                     + (f" ({why})" if why else ""))  # fmt: skip
    return lines


def finished_lines(failed: list[str]) -> list[str]:
    """Markdown: the runs of a section that did not finish ok, each with its reason."""
    if not failed:
        return ["Every run finished ok.", ""]
    return ["Runs that did not finish ok:", "", *(f"- {line}" for line in failed), ""]


def _so_far(blocks: list[np.ndarray], scn: Scenario) -> Trace:
    rows = np.concatenate(blocks) if blocks else np.empty((0, N_COLUMNS))
    return Trace(rows, scn.sim.control_rate_hz)
