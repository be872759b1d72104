"""The latent-space particle filter of the paper's section 3.3, over any ``DynamicsModel``.

A particle is a latent space k, a latent point z in it, a global root (position on the ground
(x, z) mm, heading rad) and a speed scale of its decoded ground velocity. Each frame runs the
paper's five steps:

1. **likelihood**: weight the pose particles by the edge + silhouette likelihood of the frame
   (optionally through annealing layers, Deutscher and Reid); the frame's estimate is recorded
   here: the weighted mean of the particles' markers, and the best particle's pose and root;
2. **resampling**: systematic resampling of the weighted particles (or, with
   ``mixture_resampling``, within each latent space separately, the spaces' weights carried);
3. **inter_transition**: the model's jumps between spaces given the particles' poses;
4. **intra_transition**: each space's latent dynamics; the root moves by the pose's decoded
   velocity terms (forward, sideways mm/s, heading rate rad/s), the ground step times the
   particle's speed scale (a random walk in log space, optionally returning towards 1), plus
   Gaussian diffusion; while the likelihood says the body is lost, a share of the particles is
   first relocated (a pose and root searched for in the frame just seen, ``relocate_search``);
5. **mapping**: decode the latent particles to pose particles and their 15 markers.

The five steps can be run one at a time (``step_stage``, the app's step-through mode), a frame
at a time (``step``) or to the end (``run``, giving a :class:`~gpdmgraph.track.run.TrackingRun`).
Weights live in log space; every random draw comes from the generator the caller passes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from threadpoolctl import ThreadpoolController

from gpdmgraph.errors import BundleError
from gpdmgraph.graph.dynamics import DynamicsModel
from gpdmgraph.motion.features import ROOT_TERMS, FeatureSpec, RootStart
from gpdmgraph.track.resample import (
    effective_sample_size,
    log_sum_exp,
    mixture_resample,
    normalise_log_weights,
    space_counts,
    systematic_resample,
)
from gpdmgraph.track.run import TrackingRun
from gpdmgraph.track.settings import FilterSettings
from gpdmgraph.track.stages import STAGES
from gpdmgraph.vision.body import ANKLES, BodyModel
from gpdmgraph.vision.bundle import CaptureBundle, Truth
from gpdmgraph.vision.calibrate import calibrate_body
from gpdmgraph.vision.camera import Camera
from gpdmgraph.vision.likelihood import log_likelihood, warm_up
from gpdmgraph.vision.observe import Observation

RELOCATE_FAST, RELOCATE_SLOW = 0.5, 0.05
"""Update rates of the fast and slow running averages of the mean likelihood (about 2 and 20
frames) that set the adaptive relocation share."""


@dataclass(frozen=True)
class ParticleState:
    """A copy of every particle after a stage (what the step-through display draws).

    Attributes:
        space: (P,) int latent space of each particle.
        z: (P, d) latent points.
        ground: (P, 2) root position on the ground (x, z) mm.
        heading: (P,) heading rad.
        speed: (P,) speed scale of the decoded ground velocity.
        poses: (P, D) pose vectors (decoded from z at the last mapping).
        markers: (P, 15, 3) mm markers of the poses.
        weights: (P,) normalised weights (uniform after resampling, unless
            ``mixture_resampling`` carries each space's mixture weight).
    """

    space: np.ndarray
    z: np.ndarray
    ground: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    poses: np.ndarray
    markers: np.ndarray
    weights: np.ndarray


@dataclass(frozen=True)
class FrameRecord:
    """What one frame produced, as the run file stores it.

    The particles are the weighted set of the likelihood stage (before resampling).
    """

    frame: int
    space: np.ndarray
    z: np.ndarray
    weights: np.ndarray
    estimate_markers: np.ndarray
    estimate_pose: np.ndarray
    estimate_ground: np.ndarray
    estimate_heading: float
    ess: float
    jumps: np.ndarray
    stage_seconds: np.ndarray


@dataclass(frozen=True)
class StageResult:
    """The outcome of :meth:`ParticleFilter.step_stage`: which stage of which frame ran."""

    frame: int
    stage: str
    state: ParticleState
    seconds: float
    record: FrameRecord | None = None
    """The frame's record, set when this stage completed the frame (after ``mapping``)."""


class ParticleFilter:
    """The latent-space particle filter over one capture.

    ``observations`` is an opened :class:`CaptureBundle` (frames read one by one) or a sequence
    of :class:`Observation`. ``truth_markers`` (T, 15, 3), ``truth_poses`` (T, D) and
    ``truth_root`` are taken from the bundle's truth when it has one. ``body`` defaults to the
    cones scaled to the initial pose's skeleton and fitted to the first frame
    (:func:`~gpdmgraph.vision.calibrate.calibrate_body`).
    """

    def __init__(self, model: DynamicsModel, observations: CaptureBundle | Sequence[Observation],
                 camera: Camera, body: BodyModel | None = None,
                 settings: FilterSettings = FilterSettings(),
                 rng: np.random.Generator | None = None,
                 truth_markers: np.ndarray | None = None,
                 truth_poses: np.ndarray | None = None) -> None:
        if not isinstance(model, DynamicsModel):
            raise TypeError("model does not implement the DynamicsModel protocol")
        if settings.particles < 1 or settings.annealing_layers < 1:
            raise ValueError("particles and annealing_layers must be at least 1")
        if not (settings.likelihood_scale > 0.0 and settings.lost_likelihood_scale > 0.0):
            raise ValueError("likelihood_scale and lost_likelihood_scale must be above 0")
        if not (0.0 <= settings.relocate_share <= 1.0 and settings.relocate_ground_mm >= 0.0):
            raise ValueError("relocate_share must lie in [0, 1] and relocate_ground_mm be >= 0")
        if settings.relocate_search < 0:
            raise ValueError("relocate_search must be >= 0 (0: no search)")
        if not 0.0 <= settings.speed_reversion <= 1.0:
            raise ValueError("speed_reversion must lie in [0, 1]")
        if not (0.0 <= settings.mixture_floor <= 1.0 and settings.mixture_within >= 0.0
                and 0.0 <= settings.mixture_switch <= 1.0):
            raise ValueError("mixture_floor and mixture_switch must lie in [0, 1] and "
                             "mixture_within be >= 0")
        self.model = model
        self.spec = model.spec
        self.observations = observations
        self.camera = camera
        self.body = body
        self.settings = settings
        self.rng = rng if rng is not None else np.random.default_rng(0)
        truth = observations.truth if isinstance(observations, CaptureBundle) else None
        if truth is not None:
            truth_markers = truth.markers if truth_markers is None else truth_markers
            if truth_poses is None:
                truth_poses = true_poses(truth, model.spec)
        self.truth_markers = None if truth_markers is None else np.asarray(truth_markers, float)
        self.truth_poses = None if truth_poses is None else np.asarray(truth_poses, float)
        self.n_frames = len(observations)
        self.records: list[FrameRecord] = []
        self.cpu_seconds = np.zeros(len(STAGES))
        """CPU seconds of this thread spent in each stage, summed over the filter's frames (the
        wall seconds per frame are in the records): what a benchmark on a shared machine
        compares, as other processes' load inflates it much less than wall time."""
        self.frame = 0
        self.stage = 0
        self._state: dict[str, np.ndarray] | None = None
        self._pending: dict[str, Any] = {}
        self._ahead: tuple[int, Future] | None = None
        self._observer: ThreadPoolExecutor | None = None
        self._blas: ThreadpoolController | None = None
        self._closed = False
        self.relocated = np.zeros(0, dtype=np.int64)
        """Indices of the particles the last intra-transition relocated (the body looked
        lost): given a searched pose and root (``relocate_search``), or a new root alone."""
        self._frames_cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._observed: Observation | None = None
        self.height_offset = 0.0
        """mm added to every decoded pose's root height (``calibrate_height``, set by init)."""

    # ---- initialisation -------------------------------------------------------------------
    def init(self, pose: np.ndarray | None = None, root: RootStart | None = None) -> ParticleState:
        """Seed the particles from a first-frame pose (D,) by the model's Eqs. 11-14.

        Without ``pose`` the first frame's true pose vector is used; without ``root`` the
        ground position and heading come from fitting the pose's markers to the first frame's
        true markers (a rotation about the vertical and a shift on the ground).
        """
        s = self.settings
        self.settle()
        warm_up()   # the compiled likelihood loaded before any timed stage (markers below)
        if pose is None:
            pose = self._truth_pose()
        pose = np.asarray(pose, dtype=float).reshape(-1)
        if pose.shape != (self.spec.dim,):
            raise BundleError(f"initial pose has {pose.size} values, the model's poses "
                              f"{self.spec.dim}")
        if root is None:
            root = self._truth_root(pose)
        marks = self.spec.markers(pose[None], np.array([[root.x, root.z]]),
                                  np.array([root.heading]))[0]
        if self.body is None:
            self.body = calibrate_body(BodyModel.from_markers(marks), marks,
                                       self._observation_at(0), self.camera, s.likelihood)
        n = s.particles
        space, z = self.model.initial_particles(pose, n, self.rng)
        ground = np.array([root.x, root.z]) + self.rng.normal(0.0, s.init_ground_noise_mm, (n, 2))
        heading = root.heading + self.rng.normal(0.0, s.init_heading_noise_rad, n)
        self._state = {"space": np.asarray(space, dtype=np.int64),
                       "z": np.asarray(z, dtype=float), "ground": ground, "heading": heading,
                       "log_speed": self.rng.normal(0.0, s.init_speed_spread, n),
                       "weights": np.full(n, 1.0 / n)}
        self.height_offset = 0.0
        self._likelihood_trend: tuple[float, float] | None = None
        self._relocate_now = 0.0
        self._frame_ll = np.zeros(n)
        self._map()
        if s.calibrate_height:
            self.height_offset = self._height_offset(marks)
            self._map()
        self._frames_cache = None
        self.records = []
        self.cpu_seconds[:] = 0.0
        self.frame = 0
        self.stage = 0
        self._pending = {"seconds": np.zeros(len(STAGES))}
        return self.state

    def _height_offset(self, initial_markers: np.ndarray) -> float:
        """The initial pose's (markers (15, 3)) lowest ankle height minus the median of the
        model's initial particles'."""
        target = float(initial_markers[ANKLES, 1].min())
        decoded = self._state["markers"][:, ANKLES, 1].min(axis=1)
        return target - float(np.median(decoded))

    def _truth_pose(self) -> np.ndarray:
        if self.truth_poses is None:
            raise BundleError("the capture has no true pose vectors ('poses' in truth.npz); "
                              "give an initial pose")
        if self.truth_poses.shape[-1] != self.spec.dim:
            raise BundleError(f"the capture's true poses have {self.truth_poses.shape[-1]} "
                              f"values, the model's {self.spec.dim}; give an initial pose")
        return self.truth_poses[0]

    def _truth_root(self, pose: np.ndarray) -> RootStart:
        if self.truth_markers is None:
            raise BundleError("the capture has no truth; give the initial root (ground, heading)")
        return fit_root(self.spec.markers(pose[None], np.zeros((1, 2)), np.zeros(1))[0],
                        self.truth_markers[0])

    @property
    def state(self) -> ParticleState:
        """A copy of the particles as they are now."""
        if self._state is None:
            raise RuntimeError("call init() before stepping the filter")
        st = self._state
        return ParticleState(st["space"].copy(), st["z"].copy(), st["ground"].copy(),
                             st["heading"].copy(), np.exp(st["log_speed"]), st["poses"].copy(),
                             st["markers"].copy(), st["weights"].copy())

    @property
    def done(self) -> bool:
        """True when every frame has been tracked."""
        return self.frame >= self.n_frames

    # ---- resources ------------------------------------------------------------------------
    def close(self) -> None:
        """Wait for the frame being observed ahead and stop the filter's observer thread.

        The filter can still be read (records, state) but not stepped. Closing twice is fine;
        ``with ParticleFilter(...) as pf:`` closes on leaving the block.
        """
        self.settle()
        self._closed = True
        observer, self._observer = self._observer, None
        if observer is not None:
            observer.shutdown(wait=True)

    def __enter__(self) -> ParticleFilter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _blas_limits(self):
        """A context that runs BLAS on one thread, restoring the previous limits on exit.

        The products of a stage are small (1000 particles), and on a few cores threading them
        costs more time than it saves (the likelihood took 2.5 times longer on two threads).
        The controller (which finds the loaded BLAS libraries, about 2 ms) is the filter's own.
        """
        if self._blas is None:
            self._blas = ThreadpoolController()
        return self._blas.limit(limits=1, user_api="blas")

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the particle filter is closed")
        if self._state is None:
            self.init()
        if self.done:
            raise RuntimeError(f"all {self.n_frames} frames are tracked")

    # ---- stepping -------------------------------------------------------------------------
    def step_stage(self) -> StageResult:
        """Run the next of the five stages of the current frame; the result carries a copy
        of the particles after it (what the step-through display draws)."""
        self._check_open()
        frame, name = self.frame, STAGES[self.stage]
        with self._blas_limits():
            seconds, record = self._run_stage()
        return StageResult(frame, name, self.state, seconds, record)

    def step(self) -> FrameRecord:
        """Run the rest of the current frame (all five stages from the start of a frame)."""
        self._check_open()
        with self._blas_limits():
            while True:
                _, record = self._run_stage()
                if record is not None:
                    return record

    def _run_stage(self) -> tuple[float, FrameRecord | None]:
        """Run the next stage; its seconds, and the frame's record when it completed one."""
        start, start_cpu = time.perf_counter(), time.thread_time()
        getattr(self, "_" + STAGES[self.stage])()
        seconds = time.perf_counter() - start
        self.cpu_seconds[self.stage] += time.thread_time() - start_cpu
        self._pending["seconds"][self.stage] = seconds
        self.stage += 1
        return seconds, self._finish_frame() if self.stage == len(STAGES) else None

    def run(self, progress: Callable[[int], None] | None = None, **header: Any):
        """Track every remaining frame and return the :class:`TrackingRun`.

        ``header`` (method, seed, bundle, model_path, frame_numbers) goes into the run file.
        ``progress(n_done)`` is called after each frame.
        """
        if self._state is None:
            self.init()
        truth = self.observations.truth if isinstance(self.observations, CaptureBundle) else None
        if truth is not None:
            header.setdefault("frame_numbers", truth.frames)
        start = time.perf_counter()
        try:
            while not self.done:
                self.step()
                if progress is not None:
                    progress(self.frame)
        finally:
            self.settle()   # the caller may close the bundle next, also after an error
        return TrackingRun.from_records(self.records, self.settings, self.model,
                                        seconds=time.perf_counter() - start,
                                        truth_markers=self.truth_markers, **header)

    def _finish_frame(self) -> FrameRecord:
        p = self._pending
        record = FrameRecord(frame=self.frame, space=p["space"], z=p["z"], weights=p["weights"],
                             estimate_markers=p["markers"], estimate_pose=p["pose"],
                             estimate_ground=p["ground"], estimate_heading=p["heading"],
                             ess=p["ess"], jumps=p["jumps"], stage_seconds=p["seconds"].copy())
        self.records.append(record)
        self.frame += 1
        self.stage = 0
        self._pending = {"seconds": np.zeros(len(STAGES))}
        return record

    # ---- the five stages ------------------------------------------------------------------
    def _observation(self) -> Observation:
        """This frame's observation; a video's next frame is then decoded and observed on the
        filter's own worker thread (OpenCV releases the GIL) while this frame's five stages
        run. One thread is enough: a filter has at most one frame ahead."""
        if not isinstance(self.observations, CaptureBundle):
            return self._observation_at(self.frame)
        ahead = self._ahead
        if ahead is not None and ahead[0] == self.frame:
            self._ahead = None
            observation = ahead[1].result()
        else:
            self.settle()
            observation = self._observation_at(self.frame)
        if self.frame + 1 < self.n_frames:
            if self._observer is None:
                self._observer = ThreadPoolExecutor(max_workers=1,
                                                    thread_name_prefix="gpdmgraph-observe")
            self._ahead = (self.frame + 1, self._observer.submit(self._observation_at,
                                                                 self.frame + 1))
        return observation

    def settle(self) -> None:
        """Wait for the frame being observed ahead, if any: call before closing the bundle or
        reading it elsewhere (one video decoder is not safe to share between threads)."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None:
            ahead[1].exception()

    def _observation_at(self, frame: int) -> Observation:
        if isinstance(self.observations, CaptureBundle):
            return self.observations.observation(frame, self.settings.observe)
        return self.observations[frame]

    def _likelihood_temperature(self) -> float:
        """The log-likelihood's multiplier this frame: sharp while the body looks lost."""
        s = self.settings
        return s.lost_likelihood_scale if self._relocate_now > 0.0 else s.likelihood_scale

    def _log_likelihood(self, observation: Observation) -> np.ndarray:
        ll = log_likelihood(self._state["markers"], observation, self.camera, self.body,
                            self.settings.likelihood)
        return self._likelihood_temperature() * ll

    def _likelihood(self) -> None:
        s, st = self.settings, self._state
        observation = self._observation()
        for layer in range(s.annealing_layers - 1):
            beta = s.annealing_rate ** (s.annealing_layers - 1 - layer)
            layer_ll = beta * self._log_likelihood(observation)
            st["weights"] = normalise_log_weights(np.log(st["weights"]) + layer_ll)
            self._resample(layer_ll)
            self._jitter()
        log_prior = np.log(np.maximum(st["weights"], 1e-300))
        self._observed = observation
        self._frame_ll = self._log_likelihood(observation)
        log_w = log_prior + self._frame_ll
        # The weights sum to 1, so this is the log of the likelihood's mean under them (the
        # likelihood as weighed, so at this frame's temperature).
        self._relocate_now = self._relocation_share(log_sum_exp(log_w))
        weights = normalise_log_weights(log_w)
        st["weights"] = weights
        best = int(np.argmax(weights))
        p = self._pending
        p["space"] = st["space"].copy()
        p["z"] = st["z"].copy()
        p["weights"] = weights.copy()
        p["markers"] = np.einsum("p,pmc->mc", weights, st["markers"])
        p["pose"] = st["poses"][best].copy()
        p["ground"] = st["ground"][best].copy()
        p["heading"] = float(st["heading"][best])
        p["ess"] = effective_sample_size(weights)

    def _relocation_share(self, log_mean_likelihood: float) -> float:
        """The share of particles to relocate next, from this frame's log mean likelihood
        (see ``FilterSettings.relocate_adaptive``); the running averages are kept in logs."""
        s = self.settings
        if not s.relocate_adaptive or s.relocate_share == 0.0:
            return s.relocate_share
        if self._likelihood_trend is None:
            self._likelihood_trend = (log_mean_likelihood, log_mean_likelihood)
        fast, slow = self._likelihood_trend
        fast = float(np.logaddexp(np.log1p(-RELOCATE_FAST) + fast,
                                  np.log(RELOCATE_FAST) + log_mean_likelihood))
        slow = float(np.logaddexp(np.log1p(-RELOCATE_SLOW) + slow,
                                  np.log(RELOCATE_SLOW) + log_mean_likelihood))
        self._likelihood_trend = (fast, slow)
        return s.relocate_share * max(0.0, 1.0 - float(np.exp(fast - slow + s.relocate_margin)))

    def _jitter(self) -> None:
        """Perturb latent points and roots between annealing layers, then re-map."""
        s, st = self.settings, self._state
        st["z"] = st["z"] + self.rng.normal(0.0, s.annealing_latent_noise, st["z"].shape)
        st["ground"] = st["ground"] + self.rng.normal(0.0, s.annealing_ground_noise_mm,
                                                      st["ground"].shape)
        self._map()

    def _select(self, index: np.ndarray) -> None:
        st = self._state
        for key in ("space", "z", "ground", "heading", "log_speed", "poses", "markers"):
            st[key] = st[key][index]
        st["weights"] = np.full(len(index), 1.0 / len(index))

    def _resampling(self) -> None:
        self._resample(self._frame_ll)

    def _resample(self, log_likelihood: np.ndarray) -> None:
        """Resample the weighted particles: all together (systematic), or with
        ``mixture_resampling`` within each space, the spaces' counts from ``space_counts`` (the
        floor's plausibility judged on ``log_likelihood`` (P,)) and their weights carried."""
        s, st = self.settings, self._state
        space = st["space"]
        heads = np.bincount(space) if s.mixture_resampling else None
        if heads is None or np.count_nonzero(heads) <= 1:
            self._select(systematic_resample(st["weights"], self.rng))
            return
        eligible = None
        if s.mixture_within > 0.0:
            best = np.full(len(heads), -np.inf)
            np.maximum.at(best, space, log_likelihood)
            eligible = best >= np.max(log_likelihood) - s.mixture_within
        mass = np.bincount(space, st["weights"], minlength=len(heads))
        if s.mixture_switch > 0.0:
            occupied = heads > 0
            mass = ((1.0 - s.mixture_switch) * mass
                    + s.mixture_switch * occupied / np.count_nonzero(occupied))
        counts = space_counts(mass, heads, s.mixture_floor, eligible)
        index, weights = mixture_resample(st["weights"], space, counts, self.rng, mass)
        self._select(index)
        st["weights"] = weights

    def _inter_transition(self) -> None:
        st = self._state
        space, z, jumps = self.model.inter_transition(st["space"], st["z"], st["poses"], self.rng)
        st["space"] = np.asarray(space, dtype=np.int64)
        st["z"] = np.asarray(z, dtype=float)
        self._pending["jumps"] = np.asarray(jumps, dtype=np.int64)

    def _intra_transition(self) -> None:
        s, st = self.settings, self._state
        n = len(st["heading"])
        searched = self._relocate_now > 0.0 and s.relocate_search > 0
        self.relocated = np.zeros(0, dtype=np.int64)
        if searched:
            self.relocated = np.flatnonzero(self.rng.random(n) < self._relocate_now)
            self._search(self.relocated)
        st["z"] = np.asarray(self.model.intra_transition(st["space"], st["z"], self.rng), float)
        st["log_speed"] = ((1.0 - s.speed_reversion) * st["log_speed"]
                           + self.rng.normal(0.0, s.speed_noise, n))
        st["ground"], st["heading"] = move_roots(st["poses"], st["ground"], st["heading"],
                                                 self.spec.fps, np.exp(st["log_speed"]))
        st["ground"] = st["ground"] + self.rng.normal(0.0, s.ground_noise_mm, (n, 2))
        st["heading"] = st["heading"] + self.rng.normal(0.0, s.heading_noise_rad, n)
        if self._relocate_now > 0.0 and not searched:
            relocate = self.rng.random(n) < self._relocate_now
            self.relocated = np.flatnonzero(relocate)
            k = int(relocate.sum())
            st["heading"][relocate] += self.rng.uniform(-s.relocate_heading_rad,
                                                         s.relocate_heading_rad, k)
            st["ground"][relocate] += self.rng.normal(0.0, s.relocate_ground_mm, (k, 2))

    def _search(self, chosen: np.ndarray) -> None:
        """Give the particles ``chosen`` poses and roots searched for in the frame just
        observed (``FilterSettings.relocate_search``): random training frames at roots around
        the estimate's, scored by the likelihood, each chosen particle drawn from them."""
        if len(chosen) == 0:
            return
        s, st, p = self.settings, self._state, self._pending
        space, z, poses = self._training_frames()
        m = int(s.relocate_search)
        frame = self.rng.integers(len(space), size=m)
        heading = p["heading"] + self.rng.uniform(-s.relocate_heading_rad,
                                                  s.relocate_heading_rad, m)
        ground = p["ground"] + self.rng.normal(0.0, s.relocate_ground_mm, (m, 2))
        markers = self.spec.markers(poses[frame], ground, heading)
        ll = self._likelihood_temperature() * log_likelihood(
            markers, self._observed, self.camera, self.body, s.likelihood)
        pick = self.rng.choice(m, size=len(chosen), p=normalise_log_weights(ll))
        st["space"][chosen] = space[frame[pick]]
        st["z"][chosen] = z[frame[pick]]
        st["poses"][chosen] = poses[frame[pick]]
        st["heading"][chosen] = heading[pick]
        st["ground"][chosen] = ground[pick]

    def _training_frames(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The model's training frames: spaces (N,), latent points (N, d) and decoded poses
        (N, D) with the filter's height offset (cached: they do not change)."""
        if self._frames_cache is None:
            space, z = self.model.training_points()
            poses = np.asarray(self.model.decode(space, z), dtype=float)
            poses[:, self.spec.dim - len(ROOT_TERMS)] += self.height_offset
            self._frames_cache = (np.asarray(space, dtype=np.int64), np.asarray(z, float), poses)
        return self._frames_cache

    def _mapping(self) -> None:
        self._map()

    def _map(self) -> None:
        st = self._state
        st["poses"] = np.asarray(self.model.decode(st["space"], st["z"]), dtype=float)
        st["poses"][:, self.spec.dim - len(ROOT_TERMS)] += self.height_offset
        st["markers"] = self.spec.markers(st["poses"], st["ground"], st["heading"])


def move_roots(poses: np.ndarray, ground: np.ndarray, heading: np.ndarray, fps: float,
               speed: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """One frame of root motion by the pose vectors' velocity terms (as ``integrate_root``),
    the ground step times ``speed`` (P,) or a scalar."""
    forward, sideways, rate = poses[:, -3], poses[:, -2], poses[:, -1]
    c, s = np.cos(heading), np.sin(heading)
    step = np.stack([c * sideways + s * forward, -s * sideways + c * forward], axis=1)
    step *= (np.asarray(speed, dtype=float) / fps).reshape(-1, 1)
    return ground + step, heading + rate / fps


def fit_root(model_markers: np.ndarray, true_markers: np.ndarray) -> RootStart:
    """The root (ground x, z and heading) that best puts markers (15, 3) of a pose decoded at
    the origin with heading 0 onto true markers (15, 3): least squares on the ground plane."""
    a = np.asarray(model_markers, dtype=float)[:, [0, 2]]
    b = np.asarray(true_markers, dtype=float)[:, [0, 2]]
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    a0, b0 = a - ca, b - cb
    # Ry(h) maps (x, z) to (c x + s z, -s x + c z); maximise sum b . Ry(h) a.
    cos_term = np.sum(a0 * b0)
    sin_term = np.sum(a0[:, 1] * b0[:, 0] - a0[:, 0] * b0[:, 1])
    h = float(np.arctan2(sin_term, cos_term))
    c, s = np.cos(h), np.sin(h)
    rotated = np.array([c * ca[0] + s * ca[1], -s * ca[0] + c * ca[1]])
    shift = cb - rotated
    return RootStart(x=float(shift[0]), z=float(shift[1]), heading=h)


def true_poses(truth: Truth, spec: FeatureSpec) -> np.ndarray | None:
    """The capture's true pose vectors in ``spec``'s layout, or None when truth has none.

    ``gpdmgraph render`` stores the poses with the feature spec of the rendered motion itself;
    when that keeps other components than the model's, the poses are decoded and re-encoded.
    """
    poses = truth.extra.get("poses")
    if poses is None:
        return None
    if "features_keep" not in truth.extra:
        return poses if poses.shape[-1] == spec.dim else None
    own = FeatureSpec.from_arrays(truth.extra)
    if own.skeleton.names != spec.skeleton.names:
        return None
    if np.array_equal(own.keep, spec.keep):
        return poses
    motion = own.decode(poses, RootStart(0.0, 0.0, 0.0))
    return spec.encode(replace(motion, fps=spec.fps))
