"""Genome snapshots on disk: one append-only ``genomes.npy`` of one record per snapshot.

A record holds a step's ``steps`` (int64), ``genomes`` (N, G) float64 and the lineage of
every locus, each (N, G): ``founders`` (int32, the founding robot its value descends
from), ``sources`` (int32, the robot it last came from, -1: never transferred) and
``times`` (int64, the step it arrived, -1: never). The file is a plain NumPy ``.npy`` of
that structured dtype, so ``np.load(path)["genomes"]`` is the (K, N, G) history, and
``mmap_mode="r"`` reads one snapshot of a long 10,000-robot run without loading the rest.

Why not ``genomes.npz``, as before: a zip member cannot grow, so every snapshot rewrote
the whole archive and the k-th snapshot copied k snapshots' worth (quadratic in the
snapshot count; 8 % of a 10,000-robot benchmark run at ten snapshots, measured). Here a
snapshot appends one record and then rewrites the fixed-size header with the new count,
so it costs the same at the thousandth snapshot as at the first. A crash between the two
writes leaves the file readable with the earlier count (NumPy reads exactly the records
the header names). :func:`load_genomes` still reads the ``genomes.npz`` of older runs.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import BinaryIO

import numpy as np
import numpy.lib.format as npf

from embodied.config import ConfigError

__all__ = ["FIELDS", "SnapshotFile", "convert_npz", "load_genomes", "snapshot_dtype"]

FIELDS = ("steps", "genomes", "founders", "sources", "times")
_MAGIC = b"\x93NUMPY\x01\x00"
_PREFIX = len(_MAGIC) + 2
_WIDEST = 10**15  # the header keeps room for a count this long


def snapshot_dtype(n: int, g: int) -> np.dtype:
    """The record of one snapshot of n robots with g genes each."""
    return np.dtype(
        [
            ("steps", "<i8"),
            ("genomes", "<f8", (n, g)),
            ("founders", "<i4", (n, g)),
            ("sources", "<i4", (n, g)),
            ("times", "<i8", (n, g)),
        ]
    )


def _header_text(dtype: np.dtype, count: int) -> str:
    descr = npf.dtype_to_descr(dtype)
    return f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': ({count},), }}"


def _header_size(dtype: np.dtype) -> int:
    """Bytes of the header: room for any count up to 10**15, a multiple of 64 as NumPy
    writes them (so the records stay aligned for memory mapping)."""
    return -(-(_PREFIX + len(_header_text(dtype, _WIDEST)) + 1) // 64) * 64


def _header(dtype: np.dtype, count: int, size: int) -> bytes:
    text = _header_text(dtype, count)
    text += " " * (size - _PREFIX - len(text) - 1) + "\n"
    return _MAGIC + struct.pack("<H", size - _PREFIX) + text.encode("latin1")


class SnapshotFile:
    """The open ``genomes.npy`` of a run: :meth:`append` adds a record, :meth:`keep`
    cuts back to a prefix (a resumed run), :meth:`close` closes it.

    Args:
        path: the file.
        dtype: :func:`snapshot_dtype` of the run, to start a new empty file; ``None`` to
            open an existing one (its dtype is read from it and checked).

    Raises:
        ConfigError: an existing file is not a snapshot file.
    """

    def __init__(self, path: Path, dtype: np.dtype | None = None) -> None:
        self.path = Path(path)
        self.count = 0
        if dtype is not None:
            self.dtype = dtype
            self.size = _header_size(dtype)
            self._f: BinaryIO = open(self.path, "w+b")
            self._write_header()
        else:
            self._f = open(self.path, "r+b")
            try:
                self._check()
            except BaseException:
                self._f.close()
                raise

    def _check(self) -> None:
        f = self._f
        try:
            major, _ = npf.read_magic(f)
            read = npf.read_array_header_1_0 if major == 1 else npf.read_array_header_2_0
            shape, fortran, dtype = read(f)
        except (ValueError, SyntaxError, OSError) as exc:
            raise ConfigError("genomes.npy", str(self.path), f"a snapshot file ({exc})") from None
        g = dtype.fields["genomes"][0].shape if dtype.names == FIELDS else ()
        if (
            len(g) != 2
            or dtype != snapshot_dtype(*g)
            or fortran
            or len(shape) != 1
            or f.tell() != _header_size(dtype)
        ):
            raise ConfigError("genomes.npy", f"{shape} {dtype}", "a file of genome snapshots")
        self.dtype = dtype
        self.size = f.tell()
        on_disk = (os.fstat(f.fileno()).st_size - self.size) // dtype.itemsize
        self.count = min(int(shape[0]), on_disk)

    def _write_header(self) -> None:
        self._f.seek(0)
        self._f.write(_header(self.dtype, self.count, self.size))

    def append(
        self,
        step: int,
        genome: np.ndarray,
        founder: np.ndarray,
        source: np.ndarray,
        time: np.ndarray,
    ) -> None:
        """Add one snapshot: the record first, then the header that counts it."""
        parts = []
        for name, value in zip(FIELDS, (step, genome, founder, source, time), strict=True):
            field = self.dtype.fields[name][0]
            arr = np.asarray(value, dtype=field.base, order="C")
            if arr.shape != field.shape:
                raise ValueError(f"{name} of shape {arr.shape}, not {field.shape}")
            parts.append(arr)
        f = self._f
        try:
            f.seek(self.size + self.count * self.dtype.itemsize)
            for arr in parts:
                f.write(arr.data)
            f.flush()
            os.fsync(f.fileno())
            self.count += 1
            self._write_header()
            f.flush()
        except OSError as exc:  # named, as the run's one error line names the file
            raise OSError(exc.errno, exc.strerror, str(self.path)) from None

    def steps(self) -> list[int]:
        """The step of every snapshot in the file."""
        if self.count == 0:
            return []
        view = np.memmap(self.path, self.dtype, "r", self.size, (self.count,))
        return view["steps"].tolist()

    def keep(self, count: int, last: int | None) -> None:
        """Cut the file back to its first ``count`` snapshots, the last at step ``last``.

        Raises:
            ConfigError: the file holds fewer snapshots or others (not this run's file).
        """
        have = self.steps()
        if len(have) < count or (count and have[count - 1] != last):
            raise ConfigError(
                "genomes.npy",
                f"{self.count} snapshots, steps {have[:3]}...",
                f"the checkpoint's {count} snapshots, the last at step {last}",
            )
        self.count = count
        self._f.truncate(self.size + count * self.dtype.itemsize)
        self._write_header()
        self._f.flush()

    def sync(self) -> None:
        """Flush and fsync (the header included)."""
        self._f.flush()
        os.fsync(self._f.fileno())

    def fileno(self) -> int:
        return self._f.fileno()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()


def convert_npz(npz: Path, out: Path) -> None:
    """Write the snapshots of an older run's ``genomes.npz`` as ``out`` (``genomes.npy``).

    The npz is read whole, once (a resumed older run). The new file appears complete or
    not at all; the caller removes the npz after.

    Raises:
        ConfigError: the npz cannot be read or does not hold this run's snapshots.
    """
    tmp = out.with_name(out.name + ".tmp")
    try:
        with np.load(npz) as z:
            arrays = [z[name] for name in FIELDS]
        snap = SnapshotFile(tmp, snapshot_dtype(*arrays[1].shape[1:]))
        try:
            for k in range(len(arrays[0])):
                snap.append(*(int(a[k]) if a.ndim == 1 else a[k] for a in arrays))
        finally:
            snap.close()
    except (OSError, ValueError, KeyError) as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigError("genomes.npz", str(npz), f"this run's snapshots ({exc})") from None
    os.replace(tmp, out)


def load_genomes(folder: str | Path, mmap: bool = False) -> dict[str, np.ndarray]:
    """The genome history of a run folder: ``steps`` (K,), ``genomes``, ``founders``,
    ``sources``, ``times`` (K, N, G).

    Reads ``genomes.npy`` (memory-mapped with ``mmap=True``) or, for runs from before
    it, ``genomes.npz``.

    Raises:
        ConfigError: the folder has neither file, or it cannot be read.
    """
    folder = Path(folder)
    npy, npz = folder / "genomes.npy", folder / "genomes.npz"
    try:
        if npy.exists():
            data = np.load(npy, mmap_mode="r" if mmap else None)
            return {name: data[name] if mmap else data[name].copy() for name in FIELDS}
        if npz.exists():
            with np.load(npz) as z:
                return {name: z[name] for name in FIELDS}
    except (OSError, ValueError, KeyError, SyntaxError) as exc:
        raise ConfigError("genomes", str(folder), f"a readable genomes.npy ({exc})") from None
    raise ConfigError("genomes", str(folder), "a run folder with genomes.npy")
