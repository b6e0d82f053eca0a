import numpy as np
import pytest
import torch

from mestereo.geometry import camera_matrix, disparity_to_points, write_ply

CALIB = {"baseline": 193.001, "focal": 994.978, "doffs": 31.086, "cx": 311.193, "cy": 254.877}


def read_ply(path):
    """A minimal PLY reader written for the test: header lines, then the vertex table."""
    raw = path.read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    header = raw[:end].decode("ascii").splitlines()
    return header, raw[end:]


def test_known_point():
    disparity = torch.full((1, 1, 5, 7), 40.0, dtype=torch.float64)
    disparity[0, 0, 3, 6] = 50.0
    image = torch.rand(1, 3, 5, 7, dtype=torch.float64)
    points, colors = disparity_to_points(disparity, image, CALIB)
    assert points.shape == (1, 5, 7, 3) and points.dtype == torch.float64
    z = 193.001 * 994.978 / (50.0 + 31.086)
    u, v = 6, 3
    expected = [(u - 311.193) * z / 994.978, (v - 254.877) * z / 994.978, z]
    torch.testing.assert_close(points[0, v, u], torch.tensor(expected, dtype=torch.float64))
    assert colors.dtype == torch.uint8 and colors.shape == (1, 5, 7, 3)
    torch.testing.assert_close(colors[0, v, u], (image[0, :, v, u] * 255).round().to(torch.uint8))


def test_holes_give_nan_points_and_default_centre():
    disparity = torch.full((2, 1, 3, 5), 10.0)
    disparity[1, 0, 1, 2] = float("nan")
    calib = {"baseline": torch.tensor([1.0, 2.0]), "focal": 100.0}
    points, _ = disparity_to_points(disparity, torch.rand(2, 3, 3, 5), calib)
    assert torch.isnan(points[1, 1, 2]).all() and torch.isfinite(points[0]).all()
    # the image centre (u, v) = (2, 1) projects onto the optical axis; sample 1 has twice the baseline
    torch.testing.assert_close(points[0, 1, 2], torch.tensor([0.0, 0.0, 10.0]))
    torch.testing.assert_close(points[1, 0, 0], 2 * points[0, 0, 0])
    k = camera_matrix(calib, disparity)
    assert k.shape == (2, 3, 3) and k[0, 0, 2].item() == 2.0 and k[0, 1, 2].item() == 1.0


def test_gradcheck_points():
    disparity = (torch.rand(1, 1, 3, 4, dtype=torch.float64) * 10 + 5).requires_grad_()
    image = torch.rand(1, 3, 3, 4, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda d: disparity_to_points(d, image, CALIB)[0], (disparity,))


def test_exceptions():
    with pytest.raises(ValueError, match="image must have shape"):
        disparity_to_points(torch.ones(1, 1, 3, 3), torch.rand(1, 1, 3, 3), CALIB)
    with pytest.raises(ValueError, match="differ in dimension"):
        disparity_to_points(torch.ones(1, 1, 3, 3), torch.rand(1, 3, 3, 4), CALIB)
    with pytest.raises(ValueError, match="image must hold finite values in"):
        disparity_to_points(torch.ones(1, 1, 3, 3), torch.full((1, 3, 3, 3), 2.0), CALIB)
    with pytest.raises(ValueError, match="calib must hold 'focal'"):
        disparity_to_points(torch.ones(1, 1, 3, 3), torch.rand(1, 3, 3, 3), {"baseline": 1.0})
    with pytest.raises(ValueError, match="calib must hold 'baseline'"):
        disparity_to_points(torch.ones(1, 1, 3, 3), torch.rand(1, 3, 3, 3), {"focal": 1.0})
    with pytest.raises(ValueError, match="points must have shape"):
        write_ply("unused.ply", torch.rand(4, 2))
    with pytest.raises(TypeError, match="colors must be uint8"):
        write_ply("unused.ply", torch.rand(4, 3), torch.rand(4, 3))
    with pytest.raises(ValueError, match="colors must have the shape"):
        write_ply("unused.ply", torch.rand(4, 3), torch.zeros(3, 3, dtype=torch.uint8))
    with pytest.raises(ValueError, match="hdr_colors must have the shape"):
        write_ply("unused.ply", torch.rand(4, 3), hdr_colors=torch.rand(4, 1))
    with pytest.raises(TypeError, match="hdr_colors must be a floating-point tensor"):
        write_ply("unused.ply", torch.rand(4, 3), hdr_colors=torch.ones(4, 3, dtype=torch.int32))


@pytest.fixture
def cloud():
    points = torch.tensor([[1.0, -2.5, 3.25], [float("nan"), 0.0, 1.0], [0.1, 0.2, 1e4]])
    colors = torch.tensor([[255, 0, 7], [1, 2, 3], [9, 128, 64]], dtype=torch.uint8)
    return points, colors


def test_write_binary_ply(tmp_path, cloud):
    points, colors = cloud
    path = tmp_path / "cloud.ply"
    assert write_ply(path, points, colors) == 2
    header, body = read_ply(path)
    assert header == [
        "ply", "format binary_little_endian 1.0", "element vertex 2",
        "property float x", "property float y", "property float z",
        "property uchar red", "property uchar green", "property uchar blue", "end_header",
    ]
    assert len(body) == 2 * (3 * 4 + 3)
    table = np.frombuffer(body, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("r", "u1"), ("g", "u1"),
                                       ("b", "u1")])
    assert table[0].tolist() == (1.0, -2.5, 3.25, 255, 0, 7)
    assert table[1]["z"] == np.float32(1e4) and (table[1]["r"], table[1]["g"], table[1]["b"]) == (9, 128, 64)


HDR_PROPERTIES = ["property float hdr_red", "property float hdr_green", "property float hdr_blue"]


def test_write_ply_with_hdr_colours(tmp_path, cloud):
    points, colors = cloud
    radiance = torch.tensor([[0.5, 1e3, 2.0**-20], [1.0, 1.0, 1.0], [7.25, 0.0, 65504.0 * 4]])
    path = tmp_path / "cloud.ply"
    assert write_ply(path, points, colors, hdr_colors=radiance) == 2
    header, body = read_ply(path)
    assert header[6:12] == ["property uchar red", "property uchar green", "property uchar blue", *HDR_PROPERTIES]
    table = np.frombuffer(body, dtype=[("xyz", "<f4", 3), ("rgb", "u1", 3), ("hdr", "<f4", 3)])
    assert len(body) == 2 * (3 * 4 + 3 + 3 * 4)
    # the hole's row is skipped; float32 keeps values beyond half precision's range
    np.testing.assert_array_equal(table["hdr"], radiance[[0, 2]].numpy())
    np.testing.assert_array_equal(table["rgb"], colors[[0, 2]].numpy())

    assert write_ply(path, points, hdr_colors=radiance, binary=False) == 2
    header, body = read_ply(path)
    assert header[3:9] == ["property float x", "property float y", "property float z", *HDR_PROPERTIES]
    rows = np.array([line.split() for line in body.decode("ascii").splitlines()], dtype=np.float32)
    np.testing.assert_array_equal(rows[:, 3:], radiance[[0, 2]].numpy())


def test_write_ascii_ply_without_colours(tmp_path, cloud):
    points, _ = cloud
    path = tmp_path / "cloud.ply"
    assert write_ply(path, points, binary=False) == 2
    header, body = read_ply(path)
    assert header[1] == "format ascii 1.0" and header[2] == "element vertex 2" and len(header) == 7
    rows = np.array([line.split() for line in body.decode("ascii").splitlines()], dtype=np.float32)
    # %.9g text round-trips float32 exactly
    np.testing.assert_array_equal(rows, np.array([[1.0, -2.5, 3.25], [0.1, 0.2, 1e4]], dtype=np.float32))


def test_point_cloud_round_trip(tmp_path):
    disparity = torch.full((1, 1, 4, 6), 20.0)
    disparity[0, 0, 0, :2] = float("nan")
    image = torch.rand(1, 3, 4, 6)
    points, colors = disparity_to_points(disparity, image, CALIB)
    path = tmp_path / "scene.ply"
    assert write_ply(path, points[0], colors[0], binary=False) == 4 * 6 - 2
    _, body = read_ply(path)
    first = [float(v) for v in body.decode("ascii").splitlines()[0].split()]
    np.testing.assert_allclose(first[:3], points[0, 0, 2].numpy(), rtol=1e-6)
    assert first[3:] == colors[0, 0, 2].tolist()
