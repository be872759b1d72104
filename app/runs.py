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

from app.index import DataIndex
from gpdmgraph.errors import BundleError, InputError
from gpdmgraph.track.filter import STAGES
from gpdmgraph.track.run import TrackingRun, run_paths
from gpdmgraph.validate import check_text

RUN_SUFFIX = ".run.npz"
PAIRED_KEYS = ("method", "frames", "particles", "seed", "seconds", "fps", "mean_ess")
"""What a run's ``.run.json`` says that its ``.run.npz`` determines: they must agree."""
MODEL_SUFFIX = ".gpdmgraph.npz"
MOCAP_SUFFIXES = (".amc", ".bvh")


class PathOutsideError(InputError):
    """A path from a request that resolves outside the data folder."""


def inside(root: Path, relative: str | Path) -> Path:
    """``root / relative`` resolved, refusing absolute paths, ``..`` escapes and symlinks out;
    a NUL, a lone surrogate or an over-long name is an InputError (a 4xx), not a crash."""
    root = Path(root).resolve()
    check_text(str(relative), f"path {str(relative)[:60]!r}", max_len=1024)
    candidate = Path(relative)
    try:
        resolved = candidate.resolve() if candidate.is_absolute() else (root / candidate).resolve()
    except (OSError, ValueError) as exc:
        raise InputError(f"path {str(relative)[:60]!r} cannot be used ({exc})") from None
    if any(len(part.encode()) > 255 for part in resolved.parts):
        raise InputError(f"path {str(relative)[:60]!r} has a name longer than 255 bytes")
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
    _pair: tuple[object, str | None] = field(init=False, default=("unread", None), repr=False)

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
            "warning": self.pair_warning(),
        }

    def pair_warning(self) -> str | None:
        """Why this run's ``.run.json`` does not go with its ``.run.npz`` (each is written
        atomically, but not both in one step: a crash between the two, or a copy of one file,
        leaves it missing or another run's), or None when it does. The run itself (its
        ``.run.npz``) is whole either way. Read again whenever the ``.run.json`` changed."""
        summary = run_paths(self.path)[1]
        try:
            stamp = (summary.stat().st_mtime_ns, summary.stat().st_size)
        except OSError:
            stamp = None
        if self._pair[0] != stamp:
            self._pair = (stamp, _pair_problem(summary, self))
        return self._pair[1]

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


def load_run(path: Path, run_id: str, data_dir: Path,
             roots: list[Path] | None = None) -> RunData:
    """Read and check a run file (:meth:`TrackingRun.load`, the one reader of the contract);
    RunFileError names what is wrong. The bundle and model it names are used only when they
    resolve (symlinks followed) inside the data folder or one of ``roots`` (the folders of runs
    given on the command line): a header cannot make the app serve files from elsewhere."""
    run = TrackingRun.load(path)
    allowed = [Path(data_dir).resolve(), *(Path(r).resolve() for r in roots or [])]
    return RunData(run_id, path, run.header, run.arrays,
                   _confined(_referenced(run.header.get("bundle"), path, data_dir), allowed),
                   _confined(_referenced(run.header.get("model"), path, data_dir), allowed))


def _confined(path: Path | None, roots: list[Path]) -> Path | None:
    """``path`` if it resolves inside one of ``roots``, else None (treated as not on disk)."""
    if path is None:
        return None
    resolved = path.resolve()
    return resolved if any(resolved == r or r in resolved.parents for r in roots) else None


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
        self.roots = sorted({p.parent for p in self.extra_runs})
        """Folders besides the data folder whose files may be served: those of the runs given
        on the command line (their bundles usually sit beside them)."""
        self.index = DataIndex(self.data_dir)
        self._run_ids: tuple[int, dict[str, Path]] = (-1, {})
        """(index generation, run id -> file) of the last listing: rebuilt when files change."""
        self._runs: dict[str, RunData] = {}
        self._videos: dict[Path, VideoFrames] = {}
        self._lock = threading.RLock()

    def run_files(self, refresh: bool = True, force: bool = True) -> dict[str, Path]:
        """Every run file by id (under the data folder, then those given by path). The index is
        brought up to date first (``force``); a lookup (``force=False``) refreshes it at most
        every half second, so frame requests cost no file-system walk."""
        if refresh:
            self.index.refresh(force=force)
        if self._run_ids[0] == self.index.generation:
            return self._run_ids[1]
        files = self.index.files(RUN_SUFFIX) + self.extra_runs
        out: dict[str, Path] = {}
        for path in files:
            if path.name.startswith("."):
                continue
            out.setdefault(self.id_of(path), path)
        self._run_ids = (self.index.generation, out)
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
            files = self.run_files(force=False)
            if run_id not in files and self.index.refresh(force=True):  # new since the last look
                files = self.run_files(refresh=False)
            if run_id not in files:
                raise KeyError(f"unknown run {run_id!r}")
            path = files[run_id]
            cached = self._runs.get(run_id)
            if cached is None or cached.path != path or _mtime(path) != cached.mtime:
                cached = load_run(path, run_id, self.data_dir, self.roots)
                cached.mtime = _mtime(path)
                self._runs[run_id] = cached
            return cached

    def runs(self) -> list[dict]:
        """Summaries of every readable run, and the error of every unreadable one."""
        out = []
        for run_id in self.run_ids():
            try:
                out.append(self.run(run_id).summary())
            except (InputError, OSError, ValueError) as exc:  # one bad file breaks no one
                out.append({"id": run_id, "error": str(exc)})
        return out

    def models(self) -> list[dict]:
        """Model files of the data folder; an unreadable one is an entry with its error."""
        self.index.refresh(force=True)
        out = []
        for path in self.index.files(MODEL_SUFFIX):
            entry: dict = {"id": path.relative_to(self.data_dir).as_posix()}
            try:
                entry["bytes"] = path.stat().st_size
                entry.update(model_header(path))
            except (InputError, OSError) as exc:
                entry["error"] = str(exc)
            out.append(entry)
        return out

    def mocap(self) -> list[dict]:
        """Bundled motions (``{"id": name, "bundled": true}``; a short name of another one,
        such as ``walk``, says which with ``"alias_of": "07_01"``, so nobody trains on one take
        twice by two names), then mocap files in the folder."""
        from gpdmgraph import datasets

        self.index.refresh(force=True)
        files = sorted(p for suffix in MOCAP_SUFFIXES for p in self.index.files(suffix))
        return ([{"id": name, "bundled": True,
                  **({"alias_of": datasets.ALIASES[name]} if name in datasets.ALIASES else {})}
                 for name in datasets.names()]
                + [{"id": p.relative_to(self.data_dir).as_posix(), "bundled": False}
                   for p in files if not p.name.startswith(".")])

    def bundles(self) -> list[dict]:
        """Capture bundles (folders with camera.json and video.mp4); one whose camera.json or
        meta.json cannot be read is an entry with its error."""
        from gpdmgraph.vision.bundle import _load_meta
        from gpdmgraph.vision.camera import Camera

        self.index.refresh(force=True)
        out = []
        for camera in self.index.files(name="camera.json"):
            folder = camera.parent
            if not self.index.has(folder / "video.mp4"):
                continue
            entry: dict = {"id": folder.relative_to(self.data_dir).as_posix(),
                           "has_truth": (folder / "truth.npz").is_file()}
            try:
                Camera.load(camera)
                meta = _load_meta(folder / "meta.json") if (folder / "meta.json").is_file() \
                    else {}
                entry.update(frames=meta.get("n_frames"), source=meta.get("source"))
            except InputError as exc:
                entry["error"] = str(exc)
            out.append(entry)
        return out

    def bundle_dir(self, bundle_id: str) -> Path:
        """A bundle folder by id (its path relative to the data folder)."""
        folder = inside(self.data_dir, bundle_id)
        if not (folder / "camera.json").is_file() or not (folder / "video.mp4").is_file():
            raise KeyError(f"unknown capture bundle {bundle_id!r}")
        return folder

    def video(self, bundle_dir: Path) -> VideoFrames:
        """The video frames of a bundle whose files all resolve inside the allowed folders
        (a symlinked video.mp4 pointing elsewhere is refused: PathOutsideError, a 403)."""
        roots = [self.data_dir, *self.roots]
        for name in ("video.mp4", "background.png", "camera.json", "truth.npz", "meta.json"):
            path = bundle_dir / name
            if path.exists() and _confined(path, roots) is None:
                raise PathOutsideError(f"{name} of bundle {bundle_dir.name!r} is a link to a "
                                       "file outside the data folder")
        with self._lock:
            if bundle_dir not in self._videos:
                self._videos[bundle_dir] = VideoFrames(bundle_dir)
            return self._videos[bundle_dir]


def model_header(path: Path) -> dict:
    """Method, spaces and version of a model file, read from its header alone (the arrays are
    not loaded); a file that is not a readable model raises ModelFileError."""
    import zipfile

    from gpdmgraph.errors import ModelFileError
    from gpdmgraph.gp.io import not_a_model_file
    from gpdmgraph.graph.io import read_header

    if (why := not_a_model_file(path)) is not None:
        raise ModelFileError(why, path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if "header" not in data.files:  # a zip (not_a_model_file): an NpzFile
                raise ModelFileError("not a gpdmgraph model file (no 'header' field)", path)
            header = read_header({"header": data["header"]})
    except ModelFileError as exc:
        raise (exc if exc.path else ModelFileError(str(exc), path)) from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise ModelFileError(f"cannot read model file: truncated or corrupt ({exc})",
                             path) from None
    return {"method": header.get("method"), "spaces": header.get("n_spaces"),
            "version": header.get("version")}


def _pair_problem(summary: Path, run: RunData) -> str | None:
    """What is wrong with ``summary`` (the run's ``.run.json``) as the pair of its run."""
    npz = run.path.name
    if not summary.is_file():
        return (f"{summary.name} is missing (the run was cut short while it was saved, or only "
                f"{npz} was copied); {npz} itself is whole: its numbers here are right")
    try:
        saved = json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return f"{summary.name} cannot be read ({type(exc).__name__}); {npz} itself is whole"
    expected = TrackingRun(run.header, run.arrays).summary()
    differ = [k for k in PAIRED_KEYS if not isinstance(saved, dict) or saved.get(k) != expected[k]]
    if differ:
        return (f"{summary.name} is not the summary of {npz} ({', '.join(differ)} differ): it "
                f"was left by an earlier run of that name (a save cut short); the numbers here "
                f"are {npz}'s")
    return None


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return -1.0
