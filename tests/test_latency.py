import math

import numpy as np
import pytest

from vegasim.soc.latency import Jitter, LatencyModel, n_log2_n


def test_linear_prediction():
    m = LatencyModel(0.5, {"gaussians": 1e-4, "tile_pairs": 2e-6})
    assert m.predict_ms(gaussians=10_000, tile_pairs=50_000) == pytest.approx(0.5 + 1.0 + 0.1)
    assert m.predict_ms() == 0.5  # missing features count as zero
    assert m.predict_ns(gaussians=10_000) == 1_500_000


def test_negative_or_nonfinite_prediction_is_an_error():
    m = LatencyModel(-1.0, {"gaussians": 1e-4}, task="hash", processor="gpu")
    with pytest.raises(ValueError, match="hash.gpu"):
        m.predict_ms(gaussians=10)
    with pytest.raises(ValueError, match="not finite"):
        LatencyModel(math.inf)
    with pytest.raises(ValueError, match="unknown feature"):
        LatencyModel(0.1, {"splats": 1.0})


def test_n_log2_n():
    assert n_log2_n(1) == 0 and n_log2_n(0) == 0
    assert n_log2_n(1024) == 1024 * 10


def test_jitter_is_lognormal_with_mean_one_and_seeded():
    j = Jitter({"cpu": 0.2, "gpu": 0.0}, seed=7)
    x = np.array([j.factor("cpu") for _ in range(40_000)])
    assert x.mean() == pytest.approx(1.0, abs=0.006)  # mean 1 whatever sigma is
    assert np.log(x).std() == pytest.approx(0.2, rel=0.02)
    assert j.factor("gpu") == 1.0  # sigma 0: no randomness
    j2 = Jitter({"cpu": 0.2, "gpu": 0.0}, seed=7)
    assert [j2.factor("cpu") for _ in range(5)] == list(x[:5])


def test_jitter_streams_are_independent_per_processor():
    a = Jitter({"cpu": 0.1, "gpu": 0.1}, seed=3)
    b = Jitter({"cpu": 0.1, "gpu": 0.1}, seed=3)
    a.factor("gpu")  # drawing on the GPU must not shift the CPU's stream
    assert a.factor("cpu") == b.factor("cpu")
