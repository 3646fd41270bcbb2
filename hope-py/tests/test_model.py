"""The predictor equals the official GraphUNet/GraphNet (the parity fixtures hope-model tests
against), and refuses hostile checkpoints."""
import pathlib

import numpy as np
import pytest

import hope_rs

PARITY = pathlib.Path(__file__).resolve().parents[2] / "hope-model/tests/fixtures/parity"
HOSTILE = pathlib.Path(__file__).resolve().parents[2] / "hope-model/tests/fixtures/hostile"


@pytest.mark.parametrize("file", ["graphunet.pt", "graphunet_legacy.pt"])
def test_graph_unet_matches_pytorch(file):
    p = hope_rs.model.Predictor(PARITY / file, model="graphunet")
    assert p.model == "graphunet"
    x = np.load(PARITY / "graphunet_in.npy")
    want = np.load(PARITY / "graphunet_out.npy")
    np.testing.assert_allclose(p.predict_points2d(x), want, atol=1e-4)


def test_graph_net_with_data_parallel_keys():
    p = hope_rs.model.Predictor(PARITY / "graphnet_module.pt", model="graphnet")
    x = np.load(PARITY / "graphnet_in.npy")
    np.testing.assert_allclose(p.predict_points2d(x), np.load(PARITY / "graphnet_out.npy"), atol=1e-4)


def test_hopenet_runs_on_uint8_images():
    p = hope_rs.model.Predictor(PARITY / "hopenet10.pt", encoder="resnet10", image_size=64)
    images = np.random.default_rng(0).integers(0, 256, size=(2, 48, 80, 3), dtype=np.uint8)
    out = p.predict_images(images)
    assert out["points2d"].shape == (2, 29, 2) and out["points3d"].shape == (2, 29, 3)
    assert np.isfinite(out["points3d"]).all()
    with pytest.raises(ValueError, match="N, H, W, 3"):
        p.predict_images(images[..., :2])


@pytest.mark.parametrize("file", sorted(p.name for p in HOSTILE.glob("*.pt")))
def test_hostile_checkpoints_are_refused(file):
    with pytest.raises(ValueError, match=file):
        hope_rs.model.Predictor(HOSTILE / file, model="graphunet")
