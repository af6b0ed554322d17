import torch

from synth.dataset import RandomRenderDataset


def test_on_the_fly_rendering_in_workers(suit_model):
    ds = RandomRenderDataset(suit_model, length=6, views=3, image_size=(160, 120), seed=5)
    batches = list(ds.loader(batch_size=3, num_workers=2))  # spawned workers: this process may have rendered
    assert len(batches) == 2
    b = batches[0]
    assert b["images"].shape == (3, 3, 120, 160) and b["pose"].shape == (3, 24) and b["joints"].shape == (3, 14, 3)
    assert b["cameras"]["K"].shape == (3, 3, 3, 3)
    # the person is in every picture: the pelvis projects inside, and the suit covers a fair part of the image
    K, R, t = b["cameras"]["K"].double(), b["cameras"]["R"].double(), b["cameras"]["t"].double()
    pelvis = b["joints"][:, 0].double()  # (B, 3)
    cam = (R @ pelvis[:, None, :, None])[..., 0] + t  # (B, V, 3)
    uv = (K @ (cam / cam[..., 2:]).unsqueeze(-1))[..., :2, 0]
    assert ((uv[..., 0] > 0) & (uv[..., 0] < 159) & (uv[..., 1] > 0) & (uv[..., 1] < 119)).all()
    suit = ((b["images"] - 0.451).abs() > 0.1).float().mean(dim=(-1, -2))
    assert (suit > 0.005).all(), suit
    # deterministic per index, whatever the worker
    again = ds[4]
    assert torch.equal(again["pose"], batches[1]["pose"][1]) and torch.allclose(
        again["images"], batches[1]["images"][1]
    )
    # different samples differ
    assert not torch.allclose(b["pose"][0], b["pose"][1])
