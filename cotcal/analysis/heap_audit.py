"""Audit images of an angle-of-repose measurement: per view the silhouette, the boundary that was
fitted and the flank lines (matplotlib for reports, a fast Pillow palette PNG per run).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from cotcal.analysis.heap import ReposeResult
from cotcal.errors import MeasurementError


def plot_repose_audit(
    result: ReposeResult, path: str | os.PathLike, *, title: str | None = None
) -> Path:
    """Write an audit PNG: one panel per view with silhouette, boundary and fitted lines.

    Like the paper's Fig. 15: the silhouette (particle discs or the photo mask) in
    grey, the extracted upper boundary in blue, the points used in the fits in
    orange (at their bridged heights, :func:`bridge_dips`), the fitted flank lines in
    red, the apex line and the fitted height band dashed.

    Parameters
    ----------
    result : ReposeResult
        From :func:`repose_angle` or :func:`cotcal.analysis.photo.repose_angle_from_image`.
    path : path-like
        Output PNG.
    title : str, optional
        Figure title (default: the mean angle).

    Returns
    -------
    Path
    """
    # The object-oriented API (no pyplot): thread-safe, so runs can draw their audits at once.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection
    from matplotlib.figure import Figure

    profiles = result.profiles
    if not profiles:
        raise MeasurementError("no boundary profiles to plot (result has no profiles)")
    n = len(profiles)
    ncols = min(n, 2)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(6.0 * ncols, 3.6 * nrows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax, prof, view in zip(axes.ravel(), profiles, result.per_view, strict=False):
        if prof.discs is not None:
            d = prof.discs
            ax.add_collection(
                EllipseCollection(
                    2 * d[:, 2],
                    2 * d[:, 2],
                    np.zeros(len(d)),
                    units="xy",
                    offsets=d[:, :2],
                    offset_transform=ax.transData,
                    facecolors="0.75",
                    edgecolors="none",
                )
            )
        if prof.image is not None:
            rows, cols = prof.image.shape
            # heights count up from the bottom edge: row i spans heights rows-1-i .. rows-i
            extent = (0.0, cols, 0.0, rows)
            if prof.photo is not None:
                ax.imshow(
                    prof.photo,
                    cmap="gray",
                    origin="upper",
                    extent=extent,
                    interpolation="nearest",
                    vmin=0.0,
                    vmax=1.0,
                )
                ax.contour(
                    np.flipud(prof.image.astype(float)),
                    levels=[0.5],
                    colors="tab:green",
                    linewidths=0.8,
                    extent=extent,
                    origin="lower",
                )
            else:
                ax.imshow(
                    prof.image,
                    cmap="Greys",
                    alpha=0.35,
                    origin="upper",
                    extent=extent,
                    interpolation="nearest",
                )
        ax.plot(prof.u, prof.top, color="tab:blue", lw=1.0, label="boundary")
        fitted = prof.top if prof.fitted is None else prof.fitted
        for mask in (prof.left_mask, prof.right_mask):
            ax.plot(prof.u[mask], fitted[mask], ".", color="tab:orange", ms=2)
        for fit, mask in ((prof.left_fit, prof.left_mask), (prof.right_fit, prof.right_mask)):
            if fit is None or not mask.any():
                continue
            uu = prof.u[mask]
            span = np.array([uu.min(), uu.max()])
            pad = 0.25 * (span[1] - span[0])
            span = span + np.array([-pad, pad])
            ax.plot(span, fit[0] * span + fit[1], color="tab:red", lw=1.5)
        ax.axvline(prof.apex_u, color="k", ls=":", lw=0.8)
        ax.axhline(prof.base, color="k", lw=0.8)
        for h in prof.band:
            ax.axhline(h, color="0.4", ls="--", lw=0.6)
        name = "image" if prof.azimuth_deg is None else f"azimuth {prof.azimuth_deg:g} deg"
        ax.set_title(
            f"{name}: left {view['left_deg']:.2f} deg, right {view['right_deg']:.2f} deg",
            fontsize=9,
        )
        if prof.image is None:
            ax.set_aspect("equal")
            finite = np.isfinite(prof.top)
            if finite.any():
                ax.set_xlim(prof.u[finite].min(), prof.u[finite].max())
                ax.set_ylim(
                    prof.base - 0.05 * (prof.apex_top - prof.base),
                    prof.apex_top + 0.1 * (prof.apex_top - prof.base),
                )
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.suptitle(
        title
        or f"angle of repose {result.angle_deg:.2f} deg "
        f"(left {result.left_deg:.2f}, right {result.right_deg:.2f})",
        fontsize=10,
    )
    # fixed margins instead of tight_layout(), which costs a whole extra draw per audit image
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.08, top=0.9, wspace=0.18, hspace=0.35)
    path = Path(path)
    fig.savefig(path, dpi=90)
    return path


#: Colours of :func:`draw_repose_audit` (matplotlib's tab10 for boundary, fitted points, lines).
_AUDIT_PALETTE = {"white": (255, 255, 255), "black": (0, 0, 0), "disc": (190, 190, 190),
                  "band": (110, 110, 110), "boundary": (31, 119, 180), "fitted": (255, 127, 14),
                  "line": (214, 39, 40)}


def draw_repose_audit(
    result: ReposeResult, path: str | os.PathLike, *, title: str | None = None,
    panel_px: tuple[int, int] = (420, 240),
) -> Path:
    """The audit PNG of a simulated heap drawn straight into pixels (Pillow), not with matplotlib.

    The same content as :func:`plot_repose_audit` (particle discs grey, boundary blue, fitted
    points orange, flank lines red, apex dotted, base and height band) without axes: ~8 ms instead
    of 0.25 s, which matters when every run of a calibration writes one (a repose run itself
    takes 0.2 s). Photo results, which carry an image instead of discs, use :func:`plot_repose_audit`.
    """
    from PIL import Image, ImageDraw, ImageFont

    profiles = result.profiles
    if not profiles or any(p.discs is None for p in profiles):
        return plot_repose_audit(result, path, title=title)
    font = ImageFont.load_default_imagefont()  # the bitmap font: 0.02 ms a label, FreeType 0.4 ms
    width, height = panel_px
    ncols = min(len(profiles), 2)
    nrows = math.ceil(len(profiles) / ncols)
    header, label = 26, 20
    # a 7-colour palette image: PNG encoding of palette pixels is ~6× faster than of RGB ones
    canvas = Image.new("P", (width * ncols, header + (height + label) * nrows), 0)
    canvas.putpalette([c for rgb in _AUDIT_PALETTE.values() for c in rgb])
    ink = {name: i for i, name in enumerate(_AUDIT_PALETTE)}
    draw = ImageDraw.Draw(canvas)
    draw.text((8, 6), title or f"angle of repose {result.angle_deg:.2f} deg (left {result.left_deg:.2f},"
              f" right {result.right_deg:.2f})", fill=ink["black"], font=font)
    for k, (prof, view) in enumerate(zip(profiles, result.per_view, strict=False)):
        x0 = (k % ncols) * width
        y0 = header + (k // ncols) * (height + label)
        name = f"azimuth {prof.azimuth_deg:g} deg"
        draw.text((x0 + 8, y0 + 2), f"{name}: left {view['left_deg']:.1f}, right {view['right_deg']:.1f} deg",
                  fill=ink["black"], font=font)
        u_lo = float(np.min(prof.discs[:, 0] - prof.discs[:, 2]))
        u_hi = float(np.max(prof.discs[:, 0] + prof.discs[:, 2]))
        z_lo = prof.base - 0.05 * (prof.apex_top - prof.base)
        z_hi = prof.apex_top + 0.1 * (prof.apex_top - prof.base)
        # one scale for both axes (angles must look like angles), panel-centred
        scale = 0.94 * min(width / max(u_hi - u_lo, 1e-9), (height - 4) / max(z_hi - z_lo, 1e-9))
        cu = x0 + width / 2 - scale * (u_lo + u_hi) / 2
        cz = y0 + label + height / 2 + scale * (z_lo + z_hi) / 2

        def px(u, z, cu=cu, cz=cz, scale=scale):
            return cu + scale * np.asarray(u), cz - scale * np.asarray(z)

        # every disc's pixel box at once (the same floats as disc by disc), then one call per disc
        du_, dz_ = px(prof.discs[:, 0], prof.discs[:, 1])
        dr_ = scale * prof.discs[:, 2]
        for box in zip((du_ - dr_).tolist(), (dz_ - dr_).tolist(), (du_ + dr_).tolist(),
                       (dz_ + dr_).tolist(), strict=True):
            draw.ellipse(box, fill=ink["disc"])
        _, ph = px(0.0, prof.base)
        draw.line((x0, ph, x0 + width, ph), fill=ink["black"])
        # dashed and dotted lines as one batch of pixels each (a call per dash cost ~2 ms an image)
        dash = [x for x in range(x0, x0 + width) if (x - x0) % 12 <= 7]
        for h in prof.band:
            row = round(float(px(0.0, h)[1]))
            draw.point([(x, row) for x in dash], fill=ink["band"])
        column, first = round(float(px(prof.apex_u, 0.0)[0])), int(y0 + label)
        draw.point([(column, y) for y in range(first, first + height) if (y - first) % 6 <= 2],
                   fill=ink["black"])
        finite = np.isfinite(prof.top)
        pu, pz = px(prof.u[finite], prof.top[finite])
        draw.line(list(zip(pu.tolist(), pz.tolist(), strict=True)), fill=ink["boundary"], width=1)
        for mask, fit in ((prof.left_mask, prof.left_fit), (prof.right_mask, prof.right_fit)):
            if not mask.any():
                continue
            mu, mz = px(prof.u[mask], (prof.top if prof.fitted is None else prof.fitted)[mask])
            cu_, cz_ = np.rint(mu).astype(int), np.rint(mz).astype(int)  # 3×3 squares, one batch
            draw.point([(a + i, b + j) for a, b in zip(cu_.tolist(), cz_.tolist(), strict=True)
                        for i in (-1, 0, 1) for j in (-1, 0, 1)], fill=ink["fitted"])
            if fit is not None:
                uu = prof.u[mask]
                pad = 0.25 * (uu.max() - uu.min())
                span = np.array([uu.min() - pad, uu.max() + pad])
                lu, lz = px(span, fit[0] * span + fit[1])
                draw.line((lu[0], lz[0], lu[1], lz[1]), fill=ink["line"], width=2)
    path = Path(path)
    canvas.save(path, compress_level=1, bits=4)  # 7 colours fit 4 bits a pixel: encodes ~40 % faster
    return path
