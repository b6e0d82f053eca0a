"""Scratch: one tensor kept between inference calls, never under autograd, copies start empty."""

import copy
import pickle

import torch

from mestereo.fusion.scratch import Scratch


def test_the_same_tensor_while_shape_dtype_and_device_stay():
    scratch = Scratch()
    with torch.inference_mode():
        a = scratch.get((2, 3), torch.float32, "cpu")
        assert scratch.get((2, 3), torch.float32, torch.device("cpu")) is a
        b = scratch.get((3, 2), torch.float32, "cpu")
        assert b is not a and b.shape == (3, 2)
        c = scratch.get((3, 2), torch.float64, "cpu")
        assert c is not b and c.dtype == torch.float64
        scratch.clear()
        assert scratch.get((3, 2), torch.float64, "cpu") is not c


def test_none_while_gradients_are_recorded():
    scratch = Scratch()
    assert scratch.get((2, 2), torch.float32, "cpu") is None
    with torch.no_grad():
        assert scratch.get((2, 2), torch.float32, "cpu") is not None


def test_copies_start_empty():
    scratch = Scratch()
    with torch.no_grad():
        kept = scratch.get((4,), torch.float32, "cpu")
        for clone in (copy.deepcopy(scratch), pickle.loads(pickle.dumps(scratch))):
            assert clone.get((4,), torch.float32, "cpu") is not kept


def test_a_tensor_of_inference_mode_is_not_served_outside_it():
    scratch = Scratch()
    with torch.inference_mode():
        made = scratch.get((3,), torch.float32, "cpu")
    with torch.no_grad():
        plain = scratch.get((3,), torch.float32, "cpu")
        assert plain is not made and not plain.is_inference()
        plain.fill_(1.0)  # writable here
    with torch.inference_mode():
        assert scratch.get((3,), torch.float32, "cpu").is_inference()
