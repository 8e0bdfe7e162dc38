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
:func:`write_dump`, :func:`format_dump`
    Write frames in the same format (for tests and for filtered exports).

Format violations raise :class:`cotcal.errors.ParseError` with the file name and
line (or byte offset) where the assumption broke. A frame cut short at the end of
the file (LIGGGHTS still running, or killed) is a *diagnostic*, not an error, when
the caller passes a ``warnings`` list.
"""

from __future__ import annotations

import gzip
import io
import itertools
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np

from cotcal.errors import ParseError

__all__ = [
    "Snapshot",
    "format_dump",
    "iter_dump",
    "parse_dump",
    "read_last_frame",
    "require_columns",
    "write_dump",
]

#: Per-atom columns that LAMMPS/LIGGGHTS write as integers; they are returned as int64.
INTEGER_COLUMNS = frozenset(
    {"id", "type", "mol", "proc", "procp1", "ix", "iy", "iz", "id_multisphere"}
)

_TIMESTEP_MARKER = b"ITEM: TIMESTEP"
_SCAN_CHUNK = 1 << 20  # bytes read per step when scanning backwards for the last frame


@dataclass(frozen=True, eq=False)
class Snapshot:
    """One frame of a ``dump custom`` file.

    Attributes
    ----------
    timestep : int
        Value of ``ITEM: TIMESTEP``.
    box : (3, 2) float ndarray
        ``[[xlo, xhi], [ylo, yhi], [zlo, zhi]]`` in the dump's length unit (metres for
        ``units si``). For a triclinic box these are the bounding-box values LAMMPS
        writes; the tilt factors are in :attr:`tilt`. All NaN if the frame had no
        ``ITEM: BOX BOUNDS``.
    columns : tuple of str
        Column names in file order (from ``ITEM: ATOMS``).
    data : dict of str to (n_atoms,) ndarray
        One read-only array per column. Integer columns (``id``, ``type``, ``mol``,
        ``ix`` ...) are int64, every other column float64.
    boundary : tuple of str
        Boundary flags of ``ITEM: BOX BOUNDS`` (e.g. ``("ff", "ff", "ff")``).
    tilt : (3,) float ndarray or None
        ``xy, xz, yz`` for a triclinic box, else None.
    """

    timestep: int
    box: np.ndarray
    columns: tuple[str, ...]
    data: dict[str, np.ndarray]
    boundary: tuple[str, ...] = ()
    tilt: np.ndarray | None = field(default=None)

    @property
    def n_atoms(self) -> int:
        """Number of atoms (rows) in the frame."""
        if not self.columns:
            return 0
        return int(self.data[self.columns[0]].shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        """``snapshot["x"]`` is ``snapshot.data["x"]``, with a ParseError naming the columns."""
        try:
            return self.data[name]
        except KeyError:
            require_columns(self, [name])
            raise  # unreachable: require_columns raised

    def select(self, mask: np.ndarray) -> Snapshot:
        """Return a new snapshot holding only the atoms where ``mask`` is true.

        Parameters
        ----------
        mask : (n_atoms,) bool ndarray, or an integer index array
        """
        mask = np.asarray(mask)
        data = {}
        for name in self.columns:
            col = self.data[name][mask]
            col.setflags(write=False)
            data[name] = col
        return Snapshot(self.timestep, self.box, self.columns, data, self.boundary, self.tilt)


def require_columns(snapshot: Snapshot, names: Iterable[str]) -> None:
    """Raise :class:`ParseError` unless every name in ``names`` is a column of ``snapshot``.

    The message lists the missing columns and the columns that are present, so the
    user can fix the ``dump custom`` line of the deck.

    Examples
    --------
    >>> snap = parse_dump(
    ...     "ITEM: TIMESTEP\\n0\\nITEM: NUMBER OF ATOMS\\n1\\n"
    ...     "ITEM: BOX BOUNDS ff ff ff\\n0 1\\n0 1\\n0 1\\nITEM: ATOMS id x y z\\n1 0 0 0\\n")[0]
    >>> require_columns(snap, ["x", "y", "z", "radius"])
    Traceback (most recent call last):
    ...
    cotcal.errors.ParseError: dump frame at timestep 0 lacks column(s) radius; columns present: \
id x y z (add them to the 'dump custom' line of the deck)
    """
    missing = [name for name in names if name not in snapshot.data]
    if missing:
        raise ParseError(
            f"dump frame at timestep {snapshot.timestep} lacks column(s) {' '.join(missing)}; "
            f"columns present: {' '.join(snapshot.columns) or '(none)'} "
            "(add them to the 'dump custom' line of the deck)"
        )


# ----------------------------------------------------------------------------- reading


class _Truncated(Exception):
    """Internal: the frame being read ends with the file (not a format violation)."""

    def __init__(self, message: str, timestep: int | None):
        super().__init__(message)
        self.timestep = timestep


class _FrameReader:
    """Reads frames from a binary line stream; tracks line numbers for messages."""

    def __init__(
        self,
        stream: BinaryIO,
        source: str,
        *,
        first_line: int = 1,
        where: str = "",
        first_in_file: bool = True,
    ):
        self.stream = stream
        self.first_in_file = first_in_file
        self.source = source
        self.lineno = first_line - 1  # number of the last line read
        self.where = where  # e.g. " (frame starting at byte 1234)" when line numbers are unknown
        self._pushback: list[bytes] = []
        self.complete_frames = 0

    # -- low-level line access
    def _readline(self) -> bytes:
        if self._pushback:
            line = self._pushback.pop()
        else:
            line = self.stream.readline()
        if line:
            self.lineno += 1
        return line

    def _unread(self, line: bytes) -> None:
        self._pushback.append(line)
        self.lineno -= 1

    def _loc(self) -> str:
        if self.where:
            return f"{self.source}{self.where}"
        return f"{self.source}, line {self.lineno}"

    def _error(self, message: str) -> ParseError:
        return ParseError(f"{self._loc()}: {message}")

    def _value_line(self, item: str, timestep: int | None) -> bytes:
        line = self._readline()
        if not line:
            raise _Truncated(f"file ends after 'ITEM: {item}'", timestep)
        if not line.endswith(b"\n") and self._at_eof():
            raise _Truncated(f"file ends inside the value of 'ITEM: {item}'", timestep)
        return line

    def _at_eof(self) -> bool:
        if self._pushback:
            return False
        peek = getattr(self.stream, "peek", None)
        if peek is not None:
            return not peek(1)
        pos = self.stream.tell()
        at_end = not self.stream.read(1)
        self.stream.seek(pos)
        return at_end

    def _int_value(self, item: str, timestep: int | None) -> int:
        line = self._value_line(item, timestep)
        try:
            return int(line.split()[0])
        except (ValueError, IndexError):
            raise self._error(
                f"expected an integer after 'ITEM: {item}', found {_show(line)}"
            ) from None

    # -- one frame
    def read_frame(self) -> Snapshot | None:
        """Return the next frame, None at a clean end of file.

        Raises ParseError on a format violation and _Truncated when the file ends inside
        the frame.
        """
        timestep: int | None = None
        n_atoms: int | None = None
        box = np.full((3, 2), np.nan)
        boundary: tuple[str, ...] = ()
        tilt = None
        seen: list[str] = []
        while True:
            line = self._readline()
            if not line:
                if not seen:
                    return None
                if self.first_in_file and self.complete_frames == 0 and "ATOMS" not in seen:
                    raise ParseError(
                        f"{self.source}: no 'ITEM: ATOMS' section found "
                        f"(items seen: {', '.join(dict.fromkeys(seen))}); is this a "
                        "'dump custom' file? (a truncated first frame looks the same)"
                    )
                raise _Truncated(
                    f"file ends in the header of the frame ({', '.join(seen)} read)", timestep
                )
            stripped = line.strip()
            if not stripped:
                continue
            if not line.endswith(b"\n"):  # readline() stops without a newline only at EOF
                raise _Truncated(f"file ends inside the line {_show(line)}", timestep)
            if not stripped.startswith(b"ITEM:"):
                if not seen and self.complete_frames == 0 and self.lineno == 1:
                    raise self._error(
                        f"not a LAMMPS/LIGGGHTS dump: first line is {_show(line)}, "
                        "expected 'ITEM: TIMESTEP'"
                    )
                raise self._error(f"expected an 'ITEM:' line, found {_show(line)}")
            item = stripped[5:].strip().decode("ascii", "replace")
            key = item.split()[0].upper() if item else ""
            if key == "TIMESTEP":
                if "TIMESTEP" in seen:
                    raise self._error(
                        f"frame at timestep {timestep} has no 'ITEM: ATOMS' section before "
                        "the next 'ITEM: TIMESTEP'"
                    )
                seen.append("TIMESTEP")
                timestep = self._int_value("TIMESTEP", None)
            elif item.upper().startswith("NUMBER OF ATOMS"):
                seen.append("NUMBER OF ATOMS")
                n_atoms = self._int_value("NUMBER OF ATOMS", timestep)
                if n_atoms < 0:
                    raise self._error(f"negative atom count {n_atoms}")
            elif item.upper().startswith("BOX BOUNDS"):
                seen.append("BOX BOUNDS")
                box, boundary, tilt = self._box(item, timestep)
            elif key == "ATOMS":
                seen.append("ATOMS")
                return self._atoms(item, timestep, n_atoms, box, boundary, tilt)
            elif key in ("UNITS", "TIME"):
                seen.append(key)
                self._value_line(key, timestep)
            else:
                # Unknown item (e.g. 'NUMBER OF ENTRIES' of a 'dump local'): skip its body.
                seen.append(item)
                while True:
                    body = self._readline()
                    if not body:
                        break
                    if body.lstrip().startswith(b"ITEM:"):
                        self._unread(body)
                        break

    def _box(self, item: str, timestep: int | None):
        flags = item.split()[2:]
        triclinic = flags[:3] == ["xy", "xz", "yz"]
        boundary = tuple(flags[3:] if triclinic else flags)
        box = np.empty((3, 2))
        tilt = np.empty(3) if triclinic else None
        for axis in range(3):
            line = self._value_line("BOX BOUNDS", timestep)
            try:
                values = [float(tok) for tok in line.split()]
            except ValueError:
                raise self._error(f"non-numeric box bound {_show(line)}") from None
            need = 3 if triclinic else 2
            if len(values) < need:
                if self._at_eof() and not line.endswith(b"\n"):
                    raise _Truncated("file ends inside the box bounds", timestep)
                raise self._error(
                    f"expected {need} numbers on a box-bound line, found {_show(line)}"
                )
            box[axis] = values[:2]
            if tilt is not None:
                tilt[axis] = values[2]
        box.setflags(write=False)
        if tilt is not None:
            tilt.setflags(write=False)
        return box, boundary, tilt

    def _atoms(self, item, timestep, n_atoms, box, boundary, tilt) -> Snapshot:
        header_line = self.lineno
        columns = tuple(item.split()[1:])
        if timestep is None:
            raise self._error("'ITEM: ATOMS' before any 'ITEM: TIMESTEP'")
        if n_atoms is None:
            raise self._error(f"frame at timestep {timestep} has no 'ITEM: NUMBER OF ATOMS'")
        if not columns:
            raise self._error("'ITEM: ATOMS' names no columns")
        dupes = sorted({c for c in columns if columns.count(c) > 1})
        if dupes:
            raise self._error(f"duplicate column name(s) in 'ITEM: ATOMS': {' '.join(dupes)}")
        if self._pushback:  # cannot happen after an ITEM: line, but keep islice honest
            raise self._error("internal error: pending lines before the atom block")
        lines = list(itertools.islice(self.stream, n_atoms))
        ncols = len(columns)
        # LAMMPS/LIGGGHTS end every line with a newline: a last line without one was cut
        # while being written (its last number may be incomplete), so the frame is truncated.
        if len(lines) < n_atoms or (lines and not lines[-1].endswith(b"\n")):
            complete = len(lines) - (0 if not lines or lines[-1].endswith(b"\n") else 1)
            detail = (
                " (the last line has no newline: cut while being written?)"
                if lines and not lines[-1].endswith(b"\n")
                else ""
            )
            raise _Truncated(
                f"frame at timestep {timestep} is truncated: {n_atoms} atom lines declared, "
                f"{complete} complete{detail}",
                timestep,
            )
        if n_atoms == 0:
            array = np.empty((0, ncols))
        else:
            try:
                array = np.loadtxt(lines, dtype=np.float64, comments=None, ndmin=2)
            except ValueError as err:
                raise self._atom_block_error(lines, header_line, timestep, ncols, err) from None
        if array.shape != (n_atoms, ncols):
            raise self._atom_block_error(lines, header_line, timestep, ncols, None)
        self.lineno += len(lines)
        del lines  # free the text before the column copy: peak memory is about one frame
        by_column = np.ascontiguousarray(array.T)
        del array
        data: dict[str, np.ndarray] = {}
        for index, name in enumerate(columns):
            col = by_column[index]
            if name in INTEGER_COLUMNS:
                col = np.rint(col).astype(np.int64)
            col.setflags(write=False)
            data[name] = col
        self.complete_frames += 1
        return Snapshot(timestep, box, columns, data, boundary, tilt)

    def _atom_block_error(self, lines, header_line, timestep, ncols, err) -> ParseError:
        """Find the offending atom line and describe it."""
        for offset, line in enumerate(lines):
            tokens = line.split()
            lineno = header_line + offset + 1
            loc = (
                f"{self.source}{self.where}, atom line {offset + 1}"
                if self.where
                else f"{self.source}, line {lineno}"
            )
            if line.lstrip().startswith(b"ITEM:"):
                return ParseError(
                    f"{loc}: frame at timestep {timestep} declares {len(lines)} atoms but only "
                    f"{offset} atom lines come before the next 'ITEM:' line"
                )
            if len(tokens) != ncols:
                return ParseError(
                    f"{loc}: expected {ncols} values (one per column of 'ITEM: ATOMS'), "
                    f"found {len(tokens)}: {_show(line)}"
                )
            for tok in tokens:
                try:
                    float(tok)
                except ValueError:
                    return ParseError(
                        f"{loc}: non-numeric value {tok.decode('ascii', 'replace')!r} "
                        f"in atom data: {_show(line)}"
                    )
        detail = f" ({err})" if err is not None else ""
        return ParseError(f"{self.source}: malformed atom block at timestep {timestep}{detail}")


def _show(line: bytes, limit: int = 80) -> str:
    text = line.decode("ascii", "replace").rstrip("\r\n")
    if len(text) > limit:
        text = text[:limit] + "..."
    return repr(text)


def _frames(
    reader: _FrameReader, warnings: list[str] | None, *, strict_hint: str
) -> Iterator[Snapshot]:
    while True:
        try:
            frame = reader.read_frame()
        except _Truncated as trunc:
            ts = "" if trunc.timestep is None else f" (timestep {trunc.timestep})"
            message = f"{reader.source}: last frame{ts} is incomplete: {trunc}"
            if reader.complete_frames == 0:
                raise ParseError(f"{message}; the file holds no complete frame") from None
            if warnings is None:
                raise ParseError(f"{message}{strict_hint}") from None
            warnings.append(
                f"{message}; ignored it ({reader.complete_frames} complete frames read)"
            )
            return
        if frame is None:
            if reader.complete_frames == 0:
                raise ParseError(f"{reader.source}: empty dump (no frames)")
            return
        yield frame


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

    Memory is bounded by one frame: the header is read line by line, then exactly
    ``NUMBER OF ATOMS`` lines are read and converted in bulk by :func:`numpy.loadtxt`
    (about 140 MB/s on one core). ``*.gz`` files are read through :mod:`gzip`.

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
                rest = stream.read(256)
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


# ----------------------------------------------------------------------------- writing


def format_dump(snapshots: Sequence[Snapshot], *, float_format: str = "%.10g") -> str:
    """Return the ``dump custom`` text of ``snapshots`` (inverse of :func:`parse_dump`).

    Parameters
    ----------
    snapshots : sequence of Snapshot
    float_format : str
        printf-style format of float columns; integer columns are written with ``%d``.
    """
    out = io.StringIO()
    _write(out, snapshots, float_format)
    return out.getvalue()


def write_dump(
    path: str | os.PathLike,
    snapshots: Sequence[Snapshot] | Snapshot,
    *,
    float_format: str = "%.10g",
) -> Path:
    """Write frames to ``path`` in the ``dump custom`` text format; returns the path.

    Parameters
    ----------
    path : path-like
    snapshots : Snapshot or sequence of Snapshot
    float_format : str
        printf-style format of float columns (``%.17g`` round-trips exactly).
    """
    if isinstance(snapshots, Snapshot):
        snapshots = [snapshots]
    path = Path(path)
    with open(path, "w", encoding="ascii", newline="\n") as handle:
        _write(handle, snapshots, float_format)
    return path


def _write(handle, snapshots: Sequence[Snapshot], float_format: str) -> None:
    for snap in snapshots:
        boundary = " ".join(snap.boundary) if snap.boundary else "ff ff ff"
        handle.write(f"ITEM: TIMESTEP\n{snap.timestep}\nITEM: NUMBER OF ATOMS\n{snap.n_atoms}\n")
        box = np.asarray(snap.box, dtype=float)
        if snap.tilt is not None:
            handle.write(f"ITEM: BOX BOUNDS xy xz yz {boundary}\n")
            for axis in range(3):
                lo, hi, t = float(box[axis, 0]), float(box[axis, 1]), float(snap.tilt[axis])
                handle.write(f"{lo!r} {hi!r} {t!r}\n")
        else:
            handle.write(f"ITEM: BOX BOUNDS {boundary}\n")
            for axis in range(3):
                handle.write(f"{float(box[axis, 0])!r} {float(box[axis, 1])!r}\n")
        handle.write("ITEM: ATOMS " + " ".join(snap.columns) + "\n")
        if snap.n_atoms:
            table = np.column_stack([np.asarray(snap.data[c], dtype=float) for c in snap.columns])
            fmt = ["%d" if c in INTEGER_COLUMNS else float_format for c in snap.columns]
            np.savetxt(handle, table, fmt=fmt, delimiter=" ")


def snapshot_from_arrays(
    timestep: int,
    columns: dict[str, np.ndarray],
    *,
    box: np.ndarray | None = None,
    boundary: tuple[str, ...] = ("ff", "ff", "ff"),
) -> Snapshot:
    """Build a :class:`Snapshot` from per-atom arrays (for tests and synthetic heaps).

    Parameters
    ----------
    timestep : int
    columns : dict of str to (n,) array
        Column name to values, in output order; all arrays the same length.
    box : (3, 2) array, optional
        Defaults to the bounding box of ``x``, ``y``, ``z`` (or the unit cube).
    boundary : tuple of str
    """
    names = tuple(columns)
    data = {}
    lengths = {np.asarray(v).shape for v in columns.values()}
    if len(lengths) > 1:
        raise ValueError(f"columns have different shapes: {sorted(lengths)}")
    for name in names:
        col = np.array(columns[name], dtype=np.int64 if name in INTEGER_COLUMNS else np.float64)
        col.setflags(write=False)
        data[name] = col
    if box is None:
        if all(k in data for k in "xyz") and data["x"].size:
            box = np.array([[data[k].min(), data[k].max()] for k in "xyz"])
        else:
            box = np.array([[0.0, 1.0]] * 3)
    box = np.array(box, dtype=float).reshape(3, 2)
    box.setflags(write=False)
    return Snapshot(int(timestep), box, names, data, tuple(boundary), None)
