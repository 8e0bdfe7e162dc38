"""``cotcal measure``: responses measured from existing dumps and photos.

Thin layer over :mod:`cotcal.parsers.dump`, :mod:`cotcal.analysis.heap`,
:mod:`cotcal.analysis.photo` and :mod:`cotcal.analysis.surface`: read the last
complete frame, select particles, measure, print a summary or ``--json``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from cotcal.cli.common import emit_json, handle_errors
from cotcal.errors import ConfigError, MeasurementError

__all__ = ["app", "parse_flank"]

app = typer.Typer(
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Measure responses (angle of repose, exposed fraction) from dumps and photos.",
)

JsonOpt = Annotated[bool, typer.Option("--json", help="print machine-readable JSON to stdout")]
PlotOpt = Annotated[Path | None, typer.Option("--plot", help="write an audit PNG to this file", show_default=False)]
FlankOpt = Annotated[
    str,
    typer.Option("--flank", help="fitted height band LO:HI, fractions of the apex height"),
]


def parse_flank(text: str) -> tuple[float, float]:
    """Parse ``"0.2:0.8"`` into ``(0.2, 0.8)``; ConfigError with the fix otherwise."""
    parts = text.replace(",", ":").split(":")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--flank {text!r}: expected LO:HI fractions of the apex height, e.g. 0.2:0.8") from None
    if not (0.0 <= lo < hi <= 1.0):
        raise ConfigError(f"--flank {text!r}: need 0 <= LO < HI <= 1, e.g. 0.2:0.8")
    return lo, hi


def _load_frame(dump: Path, required: list[str]):
    from cotcal.parsers.dump import read_last_frame, require_columns

    snap, warnings = read_last_frame(dump)
    require_columns(snap, required)
    return snap, list(warnings)


def _select_types(snap, types: list[int] | None, what: str):
    if not types:
        return np.ones(snap.n_atoms, dtype=bool)
    from cotcal.parsers.dump import require_columns

    require_columns(snap, ["type"])
    keep = np.isin(snap.data["type"], types)
    if not keep.any():
        present = sorted(set(snap.data["type"].tolist()))
        raise MeasurementError(
            f"{what}: no particle of type {', '.join(map(str, types))} in timestep "
            f"{snap.timestep}; types present: {', '.join(map(str, present)) or 'none'}"
        )
    return keep


def _warn(warnings: list[str]) -> None:
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)


def _fmt(value: float, unit: str = "°") -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.2f}{unit}"


def _print_repose(payload: dict, source: str, length_unit: str) -> None:
    typer.echo(
        f"angle of repose {_fmt(payload['angle_deg'])} (left {_fmt(payload['left_deg'])}, "
        f"right {_fmt(payload['right_deg'])}) from {source}"
    )
    typer.echo(f"apex height {payload['apex_height']:.4g} {length_unit} above base {payload['base']:.4g} {length_unit}")
    for view in payload["per_view"]:
        name = "image" if view["azimuth_deg"] is None else f"azimuth {view['azimuth_deg']:6.1f}°"
        typer.echo(
            f"  {name}: left {_fmt(view['left_deg'])} ({view['n_left']} pts), "
            f"right {_fmt(view['right_deg'])} ({view['n_right']} pts)"
        )


@app.command("repose")
@handle_errors
def repose(
    dump: Annotated[Path, typer.Argument(help="text dump (dump custom) of the settled heap", show_default=False)],
    types: Annotated[
        list[int] | None,
        typer.Option("--type", help="only particles of this type (repeatable; default: all)"),
    ] = None,
    views: Annotated[int, typer.Option("--views", help="viewing azimuths over 180° (8, as the repose test)")] = 8,
    base_z: Annotated[
        float | None,
        typer.Option("--base-z", help="base plane height in m (default: lowest particle bottom)", show_default=False),
    ] = None,
    flank: FlankOpt = "0.2:0.8",
    max_speed: Annotated[
        float,
        typer.Option("--max-speed", help="leave out particles faster than this (m/s), if the dump has vx vy vz"),
    ] = 0.01,
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Angle of repose of a heap from the last complete frame of a LIGGGHTS dump.

    The dump needs the columns x y z radius (type for --type; vx vy vz to leave out
    moving particles). The heap is seen from --views azimuths; in each view the
    silhouette's upper boundary is split at the apex and a line is fitted on each
    side between LO and HI of the apex height (the paper's image method).

    \b
    Examples:
      cotcal measure repose runs/repose/ab12/dump.heap --plot heap.png
      cotcal measure repose dump.heap --type 1 --views 8 --flank 0.25:0.75 --json
    """
    from cotcal.analysis.heap import repose_angle
    from cotcal.analysis.heap_audit import plot_repose_audit

    lo_hi = parse_flank(flank)
    if views < 1:
        raise ConfigError(f"--views {views}: need at least 1 viewing azimuth")
    if not max_speed > 0:
        raise ConfigError(f"--max-speed {max_speed}: must be a positive speed in m/s")
    snap, warnings = _load_frame(dump, ["x", "y", "z", "radius"])
    keep = _select_types(snap, types, f"{dump}")
    n_moving = 0
    if all(c in snap.data for c in ("vx", "vy", "vz")):
        speed = np.sqrt(snap.data["vx"] ** 2 + snap.data["vy"] ** 2 + snap.data["vz"] ** 2)
        moving = keep & ~(speed <= max_speed)
        n_moving = int(moving.sum())
        if n_moving == int(keep.sum()):
            raise MeasurementError(
                f"{dump}: all {n_moving} particles move faster than {max_speed:g} m/s at "
                f"timestep {snap.timestep} (fastest {float(np.nanmax(speed[keep])):.3g} m/s): "
                "the heap has not settled; run longer or raise --max-speed"
            )
        if n_moving:
            warnings.append(f"excluded {n_moving} moving particles (|v| > {max_speed:g} m/s) of {int(keep.sum())}")
        keep &= ~moving
    else:
        warnings.append("dump has no vx vy vz columns: moving particles were not left out")
    d = snap.data
    # as the repose test: a pile needs a second layer (a sphere resting on others); a single
    # layer's outlines have "flanks" of a few degrees in some views
    zk, rk = d["z"][keep], d["radius"][keep]
    base = float(np.min(zk - rk)) if base_z is None else base_z
    if not np.any(zk - rk - base > 0.5 * rk):
        tall = float(np.max(zk + rk) - base) / (2 * float(np.median(rk)))
        raise MeasurementError(
            f"{dump}: not a heap: none of its {int(keep.sum())} particles rests on others (one "
            f"layer on the base); the heap is {tall:.1f} particle diameters tall")
    result = repose_angle(
        d["x"][keep],
        d["y"][keep],
        d["z"][keep],
        d["radius"][keep],
        base_z=base_z,
        n_views=views,
        flank=lo_hi,
    )
    warnings.extend(result.warnings)
    payload = {
        **result.to_dict(),
        "warnings": warnings,
        "dump": str(dump),
        "timestep": snap.timestep,
        "n_excluded_moving": n_moving,
        "flank": list(lo_hi),
        "plot": None,
    }
    if plot is not None:
        payload["plot"] = str(plot_repose_audit(result, plot))
    if json_out:
        emit_json(payload)
        return
    _print_repose(payload, f"{result.n_particles} particles at timestep {snap.timestep}", "m")
    if payload["plot"]:
        typer.echo(f"audit plot: {payload['plot']}")
    _warn(warnings)


@app.command("repose-photo")
@handle_errors
def repose_photo(
    image: Annotated[Path, typer.Argument(help="side photo of the heap (PNG, JPEG, TIFF ...)", show_default=False)],
    threshold: Annotated[
        float | None,
        typer.Option(
            "--threshold",
            help="gray level 0..1 separating heap and background (default: Otsu + lighting correction)",
            show_default=False,
        ),
    ] = None,
    dark_heap: Annotated[
        bool | None,
        typer.Option(
            "--dark-heap/--light-heap",
            help="heap darker/lighter than the background (default: the top row is background)",
            show_default=False,
        ),
    ] = None,
    flank: FlankOpt = "0.2:0.8",
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Angle of repose from a side photo of a heap (threshold, clean-up, boundary, line fits).

    The heap must stand on the lower part of the image, seen from the side, with square
    pixels; heights are in pixels.

    \b
    Examples:
      cotcal measure repose-photo heap_side.jpg --plot audit.png
      cotcal measure repose-photo heap.png --threshold 0.45 --dark-heap --json
    """
    from cotcal.analysis.heap_audit import plot_repose_audit
    from cotcal.analysis.photo import repose_angle_from_image

    lo_hi = parse_flank(flank)
    if not image.is_file():
        raise ConfigError(f"image {image}: file not found")
    try:
        import warnings

        from skimage.io import imread

        with warnings.catch_warnings():  # imageio's plugin probing warns on non-images
            warnings.simplefilter("ignore", DeprecationWarning)
            pixels = imread(image)
    except Exception as err:  # the readers raise many types (OSError, ValueError, ...)
        raise ConfigError(f"image {image}: cannot be read as an image ({err})") from err
    result = repose_angle_from_image(pixels, threshold=threshold, flank=lo_hi, dark_heap=dark_heap)
    payload = {**result.to_dict(), "image": str(image), "flank": list(lo_hi), "plot": None}
    if plot is not None:
        payload["plot"] = str(plot_repose_audit(result, plot))
    if json_out:
        emit_json(payload)
        return
    _print_repose(payload, f"{image} ({pixels.shape[1]} x {pixels.shape[0]} px)", "px")
    if payload["plot"]:
        typer.echo(f"audit plot: {payload['plot']}")
    _warn(result.warnings)


@app.command("exposure")
@handle_errors
def exposure(
    dump: Annotated[Path, typer.Argument(help="text dump (dump custom) of the bed", show_default=False)],
    target_type: Annotated[
        list[int],
        typer.Option("--target-type", help="particle type of the residues (repeatable)", show_default=False),
    ],
    pixel: Annotated[float, typer.Option("--pixel", help="top-view pixel size in m")] = 0.0025,
    visible: Annotated[
        float,
        typer.Option("--visible", help="a residue is exposed when at least this share of its disc is on top"),
    ] = 0.5,
    density: Annotated[
        float | None,
        typer.Option(
            "--density", help="particle density in kg/m³, for a dump without a mass column", show_default=False
        ),
    ] = None,
    plot: PlotOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Surface-exposed mass fraction of residues seen from above (paper Eq. 18).

    Every sphere of the last complete frame is rasterised on a top-view grid keeping
    the highest surface per pixel; a residue counts as exposed when at least --visible
    of its own disc shows it on top. Masses come from the dump's mass column, else
    from radius and --density. The dump needs x y z radius type.

    \b
    Examples:
      cotcal measure exposure runs/spread/cd34/dump.final --target-type 2 --plot top.png
      cotcal measure exposure dump.final --target-type 2 --visible 0.25 --density 85.43 --json
    """
    from cotcal.analysis.surface import exposed_fraction, plot_top_view

    if not pixel > 0:
        raise ConfigError(f"--pixel {pixel}: must be a positive length in m (e.g. 0.0025)")
    if not 0 < visible <= 1:
        raise ConfigError(f"--visible {visible}: must be in (0, 1], e.g. 0.5")
    snap, warnings = _load_frame(dump, ["x", "y", "z", "radius", "type"])
    d = snap.data
    if "mass" in d:
        mass = d["mass"]
        mass_source = "dump mass column"
    elif density is not None:
        if not density > 0:
            raise ConfigError(f"--density {density}: must be positive (kg/m³)")
        mass = density * 4.0 / 3.0 * math.pi * d["radius"] ** 3
        mass_source = f"radius and density {density:g} kg/m³"
    else:
        raise ConfigError(f"{dump}: no mass column; add 'mass' to the dump custom line or give --density KG_PER_M3")
    target = _select_types(snap, target_type, f"{dump} (--target-type)")
    result = exposed_fraction(d["x"], d["y"], d["z"], d["radius"], target, mass, pixel=pixel, visible_threshold=visible)
    warnings.extend(result.warnings)
    payload = {
        **result.to_dict(),
        "warnings": warnings,
        "dump": str(dump),
        "timestep": snap.timestep,
        "n_particles": snap.n_atoms,
        "mass_source": mass_source,
        "plot": None,
    }
    if plot is not None:
        payload["plot"] = str(plot_top_view(result, plot))
    if json_out:
        emit_json(payload)
        return
    typer.echo(
        f"exposed fraction {result.fraction_by_mass:.4f} by mass: {result.n_exposed} of "
        f"{result.n_target} residues exposed (visible >= {visible:g}, pixel {pixel:g} m) at "
        f"timestep {snap.timestep}"
    )
    if payload["plot"]:
        typer.echo(f"top view: {payload['plot']}")
    _warn(warnings)


# ----------------------------------------------------------------------------- single-run tests
def _measure_run(test: str, path: Path) -> tuple[dict, list[str], str]:
    """Measure a finished run directory with the virtual test's own ``measure`` (same code path
    as ``cotcal run``). A bare ``trajectory.txt``-style file is measured from its directory."""
    import json

    from cotcal.vtests import get_test

    if not path.exists():
        raise ConfigError(f"{path}: no such run directory or file")
    run_dir = path if path.is_dir() else path.parent
    options: dict = {}
    params = run_dir / "params.json"
    if params.exists():
        try:
            options = json.loads(params.read_text()).get("measure_options", {})
        except json.JSONDecodeError:
            raise ConfigError(f"{params}: not valid JSON") from None
    responses, warnings = get_test(test).measure(run_dir, options)
    return responses, list(warnings), str(run_dir)


def _single_run_command(test: str, doc: str):
    @handle_errors
    def command(
        run_dir: Annotated[Path, typer.Argument(help="run directory (OUT/runs/<hash>) or its trajectory file")],
        json_out: Annotated[bool, typer.Option("--json", help="print JSON to stdout")] = False,
    ) -> None:
        responses, warnings, where = _measure_run(test, run_dir)
        payload = {"test": test, "run_dir": where, **responses, "warnings": warnings}
        if json_out:
            emit_json(payload)
            return
        for key, value in responses.items():
            typer.echo(f"{key}: {value:.6g}" if isinstance(value, float) else f"{key}: {value}")
        _warn(warnings)

    command.__doc__ = doc
    return command


app.command("rebound")(_single_run_command(
    "drop", "Rebound height of a drop run (max bottom height between 1st and 2nd impact), mm.\n\n"
            "Example: cotcal measure rebound campaigns/cotton/drop/runs/1a2b3c4d5e6f --json"))
app.command("slide")(_single_run_command(
    "incline", "Slide angle of an incline run (plate angle at the slide onset), degrees.\n\n"
               "Example: cotcal measure slide campaigns/cotton/incline/runs/1a2b3c4d5e6f"))
app.command("roll")(_single_run_command(
    "roll", "Horizontal rolling distance of a roll run, mm.\n\n"
            "Example: cotcal measure roll campaigns/cotton/roll/runs/1a2b3c4d5e6f"))


@app.command("run")
@handle_errors
def measure_run(
    run_dir: Annotated[Path, typer.Argument(help="run directory (OUT/runs/<hash>)")],
    json_out: JsonOpt = False,
) -> None:
    """Measure a finished run again with the test its params.json names (any test, built-in or
    case-defined: custom.<name> keeps its extractors' settings there). Nothing is re-simulated
    and result.json is not changed.

    Example: cotcal measure run campaigns/sesbania-bench/simulate-poured_density/runs/1a2b3c4d5e6f
    """
    import json

    params = run_dir / "params.json"
    try:
        stored = json.loads(params.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{run_dir}: no params.json (not a cotcal run directory)") from None
    except json.JSONDecodeError:
        raise ConfigError(f"{params}: not valid JSON") from None
    test = stored.get("test", "")
    responses, warnings, where = _measure_run(test, run_dir)
    if json_out:
        emit_json({"test": test, "run_dir": where, "responses": responses, "warnings": warnings})
        return
    for key, value in responses.items():
        typer.echo(f"{key}: {value:.6g}" if isinstance(value, float) else f"{key}: {value}")
    _warn(warnings)
