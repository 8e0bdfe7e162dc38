"""Reader for LAMMPS/LIGGGHTS ``dump custom`` text files.

A dump is a sequence of frames, each of the form::

    ITEM: TIMESTEP
    3000
    ITEM: NUMBER OF ATOMS
    10
    ITEM: BOX BOUNDS ff ff ff
    -0.1 0.1
    -0.1 0.1
    0 0.3
    ITEM: ATOMS id type x y z vx vy vz radius mass
    1 1 -0.05 -0.05 0.00999562 0 0 -5.2e-15 0.01 0.000357848
    ...

(LIGGGHTS 3.8 ends every atom line with a space; triclinic boxes have
``ITEM: BOX BOUNDS xy xz yz ...`` and three numbers per bound line; ``ITEM: UNITS``
and ``ITEM: TIME`` from newer LAMMPS are accepted and ignored.)

Entry points
------------
:func:`parse_dump`
    Pure function over the text of a (small) dump, returns every frame.
:func:`iter_dump`
    Streams a dump file frame by frame; memory is bounded by one frame.
:func:`read_last_frame`
    Reads only the last *complete* frame by scanning backwards from the end of
    the file, and reports a truncated final frame as a warning.
:func:`require_columns`
    Checks that a frame has the per-atom columns an analysis needs.

The frame grammar (:class:`Snapshot`, the line reader) is in :mod:`cotcal.parsers.dump_frames`;
writing frames (:func:`~cotcal.parsers.dump_write.write_dump`, ``format_dump``,
``snapshot_from_arrays``) lives in :mod:`cotcal.parsers.dump_write`.

Format violations raise :class:`cotcal.errors.ParseError` with the file name and
line (or byte offset) where the assumption broke. A frame cut short at the end of
the file (LIGGGHTS still running, or killed) is a *diagnostic*, not an error, when
the caller passes a ``warnings`` list.
"""

from __future__ import annotations

import gzip
import io
import os
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from cotcal.errors import ParseError
from cotcal.parsers.dump_frames import (
    INTEGER_COLUMNS,
    Snapshot,
    _FrameReader,
    _frames,
    _show,
    _Truncated,
    require_columns,
)

__all__ = [
    "INTEGER_COLUMNS",
    "Snapshot",
    "iter_dump",
    "parse_dump",
    "read_last_frame",
    "require_columns",
]

_TIMESTEP_MARKER = b"ITEM: TIMESTEP"
_SCAN_CHUNK = 1 << 20  # bytes read per step when scanning backwards for the last frame


def parse_dump(
    text: str, *, warnings: list[str] | None = None, source: str = "<dump text>"
) -> list[Snapshot]:
    """Parse the text of a ``dump custom`` file into its frames.

    Pure function; meant for small dumps (use :func:`iter_dump` for big files).

    Parameters
    ----------
    text : str
        Whole dump text.
    warnings : list of str, optional
        If given, a truncated final frame is dropped and described here; if None, it
        raises :class:`ParseError`.
    source : str
        Name used in messages.

    Returns
    -------
    list of Snapshot
        Frames in file order.

    Raises
    ------
    ParseError
        Empty text, no ``ITEM: ATOMS`` section, non-numeric or ragged atom data, a
        frame declaring more atoms than it holds, or a truncated final frame when
        ``warnings`` is None.

    Examples
    --------
    >>> text = '''ITEM: TIMESTEP
    ... 100
    ... ITEM: NUMBER OF ATOMS
    ... 2
    ... ITEM: BOX BOUNDS ff ff ff
    ... -0.1 0.1
    ... -0.1 0.1
    ... 0 0.3
    ... ITEM: ATOMS id type x y z radius
    ... 1 1 0.0 0.0 0.01 0.01
    ... 2 2 0.05 0.0 0.015 0.015
    ... '''
    >>> (snap,) = parse_dump(text)
    >>> snap.timestep, snap.n_atoms, snap.columns[:3]
    (100, 2, ('id', 'type', 'x'))
    >>> snap.data["type"].tolist(), snap.data["radius"].tolist()
    ([1, 2], [0.01, 0.015])
    """
    reader = _FrameReader(io.BytesIO(text.encode("utf-8")), source)
    hint = "; pass warnings=[] to keep the complete frames"
    return list(_frames(reader, warnings, strict_hint=hint))


def _open(path: Path) -> BinaryIO:
    try:
        if path.suffix == ".gz":
            return gzip.open(path, "rb")  # type: ignore[return-value]
        return open(path, "rb", buffering=1 << 20)
    except FileNotFoundError:
        raise ParseError(f"dump file not found: {path}") from None
    except IsADirectoryError:
        raise ParseError(f"dump path is a directory, not a file: {path}") from None


def iter_dump(path: str | os.PathLike, *, warnings: list[str] | None = None) -> Iterator[Snapshot]:
    """Stream the frames of a dump file one at a time.

    Memory is bounded by one frame: the header is read line by line, then the
    ``NUMBER OF ATOMS`` lines are read in a few large chunks and converted in bulk by
    pandas' C parser (about 4x :func:`numpy.loadtxt`; np.loadtxt still takes blocks under
    64 KiB and those pandas refuses, e.g. with ``nan``). ``*.gz`` files are read through
    :mod:`gzip`.

    Parameters
    ----------
    path : path-like
        Dump file written by ``dump custom``.
    warnings : list of str, optional
        If given, a truncated final frame ends the iteration and is described here;
        if None, it raises :class:`ParseError`.

    Yields
    ------
    Snapshot

    Examples
    --------
    >>> for snap in iter_dump("dump.settle"):  # doctest: +SKIP
    ...     print(snap.timestep, snap.data["z"].min())
    """
    path = Path(path)
    with _open(path) as stream:
        reader = _FrameReader(stream, str(path))
        hint = "; use read_last_frame() or pass warnings=[] to keep the complete frames"
        yield from _frames(reader, warnings, strict_hint=hint)


def _marker_offsets_backward(stream: BinaryIO, size: int) -> Iterator[int]:
    """Byte offsets of lines starting with ``ITEM: TIMESTEP``, last first."""
    marker = _TIMESTEP_MARKER
    end = size
    tail = b""  # the first bytes of the previously read (later) chunk, to catch split markers
    while end > 0:
        start = max(0, end - _SCAN_CHUNK)
        stream.seek(start)
        chunk = stream.read(end - start) + tail
        found = []
        pos = chunk.find(marker)
        while pos != -1:
            if (start + pos == 0) or (pos > 0 and chunk[pos - 1 : pos] == b"\n"):
                if start + pos < end:  # markers in `tail` were reported by the previous chunk
                    found.append(start + pos)
            elif pos == 0 and start > 0:
                stream.seek(start - 1)
                if stream.read(1) == b"\n":
                    found.append(start)
            pos = chunk.find(marker, pos + 1)
        yield from reversed(found)
        tail = chunk[: len(marker) - 1]
        end = start


def read_last_frame(path: str | os.PathLike) -> tuple[Snapshot, list[str]]:
    """Read the last complete frame of a dump file.

    The file is scanned backwards for the last ``ITEM: TIMESTEP`` line, so only the
    final frame is parsed whatever the file size. If that frame is cut short (the run
    is still writing, or was killed), the frame before it is used and a warning says so.

    Parameters
    ----------
    path : path-like
        Dump file written by ``dump custom`` (``*.gz`` is read sequentially).

    Returns
    -------
    snapshot : Snapshot
        The last complete frame.
    warnings : list of str
        Diagnostics (truncated final frame).

    Raises
    ------
    ParseError
        Empty file, no ``ITEM: ATOMS`` section, no complete frame, or malformed data in
        the frame being read.

    Examples
    --------
    >>> snap, warns = read_last_frame("tests/data/liggghts/dump.3.8.settle10.1")  # doctest: +SKIP
    >>> snap.timestep, warns  # doctest: +SKIP
    (3000, [])
    """
    path = Path(path)
    warnings: list[str] = []
    if path.suffix == ".gz":
        last = None
        for last in iter_dump(path, warnings=warnings):  # noqa: B007 - keep the last one
            pass
        return last, warnings  # iter_dump raised if there was no frame
    with _open(path) as stream:
        size = os.fstat(stream.fileno()).st_size
        if size == 0 or not stream.read(_SCAN_CHUNK).strip():
            raise ParseError(f"{path}: empty dump (no frames)")
        first_frame_offset = None
        for offset in _marker_offsets_backward(stream, size):
            first_frame_offset = offset
            stream.seek(offset)
            reader = _FrameReader(
                stream,
                str(path),
                where=f" (frame starting at byte {offset})",
                first_in_file=offset == 0,
            )
            try:
                frame = reader.read_frame()
            except _Truncated as trunc:
                ts = "" if trunc.timestep is None else f" (timestep {trunc.timestep})"
                warnings.append(
                    f"{path}: last frame{ts} is incomplete: {trunc}; using the frame before it"
                )
                continue
            if frame is None:  # cannot happen: the offset points at an ITEM line
                continue
            if warnings:
                warnings[-1] = warnings[-1].replace(
                    "using the frame before it", f"using timestep {frame.timestep}"
                )
            else:
                rest = reader.read_rest(256)
                if rest.strip():
                    first = rest.lstrip().splitlines()[0]
                    warnings.append(
                        f"{path}: incomplete data after the last complete frame (timestep "
                        f"{frame.timestep}) ignored: {_show(first)}"
                    )
            return frame, warnings
        if first_frame_offset is None:
            # No 'ITEM: TIMESTEP' anywhere: let the sequential reader explain why.
            stream.seek(0)
            reader = _FrameReader(stream, str(path))
            for frame in _frames(reader, warnings, strict_hint=""):
                return frame, warnings  # pragma: no cover - a frame needs a TIMESTEP
        raise ParseError(f"{path}: no complete frame; " + " ".join(warnings))
