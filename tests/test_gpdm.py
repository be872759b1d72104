"""GPDM on synthetic data: gradients, dynamics, warm start, prediction, files, bad input."""

import json

import numpy as np
import pytest
from scipy.optimize import minimize

from gpdmgraph.errors import FitError, ModelFileError
from gpdmgraph.gp import GPDM, kernels, linalg, objective
from gpdmgraph.gp.gpdm import _dynamics_indices, _whitened_pca


def lds_data(T=120, D=20, seed=1, damping=0.995):
    """A damped 2-D rotation (a linear dynamical system) seen through a random nonlinear map."""
    rng = np.random.default_rng(seed)
    angle = 2 * np.pi / 40
    A = damping * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    z = np.empty((T, 2))
    z[0] = [1.5, 0.0]
    for t in range(1, T):
        z[t] = A @ z[t - 1]
    C, b = rng.normal(size=(2, D)), rng.normal(size=D)
    clean = 3.0 * np.tanh(z @ C + b) + 0.05 * (z @ C) ** 2
    return clean, clean + 0.1 * rng.normal(size=clean.shape)


@pytest.fixture(scope="module")
def lds_fit():
    clean, noisy = lds_data()
    return clean, noisy, GPDM(seed=0).fit(noisy)


def check_gradient(lam, seed):
    rng = np.random.default_rng(seed)
    n, d, D = 30, 3, 8
    X, Y = rng.normal(size=(n, d)), rng.normal(size=(n, D))
    lb, la = np.array([0.3, 2.0]), np.array([0.1, -0.2, -1.0, 3.0])
    pairs = _dynamics_indices([14, 16])

    def f(th):
        out = objective.negative_log_posterior(th[:n * d].reshape(n, d), Y, th[n * d:n * d + 2],
                                               th[n * d + 2:], pairs, lam)
        return out[0], np.concatenate([out[1].ravel(), out[2], out[3]])

    th = np.concatenate([X.ravel(), lb, la])
    _, g = f(th)
    h = 1e-6
    num = np.array([(f(th + h * e)[0] - f(th - h * e)[0]) / (2 * h) for e in np.eye(len(th))])
    return np.abs(g - num) / np.maximum(np.abs(num), 1e-2)


@pytest.mark.parametrize("lam", [1.0, 8 / 3])
def test_objective_gradient_matches_finite_differences(lam):
    rel = check_gradient(lam, seed=0)
    assert rel[:-6].max() < 1e-5  # latent points
    assert rel[-6:].max() < 1e-5  # log beta (2), log alpha (4)


def test_dynamics_pairs_never_cross_sequences():
    idx_in, idx_out, first = _dynamics_indices([3, 4])
    np.testing.assert_array_equal(idx_in, [0, 1, 3, 4, 5])
    np.testing.assert_array_equal(idx_out, [1, 2, 4, 5, 6])
    np.testing.assert_array_equal(first, [0, 3])


def test_mean_prediction_tracks_true_trajectory(lds_fit):
    clean, _, model = lds_fit
    rec = model.reconstruct()
    rmse = np.sqrt(np.mean((rec - clean) ** 2))
    assert rmse < 0.05 * clean.std()
    assert model.Z_.shape == (120, 3) and model.n_iter_ > 0 and np.isfinite(model.objective_)


def mean_acceleration(Z):
    """Mean |z_{t+1} - 2 z_t + z_{t-1}| relative to the latent spread."""
    acc = np.linalg.norm(Z[2:] - 2 * Z[1:-1] + Z[:-2], axis=1).mean()
    return acc / np.sqrt(Z.var(axis=0).sum())


def gplvm_latent(Y, d=3, iters=300):
    """GPLVM (no dynamics, unit Gaussian prior on X) with the same kernel and initialisation."""
    Ys = (Y - Y.mean(0)) / Y.std(0)
    X0 = _whitened_pca(Ys, d)
    n = len(Ys)

    def f(th):
        X, lb = th[:n * d].reshape(n, d), th[n * d:]
        v, gX, gb = objective.mapping_term(X, Ys, lb)
        return (v + 0.5 * np.sum(X * X) + lb.sum(),
                np.concatenate([(gX + X).ravel(), gb + 1.0]))

    th0 = np.concatenate([X0.ravel(), [0.0, np.log(100.0)]])
    res = minimize(f, th0, jac=True, method="L-BFGS-B", options={"maxiter": iters},
                   bounds=[(None, None)] * (n * d) + [(-8, 8), (-4, 12)])
    return res.x[:n * d].reshape(n, d)


def test_latent_space_smoother_than_gplvm(lds_fit):
    _, noisy, model = lds_fit
    gpdm_acc = mean_acceleration(model.Z_)
    gplvm_acc = mean_acceleration(gplvm_latent(noisy))
    assert gpdm_acc < 0.3 * gplvm_acc


def test_predictions_are_vectorised_and_consistent(lds_fit):
    _, _, model = lds_fit
    Z = model.Z_[[3, 50, 90]] + 0.01
    mean, var = model.predict_next(Z)
    assert mean.shape == (3, 3) and var.shape == (3,)
    for i in range(3):
        m1, v1 = model.predict_next(Z[i])
        np.testing.assert_allclose(m1[0], mean[i], atol=1e-12)
        # var = k** - k*' K^-1 k* with k** about 1: one row and a batch go through other BLAS
        # kernels, whose roundings differ by about 1e-9 of that 1 (AVX-512 OpenBLAS: 1.3e-9)
        np.testing.assert_allclose(v1[0], var[i], rtol=0, atol=1e-8)
    seq = model.mean_prediction(model.Z_[0], 5)
    np.testing.assert_allclose(seq[1], model.predict_next(seq[0])[0][0], atol=1e-12)
    pose, pvar = model.predict_pose(Z)
    assert pose.shape == (3, 20) and np.all(pvar > 0)
    far_var = model.predict_pose(np.full((1, 3), 50.0))[1][0]
    assert far_var > 10 * pvar.max()  # uncertain far from the data
    assert np.sqrt(np.mean((model.predict_pose(model.Z_)[0] - model.Y_) ** 2)) < 0.15


def test_reconstruction_error_uses_distance(lds_fit):
    _, _, model = lds_fit
    err = model.reconstruction_error(lambda a, b: np.sum((a - b) ** 2, axis=1))
    assert err.shape == (120,)
    np.testing.assert_allclose(err, np.sum((model.Y_ - model.reconstruct()) ** 2, axis=1))
    assert err.mean() < 2 * 20 * 0.1**2  # about the observation noise
    with pytest.raises(ValueError, match="distance must return"):
        model.reconstruction_error(lambda a, b: np.zeros(3))


def test_several_sequences_and_balanced():
    _, noisy = lds_data(T=90)
    model = GPDM(balanced=True, max_iter=40, n_rounds=2).fit([noisy[:50], noisy[50:]])
    assert model.sequence_lengths_ == [50, 40]
    rec = model.reconstruct()
    assert rec.shape == noisy.shape
    assert np.sqrt(np.mean((rec - noisy) ** 2)) < 0.2 * noisy.std()


def test_warm_start_gets_further_in_the_same_budget():
    _, noisy = lds_data(T=120, damping=1.0)  # periodic, as the walking clips are
    first = GPDM(seed=0).fit(noisy[:60])
    budget = {"max_iter": 30, "n_rounds": 1}
    warm = GPDM(**budget).fit(noisy, warm_start=first)
    cold = GPDM(**budget).fit(noisy)
    assert warm.objective_ < cold.objective_
    np.testing.assert_allclose(warm.predict_pose(warm.Z_[:60])[0], first.Y_, atol=0.5)
    with pytest.raises(FitError, match="warm_start"):
        GPDM().fit(noisy[:, :5], warm_start=first)


def test_callback_reports_progress():
    _, noisy = lds_data(T=40)
    calls = []
    model = GPDM(max_iter=5, n_rounds=2, callback=lambda n, total: calls.append((n, total)))
    model.fit(noisy)
    assert calls[-1] == (10, 10)
    assert all(total == 10 for _, total in calls)
    assert model.round_stops_ == ["budget", "budget"]


def test_stall_rule_ends_rounds_of_a_converged_fit(lds_fit):
    _, noisy, model = lds_fit
    again = GPDM(max_iter=200, n_rounds=2, tol=1e-3).fit(noisy, warm_start=model)
    assert again.round_stops_ == ["stall", "stall"]
    assert again.n_iter_ < 80  # 36 measured: a warm start at the optimum stops at once


def test_save_load_same_predictions(lds_fit, tmp_path):
    _, _, model = lds_fit
    path = model.save(tmp_path / "m.npz")
    loaded = GPDM.load(path)
    Z = np.random.default_rng(0).normal(size=(50, 3))
    for a, b in zip(model.predict_next(Z) + model.predict_pose(Z),
                    loaded.predict_next(Z) + loaded.predict_pose(Z), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(loaded.reconstruct(), model.reconstruct(), rtol=0, atol=1e-12)
    assert loaded.n_iter_ == model.n_iter_ and loaded.objective_ == model.objective_
    prefixed = GPDM.from_arrays(model.to_arrays("k0_"), prefix="k0_")
    np.testing.assert_array_equal(prefixed.Z_, model.Z_)


def test_bad_model_files(lds_fit, tmp_path):
    _, _, model = lds_fit
    good = model.save(tmp_path / "good.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:300])
    with pytest.raises(ModelFileError, match="truncated.npz"):
        GPDM.load(truncated)
    arrays = model.to_arrays()
    header = json.loads(str(arrays["header"][()]))
    header["version"] = 99
    arrays["header"] = np.array(json.dumps(header))
    other = tmp_path / "other.npz"
    np.savez(other, **arrays)
    with pytest.raises(ModelFileError, match="version 99"):
        GPDM.load(other)
    arrays = model.to_arrays()
    del arrays["W"]
    with pytest.raises(ModelFileError, match="'W'"):
        GPDM.from_arrays(arrays)
    with pytest.raises(ModelFileError):
        GPDM.load(tmp_path / "missing.npz")


def test_bad_input_gives_clear_errors():
    _, noisy = lds_data(T=30)
    with pytest.raises(FitError, match="3 frames cannot give a 3-dimensional"):
        GPDM().fit(noisy[:3])
    with pytest.raises(FitError, match="at least 2"):
        GPDM().fit([noisy, noisy[:1]])
    with pytest.raises(FitError, match="constant poses"):
        GPDM().fit(np.ones((20, 6)))
    bad = noisy.copy()
    bad[7, 2] = np.nan
    with pytest.raises(FitError, match="NaN or inf.*frame 7"):
        GPDM().fit(bad)
    with pytest.raises(FitError, match="fewer than 3 directions"):
        line = np.outer(np.linspace(0, 1, 20), np.ones(6))
        GPDM().fit(line)
    with pytest.raises(FitError, match="D = 4"):
        GPDM().fit([noisy, noisy[:, :4]])


def test_pose_mean_equals_predict_pose_mean(lds_fit):
    model = lds_fit[2]
    Z = model.Z_[:40] + 0.05
    assert np.allclose(model.pose_mean(Z), model.predict_pose(Z)[0], atol=1e-12)


def test_closed_form_weights_minimise_the_objective_over_w():
    """w_m^2 = N / (y_m' K^-1 y_m + 1/kappa^2) (through L^-1, in reused buffers) is the W
    where the objective's derivative in each w_m vanishes, and the direct solve's value."""
    rng = np.random.default_rng(5)
    X, Y = rng.normal(size=(70, 3)), rng.normal(size=(70, 4))
    log_beta = np.array([0.2, 3.0])
    buffers = linalg.Buffers()
    w = objective.closed_form_weights(X, Y, log_beta, buffers)
    K = kernels.rbf_white(X, log_beta)
    quad = np.sum(Y * np.linalg.solve(K, Y), axis=0)
    np.testing.assert_allclose(w, np.sqrt(70 / (quad + 1 / objective.KAPPA**2)), rtol=1e-10)
    pairs = _dynamics_indices([70])
    la = np.array([0.1, -0.2, -1.0, 3.0])

    def total(v: np.ndarray) -> float:
        return (objective.negative_log_posterior(X, Y * v, log_beta, la, pairs)[0]
                + objective.weight_terms(v, 70))

    for m in range(4):
        step = np.zeros(4)
        step[m] = 1e-5
        assert abs(total(w + step) - total(w - step)) / 2e-5 < 1e-4
    np.testing.assert_array_equal(objective.closed_form_weights(X, Y, log_beta, buffers), w)


def test_reused_buffers_give_the_same_objective():
    """The fit reuses one set of work arrays; a call must not see the previous call's values."""
    rng = np.random.default_rng(4)
    Y = rng.normal(size=(80, 6))
    pairs = _dynamics_indices([30, 50])
    lb, la = np.array([0.3, 2.0]), np.array([0.1, -0.2, -1.0, 3.0])
    buffers = linalg.Buffers()
    for _ in range(2):
        X = rng.normal(size=(80, 3))
        fresh = objective.negative_log_posterior(X, Y, lb, la, pairs)
        reused = objective.negative_log_posterior(X, Y, lb, la, pairs, buffers=buffers)
        assert fresh[0] == reused[0]
        for a, b in zip(fresh[1:], reused[1:], strict=True):
            np.testing.assert_array_equal(a, b)


def test_two_threads_give_the_same_fit_to_the_bit():
    """n_threads = 2 runs the dynamics term beside the mapping term: same arithmetic."""
    _, noisy = lds_data()
    one = GPDM(max_iter=15, n_rounds=2, seed=0).fit(noisy)
    two = GPDM(max_iter=15, n_rounds=2, seed=0, n_threads=2).fit(noisy)
    np.testing.assert_array_equal(one.Z_, two.Z_)
    assert one.objective_ == two.objective_ and one.n_iter_ == two.n_iter_
    with pytest.raises(FitError, match="n_threads must be 1 or 2"):
        GPDM(n_threads=3).fit(noisy)


def test_the_seed_varies_a_cold_fit_and_repeats_it():
    _, noisy = lds_data(T=60)
    budget = {"max_iter": 20, "n_rounds": 1}
    a, again, b = (GPDM(seed=s, **budget).fit(noisy) for s in (0, 0, 1))
    np.testing.assert_array_equal(a.Z_, again.Z_)
    assert not np.allclose(a.Z_, b.Z_, rtol=0, atol=1e-6)
    plain = GPDM(start_jitter=0.0, **budget)
    Ys = (noisy - noisy.mean(0)) / noisy.std(0)
    np.testing.assert_array_equal(plain._cold_start(Ys, 3), _whitened_pca(Ys, 3))
    jittered = GPDM(seed=3, **budget)._cold_start(Ys, 3) - _whitened_pca(Ys, 3)
    assert 0.008 < jittered.std() < 0.012  # START_JITTER of unit-variance PCA scores
    assert GPDM.from_arrays(b.to_arrays()).start_jitter == b.start_jitter == 0.01
    for bad in (-0.1, float("nan"), float("inf"), "0.1"):
        with pytest.raises(FitError, match="start_jitter"):
            GPDM(start_jitter=bad).fit(noisy)
