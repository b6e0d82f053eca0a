import numpy as np
import pytest
import torch

from mestereo.data import sample_motorcycle


@pytest.fixture(scope="session")
def sample_bracket():
    """The sample's left view as OpenCV takes it: (list of N HWC uint8, times float32 = 2^EV)."""
    item = sample_motorcycle()
    left = torch.round(item["stereo"][:, 0] * 255).to(torch.uint8)
    return [np.ascontiguousarray(x.permute(1, 2, 0).numpy()) for x in left], np.exp2(np.float32(item["evs"]))
