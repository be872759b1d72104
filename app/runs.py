"""The runs, models and capture bundles under the data folder, and per-frame views of a run.

A run is a ``<name>.run.npz`` file (ARCHITECTURE section 3), read and checked by
:class:`gpdmgraph.track.run.TrackingRun`. This module keeps loaded
runs in memory (they are small: T x P numbers), and answers the questions the API and the scene
ask: a run's summary, one frame's numbers, its capture bundle's video frames by index.

Every path that comes from a request goes through :func:`inside`, which refuses anything that
does not resolve inside the data folder.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from gpdmgraph.errors import BundleError, InputError
from gpdmgraph.track.filter import STAGES
from gpdmgraph.track.run import TrackingRun

RUN_SUFFIX = ".run.npz"
MODEL_SUFFIX = ".gpdmgraph.npz"
MOCAP_SUFFIXES = (".amc", ".bvh")


class PathOutsideError(InputError):
    """A path from a request that resolves outside the data folder."""


def inside(root: Path, relative: str | Path) -> Path:
    """``root / relative`` resolved, refusing absolute paths, ``..`` escapes and symlinks out."""
    root = Path(root).resolve()
    candidate = Path(relative)
    if candidate.is_absolute():
        resolved = candidate.resolve()
    else:
        resolved = (root / candidate).resolve()
    if resolved != root and root not in resolved.parents:
        raise PathOutsideError(f"path {str(relative)!r} is outside the data folder")
    return resolved


@dataclass
class RunData:
    """One loaded run: its header, arrays and where its files are."""

    id: str
    path: Path
    header: dict
    arrays: dict[str, np.ndarray]
    bundle_path: Path | None
    model_path: Path | None
    mtime: float = -1.0
    error_mm: np.ndarray | None = field(init=False)

    def __post_init__(self) -> None:
        self.error_mm = self.arrays.get("error_mm")

    @property
    def n_frames(self) -> int:
        return int(self.arrays["estimate_markers"].shape[0])

    @property
    def n_particles(self) -> int:
        return int(self.arrays["particles_space"].shape[1])

    @property
    def n_spaces(self) -> int:
        return int(self.arrays["jumps"].shape[1])

    @property
    def truth(self) -> np.ndarray | None:
        return self.arrays.get("truth_markers")

    def summary(self) -> dict:
        """What the run list and the run page show."""
        err = self.error_mm
        return {
            "id": self.id,
            "file": self.path.name,
            "method": self.header.get("method"),
            "seed": self.header.get("seed"),
            "settings": self.header.get("settings", {}),
            "frames": self.n_frames,
            "particles": self.n_particles,
            "spaces": self.n_spaces,
            "latent_dim": int(self.arrays["particles_z"].shape[2]),
            "bundle": None if self.bundle_path is None else str(self.bundle_path),
            "model": None if self.model_path is None else str(self.model_path),
            "has_truth": self.truth is not None,
            "mean_error_mm": None if err is None else float(np.mean(err)),
            "median_error_mm": None if err is None else float(np.median(err)),
            "mean_ess": float(np.mean(self.arrays["ess"])),
            "seconds": float(np.sum(self.arrays["stage_seconds"])),
            "stages": list(STAGES),
        }

    def check_frame(self, t: int) -> None:
        if not 0 <= t < self.n_frames:
            raise IndexError(f"frame {t} is outside 0..{self.n_frames - 1} of run {self.id!r}")

    def particles_per_space(self, t: int) -> np.ndarray:
        """(K,) particle counts per latent space at frame t."""
        return np.bincount(self.arrays["particles_space"][t].astype(np.intp),
                           minlength=self.n_spaces)

    def frame(self, t: int, particles: bool = False) -> dict:
        """Frame t (0-based): estimate, truth, error, particles per space, jumps, ESS, timings."""
        self.check_frame(t)
        a = self.arrays
        weight = a["particles_weight"][t]
        space = a["particles_space"][t].astype(np.intp)
        weight_per_space = np.bincount(space, weights=weight, minlength=self.n_spaces)
        jumps = a["jumps"][t]
        src, dst = np.nonzero(jumps)
        out = {
            "run": self.id,
            "frame": t,
            "frame_number": int(a["frame_numbers"][t]),
            "estimate": {
                "markers": a["estimate_markers"][t].tolist(),
                "pose": a["estimate_pose"][t].tolist(),
                "ground": a["estimate_ground"][t].tolist(),
                "heading": float(a["estimate_heading"][t]),
            },
            "truth": None if self.truth is None else {"markers": self.truth[t].tolist()},
            "error_mm": None if self.error_mm is None else float(self.error_mm[t]),
            "ess": float(a["ess"][t]),
            "particles_per_space": self.particles_per_space(t).tolist(),
            "weight_per_space": weight_per_space.tolist(),
            "jumps": [{"from": int(i), "to": int(j), "count": int(jumps[i, j])}
                      for i, j in zip(src, dst, strict=True)],
            "stage_seconds": dict(zip(STAGES, a["stage_seconds"][t].tolist(), strict=True)),
        }
        if particles:
            out["particles"] = {"space": space.tolist(), "z": a["particles_z"][t].tolist(),
                                "weight": weight.tolist()}
        return out


def load_run(path: Path, run_id: str, data_dir: Path) -> RunData:
    """Read and check a run file (:meth:`TrackingRun.load`, the one reader of the contract);
    RunFileError names what is wrong."""
    run = TrackingRun.load(path)
    return RunData(run_id, path, run.header, run.arrays,
                   _referenced(run.header.get("bundle"), path, data_dir),
                   _referenced(run.header.get("model"), path, data_dir))


def _referenced(value: object, run_path: Path, data_dir: Path) -> Path | None:
    """A bundle/model path named in a run header, or None when absent or not found.

    Tried in order: the path itself (absolute, or as read by :meth:`TrackingRun.load`, which
    resolves the current format's paths against the run file); relative to the run file's
    folder; relative to the data folder; then ever shorter tails of it in those two folders.
    The tails find the files of older runs, whose paths were relative to the folder the
    command ran in (``gpdmgraph-data/demo/walking-test``), and of data folders that moved.
    """
    if not isinstance(value, str) or not value:
        return None
    candidate = Path(value)
    if candidate.is_absolute() and candidate.exists():
        return candidate.resolve()
    parts = candidate.parts[1:] if candidate.is_absolute() else candidate.parts
    for start in range(len(parts)):
        tail = Path(*parts[start:])
        for base in (run_path.parent, data_dir):
            if (base / tail).exists():
                return (base / tail).resolve()
    return None


class VideoFrames:
    """A bundle's video frames by index (never by time), decoded once and kept as JPEG."""

    def __init__(self, bundle_dir: Path, quality: int = 90):
        from gpdmgraph.vision.bundle import CaptureBundle

        self.bundle = CaptureBundle.open(bundle_dir)
        self.quality = quality
        self._jpeg: list[bytes] = []
        self._images: dict[int, np.ndarray] = {}
        self._lock = threading.Lock()

    @property
    def n_frames(self) -> int:
        return self.bundle.n_frames

    def _decode_all(self) -> None:
        params = [cv2.IMWRITE_JPEG_QUALITY, self.quality]
        for t in range(self.bundle.n_frames):
            ok, data = cv2.imencode(".jpg", self.bundle.frame(t), params)
            if not ok:
                raise BundleError(f"cannot encode frame {t}", self.bundle.path)
            self._jpeg.append(data.tobytes())
        self.bundle.close()

    def jpeg(self, t: int) -> bytes:
        """Frame t (0-based) as JPEG bytes."""
        with self._lock:
            if not self._jpeg:
                self._decode_all()
            if not 0 <= t < len(self._jpeg):
                raise IndexError(f"frame {t} is outside 0..{len(self._jpeg) - 1}")
            return self._jpeg[t]

    def image(self, t: int) -> np.ndarray:
        """Frame t as an RGB uint8 array (the last few are kept decoded)."""
        data = self.jpeg(t)
        with self._lock:
            if t not in self._images:
                if len(self._images) > 8:
                    self._images.pop(next(iter(self._images)))
                bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
                self._images[t] = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            return self._images[t]


class Registry:
    """Runs, models and bundles found under the data folder (plus runs given by path)."""

    def __init__(self, data_dir: Path, extra_runs: list[Path] | None = None):
        self.data_dir = Path(data_dir).resolve()
        self.extra_runs = [Path(p).resolve() for p in extra_runs or []]
        self._runs: dict[str, RunData] = {}
        self._videos: dict[Path, VideoFrames] = {}
        self._lock = threading.RLock()

    def run_files(self) -> dict[str, Path]:
        """Every run file by id (under the data folder, then those given by path)."""
        files = sorted(self.data_dir.rglob("*" + RUN_SUFFIX)) + self.extra_runs
        out: dict[str, Path] = {}
        for path in files:
            if path.name.startswith("."):
                continue
            out.setdefault(self.id_of(path), path)
        return out

    def id_of(self, path: Path) -> str:
        """The id of the run file at ``path``: its path in the data folder without the suffix,
        ``/`` written ``--`` (``runs/walk.run.npz`` is ``runs--walk``); its name when outside."""
        path = Path(path)
        try:
            rel = path.relative_to(self.data_dir).as_posix()
        except ValueError:
            rel = path.name
        return rel[: -len(RUN_SUFFIX)].replace("/", "--")

    def run_ids(self) -> list[str]:
        return list(self.run_files())

    def run(self, run_id: str) -> RunData:
        """A run by id (KeyError when unknown); loaded once, reloaded when the file changes."""
        with self._lock:
            files = self.run_files()
            if run_id not in files:
                raise KeyError(f"unknown run {run_id!r}")
            path = files[run_id]
            cached = self._runs.get(run_id)
            if cached is None or cached.path != path or _mtime(path) != cached.mtime:
                cached = load_run(path, run_id, self.data_dir)
                cached.mtime = _mtime(path)
                self._runs[run_id] = cached
            return cached

    def runs(self) -> list[dict]:
        """Summaries of every readable run, and the error of every unreadable one."""
        out = []
        for run_id in self.run_ids():
            try:
                out.append(self.run(run_id).summary())
            except InputError as exc:
                out.append({"id": run_id, "error": str(exc)})
        return out

    def models(self) -> list[dict]:
        return [{"id": p.relative_to(self.data_dir).as_posix(), "bytes": p.stat().st_size}
                for p in sorted(self.data_dir.rglob("*" + MODEL_SUFFIX))]

    def mocap(self) -> list[dict]:
        """Bundled motions (``{"id": name, "bundled": true}``), then mocap files in the folder."""
        from gpdmgraph import datasets

        files = sorted(p for suffix in MOCAP_SUFFIXES for p in self.data_dir.rglob("*" + suffix))
        return ([{"id": name, "bundled": True} for name in datasets.names()]
                + [{"id": p.relative_to(self.data_dir).as_posix(), "bundled": False}
                   for p in files if not p.name.startswith(".")])

    def bundles(self) -> list[dict]:
        out = []
        for camera in sorted(self.data_dir.rglob("camera.json")):
            folder = camera.parent
            if not (folder / "video.mp4").is_file():
                continue
            meta = {}
            if (folder / "meta.json").is_file():
                try:
                    meta = json.loads((folder / "meta.json").read_text())
                except (OSError, json.JSONDecodeError):
                    meta = {}
            out.append({"id": folder.relative_to(self.data_dir).as_posix(),
                        "has_truth": (folder / "truth.npz").is_file(),
                        "frames": meta.get("n_frames"), "source": meta.get("source")})
        return out

    def bundle_dir(self, bundle_id: str) -> Path:
        """A bundle folder by id (its path relative to the data folder)."""
        folder = inside(self.data_dir, bundle_id)
        if not (folder / "camera.json").is_file() or not (folder / "video.mp4").is_file():
            raise KeyError(f"unknown capture bundle {bundle_id!r}")
        return folder

    def video(self, bundle_dir: Path) -> VideoFrames:
        with self._lock:
            if bundle_dir not in self._videos:
                self._videos[bundle_dir] = VideoFrames(bundle_dir)
            return self._videos[bundle_dir]


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return -1.0
