"""GPDM on real mocap (CMU 07_01 at 60 Hz): gradients, a closed gait loop, reconstruction error."""

import numpy as np
import pytest

from gpdmgraph import datasets
from gpdmgraph.gp import GPDM, objective
from gpdmgraph.gp.gpdm import _dynamics_indices
from gpdmgraph.motion.features import FeatureSpec


@pytest.fixture(scope="module")
def walk():
    motion = datasets.load("07_01", fps=60)
    spec = FeatureSpec.fit([motion])
    X = spec.encode(motion)
    return motion, spec, X, GPDM(seed=0).fit(X)


def markers(spec, motion, X_true, X):
    ground, heading = spec.integrate_root(X_true, spec.root_start(motion))
    return spec.markers(X, ground, heading)


def test_gradient_on_real_poses(walk):
    _, _, _, model = walk
    n = 40
    Ys = ((model.Y_ - model.mean_) / model.scale_ * model.W_)[:n]
    pairs = _dynamics_indices([n])

    def f(th):
        out = objective.negative_log_posterior(th[:3 * n].reshape(n, 3), Ys, th[3 * n:3 * n + 2],
                                               th[3 * n + 2:], pairs)
        return out[0], np.concatenate([out[1].ravel(), out[2], out[3]])

    th = np.concatenate([model.Z_[:n].ravel(), model.log_beta_,
                         np.minimum(model.log_alpha_, 6.0)])
    _, g = f(th)
    h = 1e-6
    num = np.array([(f(th + h * e)[0] - f(th - h * e)[0]) / (2 * h) for e in np.eye(len(th))])
    rel = np.abs(g - num) / np.maximum(np.abs(num), 1.0)
    assert rel.max() < 1e-5


def test_latent_trajectory_closes_per_gait_cycle(walk):
    _, _, _, model = walk
    Z = model.Z_
    lags = np.arange(40, 90)  # a gait cycle is about 1 s at 60 Hz
    gaps = np.array([np.linalg.norm(Z[lag:] - Z[:-lag], axis=1).mean() for lag in lags])
    half = np.linalg.norm(Z[30:] - Z[:-30], axis=1).mean()  # half a cycle: far across the loop
    assert 50 <= lags[np.argmin(gaps)] <= 70
    assert gaps.min() < 0.25 * half  # one cycle later the trajectory is back near its start


def test_mean_prediction_reproduces_training_poses(walk):
    motion, spec, X, model = walk
    truth = markers(spec, motion, X, X)
    err = np.linalg.norm(truth - markers(spec, motion, X, model.reconstruct()), axis=2).mean(1)
    assert err.mean() < 30.0
