"""The ``dump custom`` frame grammar: :class:`Snapshot`, column checks, and the line-level reader.

:mod:`cotcal.parsers.dump` opens files and re-exports the public names of this module.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import BinaryIO

import numpy as np

from cotcal.errors import ParseError

__all__ = ["INTEGER_COLUMNS", "Snapshot", "require_columns"]

#: Per-atom columns that LAMMPS/LIGGGHTS write as integers; they are returned as int64.
INTEGER_COLUMNS = frozenset(
    {"id", "type", "mol", "proc", "procp1", "ix", "iy", "iz", "id_multisphere"}
)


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
    >>> from cotcal.parsers.dump import parse_dump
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
        # bytes read from the stream past the last atom block; lines are served from here first
        self._ahead = b""
        self._ahead_pos = 0
        self.complete_frames = 0

    # -- low-level line access
    def _readline(self) -> bytes:
        if self._pushback:
            line = self._pushback.pop()
        elif self._ahead_pos < len(self._ahead):
            start = self._ahead_pos
            end = self._ahead.find(b"\n", start) + 1
            if end:
                line, self._ahead_pos = self._ahead[start:end], end
            else:
                line = self._ahead[start:] + self.stream.readline()
                self._ahead, self._ahead_pos = b"", 0
        else:
            line = self.stream.readline()
        if line:
            self.lineno += 1
        return line

    def read_rest(self, size: int) -> bytes:
        """Up to ``size`` bytes that follow the last line read (consumes them)."""
        rest = b"".join(reversed(self._pushback)) + self._ahead[self._ahead_pos :]
        self._pushback, self._ahead, self._ahead_pos = [], b"", 0
        if len(rest) < size:
            rest += self.stream.read(size - len(rest))
        return rest[:size]

    def _read_lines(self, count: int) -> tuple[bytes, int]:
        """The next ``count`` lines as one bytes object, and its number of newlines (fewer
        only at the end of the file). Reads a few chunks sized from the mean line length so
        far (98 % of it, so that a small last chunk holds the end); keeps what follows."""
        chunks = [self._ahead[self._ahead_pos :]]
        before_last, have, size = 0, _newlines(chunks[0]), len(chunks[0])
        self._ahead, self._ahead_pos = b"", 0
        while have < count:
            want = (count - have) * size * 49 // (50 * have) if have else 1 << 16
            chunks.append(self.stream.read(max(want, 1 << 12)))
            if not chunks[-1]:
                break
            before_last, have, size = have, have + _newlines(chunks[-1]), size + len(chunks[-1])
        if have > count or (have == count and not chunks[-1].endswith(b"\n")):
            last = np.frombuffer(chunks[-1], np.uint8)  # runs past the block: cut after its end
            cut = int(np.flatnonzero(last == 10)[count - before_last - 1]) + 1 if count else 0
            chunks[-1], self._ahead, have = chunks[-1][:cut], chunks[-1][cut:], count
            del last
        return b"".join(chunks), have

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
        if self._pushback or self._ahead_pos < len(self._ahead):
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
        if self._pushback:  # cannot happen after an ITEM: line, but keep the order honest
            raise self._error("internal error: pending lines before the atom block")
        block, complete = self._read_lines(n_atoms)
        ncols = len(columns)
        # LAMMPS/LIGGGHTS end every line with a newline: a last line without one was cut
        # while being written (its last number may be incomplete), so the frame is truncated.
        if complete < n_atoms:
            detail = (
                " (the last line has no newline: cut while being written?)"
                if block and not block.endswith(b"\n")
                else ""
            )
            raise _Truncated(
                f"frame at timestep {timestep} is truncated: {n_atoms} atom lines declared, "
                f"{complete} complete{detail}",
                timestep,
            )
        by_column = _columns_fast(block, n_atoms, ncols) if n_atoms else np.empty((ncols, 0))
        lines = None if by_column is not None else [ln + b"\n" for ln in block.split(b"\n")[:-1]]
        del block  # free the text before the column copy: peak memory is about one frame
        if lines is not None:  # unusual data (nan, bad lines): numpy's parser and its errors
            try:
                array = np.loadtxt(lines, dtype=np.float64, comments=None, ndmin=2)
            except ValueError as err:
                raise self._atom_block_error(lines, header_line, timestep, ncols, err) from None
            if array.shape != (n_atoms, ncols):
                raise self._atom_block_error(lines, header_line, timestep, ncols, None)
            del lines
            by_column = np.ascontiguousarray(array.T)
        self.lineno += n_atoms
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


#: Smaller atom blocks go to ``np.loadtxt``: ``read_csv`` costs ~1 ms a call, the time
#: ``np.loadtxt`` takes for ~300 lines; past ~1000 lines (64 KiB) pandas is faster.
_FAST_MIN_BYTES = 1 << 16
#: pandas' C parser, strict: every token a float (no NA strings, quotes or comments), so it
#: succeeds only where ``np.loadtxt`` gives the same array. ``sep=r"\s+"`` is pandas' C
#: whitespace tokenizer (not the regex engine); one space, as LAMMPS writes, is ~1.5x faster.
_READ_CSV = dict(
    sep=r"\s+", engine="c", header=None, index_col=False, dtype=np.float64,
    na_filter=False, quoting=csv.QUOTE_NONE, comment=None,
)


def _columns_fast(block: bytes, n_atoms: int, ncols: int) -> list[np.ndarray] | None:
    """The atom block as ``ncols`` float64 arrays of shape (n_atoms,), or None.

    Tries values separated by one space (an extra last column takes the empty field of a
    trailing space, as LIGGGHTS writes; it must be empty), then any whitespace. None for
    a small block, or where both refuse the block or give another shape (ragged or
    non-numeric lines, ``nan``, which pandas does not read as a float): the caller then
    takes :func:`numpy.loadtxt`'s path, which gives the values or the precise error.
    """
    if len(block) < _FAST_MIN_BYTES:
        return None
    import pandas as pd  # the parsers are imported by light commands; pandas only when read

    one_space = dict(_READ_CSV, sep=" ", names=range(ncols + 1), na_filter=True,
                     keep_default_na=False, na_values={ncols: [""]})
    for options in (one_space, _READ_CSV):
        try:
            frame = pd.read_csv(io.BytesIO(block), **options)
        except ValueError:  # ParserError, EmptyDataError, UnicodeDecodeError, bad float
            continue
        if frame.shape[1] > ncols and not frame.pop(ncols).isna().all():
            continue  # a value after the last column
        if frame.shape == (n_atoms, ncols):
            return [frame[name].to_numpy(dtype=np.float64) for name in frame.columns]
    return None


def _newlines(data: bytes) -> int:
    return int(np.count_nonzero(np.frombuffer(data, np.uint8) == 10))  # 3x bytes.count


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
