"""epc.Lwpr and epc.Issgpr: learning, confidence, persistence, shapes and errors."""
import numpy as np
import pytest

import epc


def _samples(n=1500, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, size=(n, 2))
    Y = np.column_stack([np.sin(2.0 * X[:, 0]) + 0.5 * X[:, 1], X[:, 0] * X[:, 1]])
    return X, Y


@pytest.mark.parametrize("make", [
    lambda: epc.Lwpr(2, 2, init_D=10.0),
    lambda: epc.Issgpr(2, 2, num_frequencies=60, length_scales=[0.7, 0.7], noise_std=0.01),
])
def test_learns_a_smooth_map_and_knows_where_it_has_no_data(make):
    learner = make()
    X, Y = _samples()
    learner.update(X, Y)                      # a batch
    learner.update(X[0], Y[0])                # one sample
    assert learner.num_samples == len(X) + 1
    Xt, Yt = _samples(200, seed=1)
    mean, sd = learner.predict(Xt)
    assert mean.shape == (200, 2) and sd.shape == (200, 2)
    rmse = np.sqrt(np.mean((mean - Yt) ** 2))
    assert rmse < 0.1, rmse
    y, s = learner.predict(np.array([0.2, -0.3]))
    np.testing.assert_array_equal(y, mean[0] * 0 + learner.predict(np.array([[0.2, -0.3]]))[0][0])
    # Far from the data the learner is less confident than inside it.
    _, s_far = learner.predict(np.array([8.0, 8.0]))
    assert np.all(s_far > s)


def test_lwpr_has_no_information_far_away_and_round_trips():
    lwpr = epc.Lwpr(2, 2, init_D=10.0)
    X, Y = _samples(800)
    lwpr.update(X, Y)
    y, sd = lwpr.predict(np.array([50.0, 50.0]))
    assert np.all(np.isinf(sd)) and np.all(y == 0.0)
    assert lwpr.num_receptive_fields > 0
    back = epc.Lwpr.from_json(lwpr.to_json())
    Xt, _ = _samples(50, seed=3)
    np.testing.assert_array_equal(back.predict(Xt)[0], lwpr.predict(Xt)[0])


def test_issgpr_save_and_load(tmp_path):
    g = epc.Issgpr(2, 2, num_frequencies=20)
    X, Y = _samples(300)
    g.update(X, Y)
    path = tmp_path / "gp.json"
    g.save(str(path))
    back = epc.Issgpr.load(str(path))
    np.testing.assert_array_equal(back.predict(X[:10])[0], g.predict(X[:10])[0])
    with pytest.raises(RuntimeError):
        epc.Issgpr.load(str(tmp_path / "missing.json"))


def test_save_refuses_a_planted_symlink_and_writes_atomically(tmp_path):
    # A model is written through the atomic writer: a symlink at the target is refused (its
    # victim untouched), a folder is not replaced, and a regular file is replaced whole.
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    link = tmp_path / "model.json"
    link.symlink_to(victim)
    for learner in (epc.Lwpr(2, 1), epc.Issgpr(2, 2, num_frequencies=4)):
        with pytest.raises(RuntimeError, match="model.json"):
            learner.save(str(link))
        assert victim.read_text() == "keep"
        with pytest.raises(RuntimeError, match="folder"):
            learner.save(str(tmp_path))
    target = tmp_path / "lwpr.json"
    target.write_text("old")
    lwpr = epc.Lwpr(2, 1)
    lwpr.save(str(target))
    assert epc.Lwpr.load(str(target)).to_json() == lwpr.to_json()
    assert [p.name for p in tmp_path.iterdir() if ".tmp." in p.name] == []


def test_shapes_settings_and_errors():
    lwpr = epc.Lwpr(2, 1)
    with pytest.raises(ValueError, match="x: expected length 2, got 3"):
        lwpr.update(np.zeros(3), np.zeros(1))
    with pytest.raises(ValueError, match="y: expected length 1, got 2"):
        lwpr.update(np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"y: expected shape \(4, 1\), got \(3, 1\)"):
        lwpr.update(np.zeros((4, 2)), np.zeros((3, 1)))
    with pytest.raises(TypeError, match="x: expected a real numeric array"):
        lwpr.predict(np.zeros(2, dtype=np.complex64))
    y32, _ = lwpr.predict(np.zeros(2, dtype=np.float32))
    y64, _ = lwpr.predict(np.zeros(2))
    np.testing.assert_array_equal(y32, y64)
    with pytest.raises(ValueError, match="finite"):
        lwpr.update(np.array([np.nan, 0.0]), np.zeros(1))
    with pytest.raises(ValueError, match="unknown setting 'init_d'"):
        epc.Lwpr(2, 1, init_D=1.0, init_d=2.0)
    with pytest.raises(ValueError, match=r"LwprSettings.w_gen must be in \(0, 1\), got 2"):
        epc.Lwpr(2, 1, w_gen=2.0)
    assert epc.Lwpr(2, 1, settings=epc.LwprSettings(init_D=7.0)).settings.init_D == 7.0
    with pytest.raises(ValueError):
        epc.Issgpr(2, 1, num_frequencies=0)
    for f in (epc.Lwpr.update, epc.Lwpr.predict, epc.Issgpr.predict, epc.Lwpr, epc.Issgpr):
        assert f.__doc__ and len(f.__doc__) > 40
