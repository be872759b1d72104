"""GPDM estimator: MAP learning (Wang, Fleet and Hertzmann 2008), mean prediction, pose mapping.

Poses are standardised per dimension inside (pose vectors mix mm, mm/s and radians); every
prediction comes back in the original units. After ``fit`` (or ``from_arrays``) the Cholesky
factors, K^-1 and the alpha vectors of both GPs are cached, so ``predict_next`` and
``predict_pose`` cost two matrix products for any number of latent points.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from scipy.linalg import cho_solve, cholesky
from threadpoolctl import threadpool_limits

from gpdmgraph.atomic import write_npz
from gpdmgraph.errors import FitError, ModelFileError
from gpdmgraph.gp import io, kernels, lbfgsb, linalg, objective
from gpdmgraph.validate import check_array, check_int

FORMAT = "gpdmgraph.gpdm"
FORMAT_VERSION = 1

LOG_BETA_INIT = np.array([0.0, np.log(100.0)])
LOG_BETA_BOUNDS = ((-8.0, 8.0), (-4.0, 12.0))
LOG_ALPHA_INIT = np.array([0.0, 0.0, np.log(0.1), np.log(100.0)])
LOG_ALPHA_BOUNDS = ((-8.0, 6.0), (-8.0, 8.0), (-12.0, 6.0), (-4.0, 14.0))
"""Initial values and L-BFGS-B bounds of the log-hyperparameters (see gp.kernels for order)."""

START_JITTER = 0.01
"""Default std of a cold start's seeded jitter, in units of the whitened PCA scores (the size
of a warm start's jitter): enough that the seed varies the fit (fits differing by rounding
alone already end in different optima), small against the PCA layout."""

STALL_WINDOW = 10
"""A round stops when the objective fell by less than ``tol * |f|`` over this many iterations."""

ProgressCallback = Callable[[int, int], None]
"""``callback(iterations_done, iteration_budget)``, called after every L-BFGS iteration."""


class _Breakdown(Exception):
    """The objective could not be evaluated (Cholesky failure, non-finite value)."""


def _as_sequences(sequences: Sequence[np.ndarray] | np.ndarray, latent_dim: int) -> list:
    """Validated float64 copies of the training sequences, each (N_i, D) with N_i >= 2."""
    if isinstance(sequences, np.ndarray):
        sequences = [sequences]
    if len(sequences) == 0:
        raise FitError("no training sequences")
    out = []
    for i, seq in enumerate(sequences):
        arr = np.array(seq, dtype=np.float64)
        if arr.ndim != 2:
            raise FitError(f"sequence {i}: expected (frames, D) poses, got shape {arr.shape}")
        if arr.shape[0] < 2:
            raise FitError(f"sequence {i}: {arr.shape[0]} frame(s); dynamics need at least 2")
        if not np.all(np.isfinite(arr)):
            bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise FitError(f"sequence {i}: non-finite pose value (NaN or inf) at frame {bad}")
        if out and arr.shape[1] != out[0].shape[1]:
            raise FitError(f"sequence {i}: D = {arr.shape[1]}, sequence 0 has {out[0].shape[1]}")
        out.append(arr)
    n = sum(len(s) for s in out)
    if n <= latent_dim:
        raise FitError(f"{n} frames cannot give a {latent_dim}-dimensional latent space "
                       f"(need more than {latent_dim})")
    return out


class GPDM:
    """Gaussian process dynamical model learned by MAP (scikit-learn style estimator).

    Settings (nothing is computed in the constructor):

    * ``latent_dim``: d, dimension of the latent space;
    * ``balanced``: balanced GPDM, the dynamics term weighted by lambda = D / d;
    * ``max_iter``: L-BFGS iterations per round (W is re-solved in closed form between rounds);
    * ``n_rounds``: rounds of (L-BFGS over latent points and log-hyperparameters, then W);
    * ``tol``: a round stops once the objective fell by less than ``tol * |objective|`` over
      the last ``STALL_WINDOW`` iterations (MAP GPDM objectives creep for long; this stops the
      creep, and a warm start, already near its optimum, stops early);
    * ``seed``: seed of the generator that jitters the starting latent points (a cold start's
      PCA scores by ``start_jitter``, a warm start's new points), so that two seeds give two
      fits of the same data;
    * ``start_jitter``: std of the seeded noise added to a cold start's whitened PCA scores
      (each of unit variance); 0 starts every fit of the same data at the same point;
    * ``n_threads``: 1, or 2 to evaluate the mapping and dynamics terms of the objective
      concurrently (each BLAS call stays single-threaded; the fit is the same to the bit). It
      only pays when a second core is free: leave it at 1 where fits already run one per core;
    * ``callback``: ``callback(iterations_done, iteration_budget)`` for progress bars.

    Learned: ``Z_`` (N,d) latent points of all sequences stacked, ``Y_`` (N,D) training poses,
    ``sequence_lengths_``, ``log_alpha_`` (4,) dynamics and ``log_beta_`` (2,) mapping
    log-hyperparameters, ``W_`` (D,) weights (of the standardised poses), ``mean_``/``scale_``
    (D,) the standardisation, ``objective_`` (negative log posterior), ``n_iter_``,
    ``round_stops_`` (why each round ended: "stall", "budget", "converged" by L-BFGS's own
    tolerances, "breakdown"), ``fit_seconds_``.
    """

    def __init__(
        self,
        latent_dim: int = 3,
        balanced: bool = False,
        max_iter: int = 100,
        n_rounds: int = 3,
        tol: float = 1e-4,
        seed: int = 0,
        start_jitter: float = START_JITTER,
        n_threads: int = 1,
        callback: ProgressCallback | None = None,
    ):
        self.latent_dim = latent_dim
        self.balanced = balanced
        self.max_iter = max_iter
        self.n_rounds = n_rounds
        self.tol = tol
        self.seed = seed
        self.start_jitter = start_jitter
        self.n_threads = n_threads
        self.callback = callback

    # ----------------------------------------------------------------------------- learning

    def fit(
        self, sequences: Sequence[np.ndarray] | np.ndarray, warm_start: GPDM | None = None
    ) -> GPDM:
        """Learn latent points, hyperparameters and W from one or more pose sequences.

        BLAS runs single-threaded during the fit: at these sizes (N of a few hundred) threads
        inside one BLAS call cost more than they give on a small machine (measured 2-4x slower
        with two threads); ``n_threads = 2`` instead runs the objective's two independent
        terms side by side.
        """
        if self.n_threads not in (1, 2):
            raise FitError(f"n_threads must be 1 or 2, got {self.n_threads!r}")
        if not (isinstance(self.start_jitter, (int, float)) and 0 <= self.start_jitter < np.inf):
            raise FitError(f"start_jitter must be a finite number >= 0, got {self.start_jitter!r}")
        executor = (ThreadPoolExecutor(max_workers=1, thread_name_prefix="gpdm-dynamics")
                    if self.n_threads == 2 else None)
        try:
            with threadpool_limits(limits=1, user_api="blas"):
                return self._fit(sequences, warm_start, executor)
        finally:
            if executor is not None:
                executor.shutdown()

    def _fit(self, sequences, warm_start, executor):
        """The body of :meth:`fit`."""
        start = time.perf_counter()
        d = int(self.latent_dim)
        seqs = _as_sequences(sequences, d)
        Y = np.vstack(seqs)
        mean, scale = self._standardisation(Y)
        Ys = (Y - mean) / scale
        lengths = [len(s) for s in seqs]
        pairs = _dynamics_indices(lengths)
        buffers = linalg.Buffers()
        if warm_start is not None:
            X, log_beta, log_alpha, w = self._warm_init(warm_start, seqs, Ys, scale)
        else:
            X = self._cold_start(Ys, d)
            log_beta, log_alpha = LOG_BETA_INIT.copy(), LOG_ALPHA_INIT.copy()
            w = objective.closed_form_weights(X, Ys, log_beta, buffers.child("mapping"))
        lam = Ys.shape[1] / d if self.balanced else 1.0
        n, nx = X.shape[0], X.size
        budget = int(self.max_iter) * int(self.n_rounds)
        bounds = [(None, None)] * nx + list(LOG_BETA_BOUNDS) + list(LOG_ALPHA_BOUNDS)
        theta = np.concatenate([X.ravel(), log_beta, log_alpha])
        total_iter = 0
        best: dict = {}

        def fun(th: np.ndarray) -> tuple[float, np.ndarray]:
            Xc = th[:nx].reshape(n, d)
            lb, la = th[nx:nx + 2], th[nx + 2:]
            try:
                f, gX, gb, ga = objective.negative_log_posterior(Xc, Yw, lb, la, pairs, lam,
                                                                 buffers, executor)
            except np.linalg.LinAlgError as exc:
                raise _Breakdown(str(exc)) from exc
            g = np.concatenate([gX.ravel(), gb, ga])
            if not (np.isfinite(f) and np.all(np.isfinite(g))):
                raise _Breakdown("non-finite objective")
            if f < best.get("f", np.inf):
                best["f"], best["theta"] = f, th.copy()
            return f, g

        history: list[float] = []

        def on_iter(_: np.ndarray, f: float) -> bool:
            """After each iteration: progress, and True (stop) once the objective stalls."""
            nonlocal total_iter, stalled
            total_iter += 1
            if self.callback is not None:
                self.callback(min(total_iter, budget), budget)
            history.append(f)
            if (len(history) > STALL_WINDOW
                    and history[-STALL_WINDOW - 1] - f < self.tol * max(1.0, abs(f))):
                stalled = True
            return stalled

        stops: list[str] = []
        for _ in range(int(self.n_rounds)):
            Yw = Ys * w  # the W-scaled poses, fixed within a round
            best.clear()
            history.clear()
            stalled = False
            try:
                res = lbfgsb.minimize_lbfgsb(fun, theta, bounds, maxiter=int(self.max_iter),
                                             ftol=1e-12, gtol=1e-6, maxcor=20,
                                             callback=on_iter)
                theta = res.x
                stops.append("stall" if stalled else "budget" if res.status == 1
                             else "converged")
            except _Breakdown:
                stops.append("breakdown")
                if "theta" not in best:
                    raise FitError("the GPDM objective broke down at the start (degenerate "
                                   "poses?)") from None
                theta = best["theta"]
            X = theta[:nx].reshape(n, d)
            try:
                w = objective.closed_form_weights(X, Ys, theta[nx:nx + 2],
                                                  buffers.child("mapping"))
            except np.linalg.LinAlgError as exc:
                raise FitError(f"mapping covariance is not positive definite ({exc})") from exc
        if self.callback is not None:
            self.callback(budget, budget)

        self.Z_ = theta[:nx].reshape(n, d).copy()
        self.log_beta_ = theta[nx:nx + 2].copy()
        self.log_alpha_ = theta[nx + 2:].copy()
        self.W_ = w
        self.Y_ = Y
        self.mean_, self.scale_ = mean, scale
        self.sequence_lengths_ = lengths
        self.n_iter_ = total_iter
        self.round_stops_ = stops
        self.objective_ = objective.negative_log_posterior(
            self.Z_, Ys * w, self.log_beta_, self.log_alpha_, pairs, lam, buffers)[0] \
            + objective.weight_terms(w, n)
        if not (np.isfinite(self.objective_) and np.all(np.isfinite(self.Z_))):
            raise FitError("GPDM fit produced a non-finite model")
        self._prepare()
        self.fit_seconds_ = time.perf_counter() - start
        return self

    @staticmethod
    def _standardisation(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-dimension mean and scale; constant dimensions keep scale 1 (they stay zero)."""
        mean = Y.mean(axis=0)
        std = Y.std(axis=0)
        varying = std > 1e-9 * max(1.0, float(np.abs(Y).max()))
        if not np.any(varying):
            raise FitError("all training poses are the same (constant poses)")
        return mean, np.where(varying, std, 1.0)

    def _cold_start(self, Ys: np.ndarray, d: int) -> np.ndarray:
        """Whitened PCA scores plus the seeded jitter (``start_jitter``, ``seed``)."""
        X = _whitened_pca(Ys, d)
        if self.start_jitter > 0:
            X += self.start_jitter * np.random.default_rng(self.seed).standard_normal(X.shape)
        return X

    def _warm_init(self, prev: GPDM, seqs: list, Ys: np.ndarray, scale: np.ndarray):
        """Latent points and hyperparameters from a previous fit.

        A sequence that starts with the frames of the previous fit's sequence at the same
        position keeps their latent points, and its further frames continue the previous mean
        dynamics; every other frame takes the latent point of its nearest previous training
        pose (in W-weighted standardised pose space). New points get a small seeded jitter so no
        two coincide.
        """
        if not hasattr(prev, "Z_"):
            raise FitError("warm_start: the previous GPDM is not fitted")
        if prev.latent_dim != self.latent_dim or prev.Y_.shape[1] != Ys.shape[1]:
            raise FitError("warm_start: the previous GPDM has another latent or pose dimension")
        rng = np.random.default_rng(self.seed)
        prev_seqs = np.split(prev.Y_, np.cumsum(prev.sequence_lengths_)[:-1])
        prev_z = np.split(prev.Z_, np.cumsum(prev.sequence_lengths_)[:-1])
        prev_w = (prev.Y_ - prev.mean_) / prev.scale_ * prev.W_
        jitter = 1e-2 * float(np.std(prev.Z_))
        parts = []
        for i, seq in enumerate(seqs):
            z = np.empty((len(seq), self.latent_dim))
            shared = 0
            if i < len(prev_seqs):
                m = min(len(seq), len(prev_seqs[i]))
                if np.allclose(seq[:m], prev_seqs[i][:m], rtol=1e-10, atol=1e-10):
                    shared = m
                    z[:m] = prev_z[i][:m]
            if shared and shared < len(seq):
                z[shared:] = prev.mean_prediction(z[shared - 1], len(seq) - shared + 1)[1:]
            elif not shared:
                q = (seq - prev.mean_) / prev.scale_ * prev.W_
                z[:] = prev.Z_[np.argmin(kernels.sq_dists(q, prev_w), axis=1)]
            z[shared:] += jitter * rng.standard_normal((len(seq) - shared, self.latent_dim))
            parts.append(z)
        log_beta = np.clip(prev.log_beta_, *np.array(LOG_BETA_BOUNDS).T)
        log_alpha = np.clip(prev.log_alpha_, *np.array(LOG_ALPHA_BOUNDS).T)
        return np.vstack(parts), log_beta, log_alpha, prev.W_ * scale / prev.scale_

    # ---------------------------------------------------------------------------- prediction

    def _prepare(self) -> None:
        """Cache Cholesky factors, K^-1 and alpha vectors of both GPs for fast prediction."""
        Ys = (self.Y_ - self.mean_) / self.scale_
        idx_in, idx_out, _ = _dynamics_indices(self.sequence_lengths_)
        try:
            Ky = kernels.rbf_white(self.Z_, self.log_beta_)
            Ly = cholesky(Ky, lower=True, check_finite=False)
            self._pose_alpha = cho_solve((Ly, True), Ys * self.W_) * (self.scale_ / self.W_)
            self._Ky_inv = objective._cho_inverse(Ly)
            self._Xin = self.Z_[idx_in]
            Kx = kernels.rbf_linear_white(self._Xin, self.log_alpha_)
            Lx = cholesky(Kx, lower=True, check_finite=False)
            self._dyn_alpha = cho_solve((Lx, True), self.Z_[idx_out])
            self._Kx_inv = objective._cho_inverse(Lx)
        except np.linalg.LinAlgError as exc:
            raise FitError(f"GPDM covariance is not positive definite ({exc})") from exc
        self.alpha_ = np.exp(self.log_alpha_)
        self.beta_ = np.exp(self.log_beta_)

    def predict_next(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Dynamics mean (P,d) and variance (P,) of z_{t+1} given each row z_t of Z (P,d).

        The variance is the GP predictive variance with the process noise, shared by the d
        latent dimensions.
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        Ks = kernels.rbf_linear_white(Z, self.log_alpha_, self._Xin)
        mean = Ks @ self._dyn_alpha
        var = kernels.rbf_linear_white_diag(Z, self.log_alpha_)
        var -= _quad_form(Ks, self._Kx_inv)
        return mean, np.maximum(var, np.exp(-self.log_alpha_[3]))

    def dynamics_mean(self, Z: np.ndarray) -> np.ndarray:
        """Dynamics mean (P,d) only, for latent Z (P,d): skips :meth:`predict_next`'s variance
        where many points are stepped (the graph's landing refinement)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        return kernels.rbf_linear_white(Z, self.log_alpha_, self._Xin) @ self._dyn_alpha

    def predict_pose(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose mean (P,D) in the original units and predictive variance (P,) for latent Z (P,d).

        The variance is that of the standardised, W-weighted GP (noise included); dimension m's
        variance in original units is ``var * (scale_[m] / W_[m])**2``.
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        Ks = kernels.rbf_white(Z, self.log_beta_, self.Z_)
        mean = Ks @ self._pose_alpha + self.mean_
        var = kernels.rbf_white_diag(len(Z), self.log_beta_)
        var -= _quad_form(Ks, self._Ky_inv)
        return mean, np.maximum(var, np.exp(-self.log_beta_[1]))

    def pose_mean(self, Z: np.ndarray) -> np.ndarray:
        """Pose mean (P,D) only, for latent Z (P,d): the particle filter's mapping step.

        Skips the O(P N^2) variance of :meth:`predict_pose`, which decoding does not need.
        """
        Z = np.atleast_2d(np.asarray(Z, dtype=np.float64))
        return kernels.rbf_white(Z, self.log_beta_, self.Z_) @ self._pose_alpha + self.mean_

    def mean_prediction(self, z1: np.ndarray, T: int) -> np.ndarray:
        """Eq. 10: the mean prediction sequence (T,d), simulating the mean dynamics from z1."""
        out = np.empty((int(T), self.latent_dim))
        out[0] = z1
        for t in range(1, int(T)):
            out[t] = kernels.rbf_linear_white(out[t - 1:t], self.log_alpha_, self._Xin)[0] \
                @ self._dyn_alpha
        return out

    def reconstruct(self) -> np.ndarray:
        """Poses (N,D) of each training sequence's mean prediction from its own first point."""
        starts = np.concatenate([[0], np.cumsum(self.sequence_lengths_)[:-1]])
        Z = np.vstack([self.mean_prediction(self.Z_[s], n)
                       for s, n in zip(starts, self.sequence_lengths_, strict=True)])
        return self.predict_pose(Z)[0]

    def reconstruction_error(
        self, distance: Callable[[np.ndarray, np.ndarray], np.ndarray]
    ) -> np.ndarray:
        """Eq. 9 per training frame (N,): ``distance(Y_, reconstruct())`` row by row."""
        err = np.asarray(distance(self.Y_, self.reconstruct()), dtype=np.float64)
        if err.shape != (len(self.Y_),):
            raise ValueError(f"distance must return ({len(self.Y_)},) values, got {err.shape}")
        return err

    # ----------------------------------------------------------------------------- files

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The learned model as named arrays (a JSON header included), for npz files."""
        header = {
            "format": FORMAT, "version": FORMAT_VERSION, "latent_dim": int(self.latent_dim),
            "balanced": bool(self.balanced), "max_iter": int(self.max_iter),
            "n_rounds": int(self.n_rounds), "tol": float(self.tol), "seed": int(self.seed),
            "start_jitter": float(self.start_jitter),
            "objective": float(self.objective_), "n_iter": int(self.n_iter_),
            "fit_seconds": float(self.fit_seconds_),
        }
        arrays = {
            "header": io.header_array(header), "Z": self.Z_, "Y": self.Y_,
            "sequence_lengths": np.asarray(self.sequence_lengths_, dtype=np.int64),
            "log_alpha": self.log_alpha_, "log_beta": self.log_beta_, "W": self.W_,
            "mean": self.mean_, "scale": self.scale_,
        }
        return {prefix + k: v for k, v in arrays.items()}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "") -> GPDM:
        """Rebuild a fitted GPDM from :meth:`to_arrays` output; bad content -> ModelFileError."""
        def get(name: str) -> np.ndarray:
            if prefix + name not in arrays:
                raise ModelFileError(f"missing field '{prefix + name}'")
            return np.asarray(arrays[prefix + name])

        header = io.parse_header(get("header"), prefix + "header", ModelFileError)
        if header.get("format") != FORMAT or header.get("version") != FORMAT_VERSION:
            raise ModelFileError(
                f"field '{prefix}header': format {header.get('format')!r} version "
                f"{header.get('version')!r}, expected {FORMAT!r} version {FORMAT_VERSION}")
        try:
            check_int(header.get("latent_dim"), f"field '{prefix}header' entry 'latent_dim'",
                      low=1, high=1000, error=ModelFileError)
            model = cls(latent_dim=int(header["latent_dim"]), balanced=bool(header["balanced"]),
                        max_iter=int(header["max_iter"]), n_rounds=int(header["n_rounds"]),
                        tol=float(header["tol"]), seed=int(header["seed"]),
                        start_jitter=float(header.get("start_jitter", 0.0)))
            model.objective_ = float(header["objective"])
            model.n_iter_ = int(header["n_iter"])
            model.fit_seconds_ = float(header["fit_seconds"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFileError(f"field '{prefix}header': bad or missing entry ({exc})") from exc
        # Types, shapes, finiteness and ranges of every array (gpdmgraph.validate): a string
        # array, 2-D lengths, a zero W or scale or a log-hyperparameter outside the fit's
        # bounds is a damaged file, not a model.
        def array(name: str, **rules) -> np.ndarray:
            return check_array(get(name), prefix + name, error=ModelFileError, **rules)

        tolerance = 1e-6
        model.Z_ = array("Z", ndim=2)
        model.Y_ = array("Y", ndim=2)
        model.sequence_lengths_ = array("sequence_lengths", kind="i", ndim=1,
                                        low=2).tolist()
        model.log_alpha_ = array("log_alpha", shape=(4,), low=min(lo for lo, _ in
                                 LOG_ALPHA_BOUNDS) - tolerance,
                                 high=max(hi for _, hi in LOG_ALPHA_BOUNDS) + tolerance)
        model.log_beta_ = array("log_beta", shape=(2,), low=min(lo for lo, _ in
                                LOG_BETA_BOUNDS) - tolerance,
                                high=max(hi for _, hi in LOG_BETA_BOUNDS) + tolerance)
        model.W_ = array("W", ndim=1, low=1e-12, high=1e12)
        model.mean_ = array("mean", ndim=1)
        model.scale_ = array("scale", ndim=1, low=1e-12, high=1e12)
        n, d = model.Z_.shape if model.Z_.ndim == 2 else (-1, -1)
        D = model.Y_.shape[1] if model.Y_.ndim == 2 else -1
        if (d != model.latent_dim or model.Y_.shape[0] != n or sum(model.sequence_lengths_) != n
                or model.log_alpha_.shape != (4,) or model.log_beta_.shape != (2,)
                or any(a.shape != (D,) for a in (model.W_, model.mean_, model.scale_))):
            raise ModelFileError(f"fields '{prefix}*': inconsistent GPDM array shapes")
        if not all(np.all(np.isfinite(a)) for a in (model.Z_, model.Y_, model.W_,
                                                    model.log_alpha_, model.log_beta_)):
            raise ModelFileError(f"fields '{prefix}*': non-finite GPDM values")
        try:
            with threadpool_limits(limits=1, user_api="blas"):  # the same arithmetic as fit
                model._prepare()
        except FitError as exc:
            raise ModelFileError(f"fields '{prefix}*': {exc}") from exc
        return model

    def save(self, path: str | Path) -> Path:
        """Write the model to an npz file (atomically, no pickle)."""
        return write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | Path) -> GPDM:
        """Read a model written by :meth:`save`; a bad file -> ModelFileError naming it."""
        arrays = io.read_npz(path, ModelFileError)
        try:
            return cls.from_arrays(arrays)
        except ModelFileError as exc:
            raise ModelFileError(str(exc), path) from exc


def _quad_form(Ks: np.ndarray, K_inv: np.ndarray) -> np.ndarray:
    """Rows' k' K^-1 k for cross-covariances Ks (P,N): one (P,N) x (N,N) product.

    Double precision is needed: with a small learned noise K^-1 is large, and single precision
    loses the variance to cancellation (measured: errors of 1e-2 on variances of 1e-6).
    """
    return np.einsum("ij,ij->i", Ks @ K_inv, Ks)


def _dynamics_indices(lengths: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of the dynamics inputs and outputs (no pair crosses a boundary), and first rows."""
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    idx_in = np.concatenate([np.arange(s, s + n - 1) for s, n in zip(starts, lengths,
                                                                      strict=True)])
    return idx_in, idx_in + 1, starts


def _whitened_pca(Ys: np.ndarray, d: int) -> np.ndarray:
    """The first d principal component scores of centred poses, each scaled to unit variance."""
    if Ys.shape[1] < d:
        raise FitError(f"poses have D = {Ys.shape[1]} < latent dimension {d}")
    U, S, _ = np.linalg.svd(Ys - Ys.mean(axis=0), full_matrices=False)
    if S[d - 1] <= 1e-8 * S[0]:
        raise FitError(f"training poses vary along fewer than {d} directions; "
                       f"cannot initialise a {d}-dimensional latent space")
    return U[:, :d] * np.sqrt(len(Ys))
