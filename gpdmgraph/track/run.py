"""``TrackingRun``: everything a tracking run produced, in ``<name>.run.npz`` + ``<name>.run.json``.

The ``.npz`` holds a JSON ``header`` string (format ``gpdmgraph-run``, version, method, settings,
seed, bundle, model, frames, particles, spaces, latent_dim) and per-frame arrays: the estimate
(markers, pose vector, ground, heading), the weighted particles of the likelihood stage (space
int16, latent z float16, weight float32), the jumps between spaces (T, K, K), ESS, the seconds of
each of the five stages, frame numbers, and where truth exists the true markers and the error.
The ``.json`` is a readable summary. No pickle: plain arrays, ``allow_pickle=False``. 600 frames
x 1000 particles x d = 3 take about 10 MB. Run files and error metrics (``evaluate``) are a leaf
of the package: numpy only, no filter, vision or model imports.

Paths travel with the file: on disk, ``bundle`` and ``model`` are relative to the run file's
folder (POSIX separators; ``header["paths"] == "run-file"`` says so), so a data folder can be
moved or copied and its runs still find their capture and model. In memory they are usable from
the current directory (``load`` resolves them against the file). Older files without ``paths``
hold them as given when they were written (often relative to the folder the command ran in);
they are returned as stored, and readers such as the app search for them in the data folder.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gpdmgraph.atomic import write_npz, write_text
from gpdmgraph.errors import RunFileError
from gpdmgraph.track.evaluate import marker_errors
from gpdmgraph.track.stages import STAGES
from gpdmgraph.validate import (
    check_array,
    check_int,
    check_number,
    check_text,
    dumps_strict,
    loads_strict,
    not_an_npz,
)

FORMAT = "gpdmgraph-run"
VERSION = 1
ARRAYS = ("estimate_markers", "estimate_pose", "estimate_ground", "estimate_heading",
          "particles_space", "particles_z", "particles_weight", "jumps", "ess", "stage_seconds",
          "frame_numbers")
OPTIONAL = ("truth_markers", "error_mm")
HEADER_KEYS = ("format", "version", "method", "settings", "seed", "bundle", "model", "frames",
               "particles", "spaces", "latent_dim")
PATH_KEYS = ("bundle", "model")
RELATIVE_TO_RUN = "run-file"
"""``header["paths"]`` of files whose ``bundle`` and ``model`` are relative to the run file."""


RUN_FILE = ("a run is NAME.run.npz, written by 'gpdmgraph track', with NAME.run.json beside "
            "it")
"""What a run file is, for the messages that refuse a file that is none."""


def run_paths(path: str | Path) -> tuple[Path, Path]:
    """(``<name>.run.npz``, ``<name>.run.json``) of a run named by either file or by its stem."""
    path = Path(path)
    name = path.name
    for suffix in (".run.npz", ".run.json", ".npz", ".json"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return path.with_name(name + ".run.npz"), path.with_name(name + ".run.json")


@dataclass
class TrackingRun:
    """A tracking run: the header (method, settings, ...) and the per-frame arrays."""

    header: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(repr=False)

    @classmethod
    def from_records(cls, records: list, settings: Any, model: Any, seconds: float,
                     truth_markers: np.ndarray | None = None, method: str = "",
                     seed: int | None = None, bundle: str = "", model_path: str = "",
                     frame_numbers: np.ndarray | None = None) -> TrackingRun:
        """A run from the filter's frame records (:class:`~gpdmgraph.track.filter.FrameRecord`)."""
        if not records:
            raise ValueError("a run needs at least one tracked frame")
        n = len(records)
        arrays: dict[str, np.ndarray] = {
            "estimate_markers": np.stack([r.estimate_markers for r in records]).astype(np.float32),
            "estimate_pose": np.stack([r.estimate_pose for r in records]).astype(np.float32),
            "estimate_ground": np.stack([r.estimate_ground for r in records]).astype(np.float64),
            "estimate_heading": np.array([r.estimate_heading for r in records], np.float64),
            "particles_space": np.stack([r.space for r in records]).astype(np.int16),
            "particles_z": np.stack([r.z for r in records]).astype(np.float16),
            "particles_weight": np.stack([r.weights for r in records]).astype(np.float32),
            "jumps": np.stack([r.jumps for r in records]).astype(np.int32),
            "ess": np.array([r.ess for r in records], np.float32),
            "stage_seconds": np.stack([r.stage_seconds for r in records]).astype(np.float32),
            "frame_numbers": (np.arange(1, n + 1) if frame_numbers is None
                              else np.asarray(frame_numbers)[:n]).astype(np.int32),
        }
        if truth_markers is not None:
            truth = np.asarray(truth_markers, dtype=np.float32)[:n]
            arrays["truth_markers"] = truth
            arrays["error_mm"] = marker_errors(arrays["estimate_markers"], truth)
        header = {"format": FORMAT, "version": VERSION, "method": method,
                  "settings": settings.to_dict(), "seed": seed, "bundle": str(bundle),
                  "model": str(model_path), "frames": n, "particles": int(settings.particles),
                  "spaces": int(model.n_spaces), "latent_dim": int(model.latent_dim),
                  "seconds": float(seconds)}
        return cls(header, arrays)

    # ---- convenient views -----------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.header["frames"])

    @property
    def has_truth(self) -> bool:
        return "error_mm" in self.arrays

    @property
    def seconds(self) -> float:
        return float(self.header.get("seconds", float(self.arrays["stage_seconds"].sum())))

    @property
    def fps(self) -> float:
        """Frames tracked per second (0 when no time was recorded)."""
        return self.n_frames / self.seconds if self.seconds > 0 else 0.0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def summary(self) -> dict[str, Any]:
        """The readable ``.run.json`` content."""
        out: dict[str, Any] = {"method": self.header["method"], "frames": self.n_frames,
                               "particles": self.header["particles"],
                               "seconds": round(self.seconds, 3), "fps": round(self.fps, 2),
                               "seed": self.header["seed"], "bundle": self.header["bundle"],
                               "model": self.header["model"],
                               "mean_ess": float(self.arrays["ess"].mean()),
                               "stage_ms": dict(zip(
                                   STAGES, (1000 * self.arrays["stage_seconds"].mean(axis=0))
                                   .round(3).tolist(), strict=True))}
        if self.has_truth:
            err = self.arrays["error_mm"]
            out["mean_error_mm"] = float(err.mean())
            out["median_error_mm"] = float(np.median(err))
        return out

    # ---- files ----------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write ``<name>.run.npz`` and ``<name>.run.json`` atomically; returns the ``.npz``."""
        npz, summary = run_paths(path)
        npz.parent.mkdir(parents=True, exist_ok=True)
        stored = TrackingRun(_paths_relative_to(self.header, npz.parent), self.arrays)
        summary_text = dumps_strict(stored.summary(), indent=2) + "\n"  # NaN -> InputError
        payload = {"header": np.array(dumps_strict(stored.header))}
        payload.update({k: v for k, v in self.arrays.items() if k in ARRAYS + OPTIONAL})
        write_npz(npz, payload)
        write_text(summary, summary_text)
        return npz

    @classmethod
    def load(cls, path: str | Path) -> TrackingRun:
        """Read a run by either of its file names; a bad file raises :class:`RunFileError`."""
        npz, _ = run_paths(path)
        if (why := not_an_npz(npz, "run", RUN_FILE)) is not None:
            raise RunFileError(why, npz)
        try:
            with np.load(npz, allow_pickle=False) as data:
                if "header" not in data.files:
                    raise RunFileError("not a gpdmgraph run file (no header)", npz)
                header = loads_strict(str(data["header"]), error=RunFileError, path=npz)
                arrays = {k: data[k] for k in data.files if k != "header"}
        except RunFileError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise RunFileError(f"run file is truncated or corrupt ({exc})", npz) from None
        _validate(header, arrays, npz)
        return cls(_paths_resolved_from(header, npz.parent), arrays)


def _paths_relative_to(header: dict[str, Any], folder: Path) -> dict[str, Any]:
    """The header as stored in a run file in ``folder``: bundle and model relative to it."""
    out = dict(header)
    for key in PATH_KEYS:
        value = header.get(key)
        if isinstance(value, str) and value:
            absolute = os.path.abspath(value)
            try:
                value = os.path.relpath(absolute, os.path.abspath(folder))
            except ValueError:  # another drive (Windows): only an absolute path can name it
                value = absolute
            out[key] = Path(value).as_posix()
    out["paths"] = RELATIVE_TO_RUN
    return out


def _paths_resolved_from(header: dict[str, Any], folder: Path) -> dict[str, Any]:
    """The header of a run file read from ``folder``, with paths usable from here."""
    if header.get("paths") != RELATIVE_TO_RUN:
        return header  # an older file: paths as they were given when it was written
    out = {k: v for k, v in header.items() if k != "paths"}
    for key in PATH_KEYS:
        value = header.get(key)
        if isinstance(value, str) and value and not Path(value).is_absolute():
            out[key] = os.path.normpath(os.path.join(os.path.abspath(folder), value))
    return out


def _validate(header: Any, arrays: dict[str, np.ndarray], path: Path) -> None:
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise RunFileError("not a gpdmgraph run file (header format)", path)
    if header.get("version") != VERSION:
        raise RunFileError(f"run file version {header.get('version')!r} is not supported "
                           f"(this gpdmgraph reads version {VERSION})", path)
    missing = [k for k in HEADER_KEYS if k not in header] + [k for k in ARRAYS if k not in arrays]
    if missing:
        raise RunFileError(f"run file lacks {', '.join(missing)}", path)

    def count(key: str, high: int) -> int:
        return check_int(header[key], f"header field {key!r}", low=1, high=high,
                         error=RunFileError, path=path)

    t, p = count("frames", 10_000_000), count("particles", 10_000_000)
    k, d = count("spaces", 100_000), count("latent_dim", 1000)
    for key in ("method", "bundle", "model"):
        check_text(header[key], f"header field {key!r}", error=RunFileError, path=path)
    if header["seed"] is not None:
        check_int(header["seed"], "header field 'seed'", error=RunFileError, path=path)
    if not isinstance(header["settings"], dict):
        raise RunFileError("header field 'settings' must be an object", path)
    if "seconds" in header:
        check_number(header["seconds"], "header field 'seconds'", low=0.0, error=RunFileError,
                     path=path)
    for key in ARRAYS + OPTIONAL:
        if key in arrays and arrays[key].dtype.kind not in "iuf":
            raise RunFileError(f"array {key!r} must hold numbers, holds {arrays[key].dtype}",
                               path)
    shapes = {"estimate_markers": (t, 15, 3), "estimate_ground": (t, 2),
              "estimate_heading": (t,), "particles_space": (t, p), "particles_z": (t, p, d),
              "particles_weight": (t, p), "jumps": (t, k, k), "ess": (t,),
              "stage_seconds": (t, 5), "frame_numbers": (t,), "truth_markers": (t, 15, 3),
              "error_mm": (t,)}
    for key, shape in shapes.items():
        if key in arrays and arrays[key].shape != shape:
            raise RunFileError(f"array {key!r} has shape {arrays[key].shape}, expected {shape} "
                               f"for {t} frames x {p} particles", path)
    if arrays["estimate_pose"].ndim != 2 or len(arrays["estimate_pose"]) != t:
        raise RunFileError(f"array 'estimate_pose' has shape {arrays['estimate_pose'].shape}",
                           path)
    ranges = {"particles_space": (0, k - 1), "particles_weight": (0.0, None), "jumps": (0, None),
              "ess": (0.0, None), "stage_seconds": (0.0, None)}
    for key in ARRAYS + OPTIONAL:
        if key in arrays:
            low, high = ranges.get(key, (None, None))
            kind = "i" if key in ("particles_space", "jumps", "frame_numbers") else "f"
            check_array(arrays[key], key, kind=kind, low=low, high=high, error=RunFileError,
                        path=path)



