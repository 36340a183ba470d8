"""Configuration choice: range statistic, depth noise (PSNR/SSIM) and the ONNX scene classifier.

The ``onnx`` package is not installed, so the tiny classifier model is written here directly in
ONNX's protobuf wire format (ModelProto -> GraphProto -> NodeProto / TensorProto /
ValueInfoProto, field numbers from onnx.proto) and run through OpenCV's dnn module.
"""
from __future__ import annotations

import glob
import math
import struct

import cv2
import numpy as np
import pytest

from mapmgr.perception.configchoice import (ConfigChoiceConfig, ConfigChooser, SceneClassifier,
                                            range_statistic)
from mapmgr.perception.errors import ModelFileError, PerceptionError
from mapmgr.perception.imagequality import depth_noise, psnr_db, ssim
from readers.records import DepthImage, Image, LaserScan


# --- a minimal protobuf / ONNX writer ---------------------------------------------------------

def varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def f_varint(field: int, n: int) -> bytes:
    return varint(field << 3) + varint(n)


def f_bytes(field: int, data: bytes) -> bytes:
    return varint(field << 3 | 2) + varint(len(data)) + data


def f_str(field: int, s: str) -> bytes:
    return f_bytes(field, s.encode())


def tensor(name: str, arr: np.ndarray) -> bytes:  # TensorProto
    dims = b"".join(f_varint(1, d) for d in arr.shape)
    return dims + f_varint(2, 1) + f_str(8, name) + f_bytes(9, arr.astype("<f4").tobytes())


def value_info(name: str, shape) -> bytes:  # ValueInfoProto with a float tensor type
    dims = b"".join(f_bytes(1, f_varint(1, d)) for d in shape)
    tensor_type = f_varint(1, 1) + f_bytes(2, dims)
    return f_str(1, name) + f_bytes(2, f_bytes(1, tensor_type))


def node(op: str, inputs, outputs, name: str, attrs=b"") -> bytes:  # NodeProto
    return (b"".join(f_str(1, i) for i in inputs) + b"".join(f_str(2, o) for o in outputs)
            + f_str(3, name) + f_str(4, op) + attrs)


def attr_int(name: str, value: int) -> bytes:  # AttributeProto, type INT = 2
    return f_bytes(5, f_str(1, name) + f_varint(3, value) + f_varint(20, 2))


def tiny_classifier(W: np.ndarray, b: np.ndarray, size: int) -> bytes:
    """input [1,3,size,size] -> GlobalAveragePool -> Flatten -> Gemm(W [3,k], b [k]) -> logits."""
    k = W.shape[1]
    graph = (f_bytes(1, node("GlobalAveragePool", ["input"], ["pooled"], "pool"))
             + f_bytes(1, node("Flatten", ["pooled"], ["flat"], "flatten", attr_int("axis", 1)))
             + f_bytes(1, node("Gemm", ["flat", "W", "B"], ["logits"], "gemm"))
             + f_str(2, "tiny_io")
             + f_bytes(5, tensor("W", W)) + f_bytes(5, tensor("B", b))
             + f_bytes(11, value_info("input", (1, 3, size, size)))
             + f_bytes(12, value_info("logits", (1, k))))
    opset = f_str(1, "") + f_varint(2, 13)
    return f_varint(1, 7) + f_str(2, "mapmgr-tests") + f_bytes(7, graph) + f_bytes(8, opset)


# ImageNet normalisation (what SceneClassifier applies): channel value v in [0, 1] ->
MEAN = np.array([0.485, 0.456, 0.406])
STD = np.array([0.229, 0.224, 0.225])


def normalised_rgb_mean(bgr) -> np.ndarray:
    rgb = np.asarray(bgr, float)[::-1] / 255.0
    return (rgb - MEAN) / STD


# "outdoor" score = normalised blue minus normalised red; "indoor" the opposite
W_IO = np.array([[1.0, -1.0], [0.0, 0.0], [-1.0, 1.0]])  # rows: R, G, B -> (indoor, outdoor)


@pytest.fixture()
def io_model(tmp_path):
    p = tmp_path / "tiny_io.onnx"
    p.write_bytes(tiny_classifier(W_IO, np.zeros(2), 16))
    return p


def image(bgr, t=1):
    return Image("/front", t, t, "cam", np.full((48, 64, 3), bgr, np.uint8), "bgr8")


def expected_p_outdoor(bgr):
    z = normalised_rgb_mean(bgr) @ W_IO
    e = np.exp(z - z.max())
    return float(e[1] / e.sum())


def test_onnx_classifier_through_cv2_dnn(io_model):
    clf = SceneClassifier(io_model, input_size=16)
    for bgr in [(230, 190, 120), (40, 90, 160), (128, 128, 128)]:  # sky blue, brown, grey
        assert clf.p_outdoor(np.full((48, 64, 3), bgr, np.uint8)) == pytest.approx(
            expected_p_outdoor(bgr), abs=1e-4)
    chooser = ConfigChooser(ConfigChoiceConfig(config_criterion="cnn", cnn_model_path=str(io_model),
                                               cnn_input_size=16, num_depth_imgs=3))
    for k in range(3):
        chooser.update(image((230, 190, 120), k))
    assert chooser.decide(5).profile == "outdoor"
    chooser.reset()
    for k in range(3):
        chooser.update(image((40, 90, 160), k))
    assert chooser.decide(5).profile == "indoor"


def test_onnx_classifier_with_io_labels(tmp_path):
    # four classes: 0, 1 indoor; 2, 3 outdoor (Places365's IO_places365.txt format)
    W = np.array([[2.0, 0.0, -2.0, 0.0], [0.0, 0.0, 0.0, 0.0], [-2.0, 0.0, 2.0, 0.0]])
    (tmp_path / "m.onnx").write_bytes(tiny_classifier(W, np.zeros(4), 8))
    (tmp_path / "io.txt").write_text("/a/attic 1\n/b/bedroom 1\n/b/beach 2\n/f/forest 2\n")
    clf = SceneClassifier(tmp_path / "m.onnx", tmp_path / "io.txt", input_size=8)
    bgr = (230, 190, 120)
    z = normalised_rgb_mean(bgr) @ W
    p = np.exp(z - z.max())
    p /= p.sum()
    assert clf.p_outdoor(np.full((20, 20, 3), bgr, np.uint8)) == pytest.approx(p[2] + p[3], abs=1e-4)
    with pytest.raises(ModelFileError, match="cnn_io_labels_path"):
        SceneClassifier(tmp_path / "m.onnx", input_size=8).p_outdoor(np.zeros((8, 8, 3), np.uint8))


def test_missing_or_broken_model_is_a_clear_error(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        ConfigChooser(ConfigChoiceConfig(config_criterion="cnn", cnn_model_path=str(tmp_path / "no.onnx")))
    with pytest.raises(ModelFileError, match="not found"):
        ConfigChooser(ConfigChoiceConfig(config_criterion="cnn"))
    (tmp_path / "bad.onnx").write_bytes(b"not a protobuf at all")
    with pytest.raises(ModelFileError, match="cannot load"):
        SceneClassifier(tmp_path / "bad.onnx")


def scan(ranges):
    r = np.asarray(ranges, np.float32)
    inc = 2 * math.pi / len(r)
    return LaserScan("/scan", 1, 1, "laser", -math.pi, inc, r, 0.1, 100.0)


def test_range_criterion_uses_the_median_not_one_far_beam():
    room = np.full(360, 4.0)
    room[170:190] = np.inf  # an open door: 20 beams of no return
    cfg = ConfigChoiceConfig()
    assert range_statistic(scan(room), cfg) == pytest.approx(4.0)
    seed_max = ConfigChoiceConfig(range_percentile=100.0)
    assert range_statistic(scan(room), seed_max) == pytest.approx(cfg.range_cap_m)
    yard = np.full(360, np.inf)
    yard[:120] = 6.0  # a building wall on one side
    ch = ConfigChooser(cfg)
    for _ in range(5):
        ch.update(scan(yard))
    d = ch.decide(9)
    assert d.profile == "outdoor" and d.criterion == "range" and d.value == pytest.approx(30.0)
    with pytest.raises(PerceptionError):
        ConfigChooser(cfg).decide(1)


def test_each_choice_says_how_close_it_was_to_its_threshold():
    """Issue 11: an 11 m lab read 10.39 m against range_thr 9.0 was called outdoor; the choice
    reports that margin (15 %), so a user can tell a near miss from a clear call."""
    ch = ConfigChooser(ConfigChoiceConfig())
    for _ in range(5):
        ch.update(scan(np.full(360, 10.39)))
    d = ch.decide(9)
    assert d.profile == "outdoor" and d.margin == pytest.approx(1.39 / 9.0, rel=1e-3)
    ch = ConfigChooser(ConfigChoiceConfig())
    for _ in range(5):
        ch.update(scan(np.full(360, 4.5)))
    assert ch.decide(9).margin == pytest.approx(0.5, rel=1e-3)  # indoor, half-way to the threshold


def test_psnr_and_ssim_reference_is_the_median_filtered_image():
    flat = np.full((60, 80), 0.5, np.float32)
    assert psnr_db(flat, cv2.medianBlur(flat, 5)) == math.inf
    rng = np.random.default_rng(0)
    noisy = np.clip(flat + rng.normal(0, 0.05, flat.shape), 0, 1).astype(np.float32)
    p = psnr_db(noisy, cv2.medianBlur(noisy, 5))
    # MSE of Gaussian noise minus its 5x5 median: close to sigma^2 (1 + ~0.06)
    assert 24.0 < p < 27.0
    assert ssim(flat, flat) == pytest.approx(1.0)
    assert ssim(noisy, cv2.medianBlur(noisy, 5)) < 0.5


def test_depth_noise_separates_near_clean_from_far_noisy():
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:120, 0:160]
    near = (1.5 + 0.01 * xx + rng.normal(0, 0.004, xx.shape)).astype(np.float32)
    far = (7.0 + 0.02 * xx + rng.normal(0, 0.5, xx.shape)).astype(np.float32)
    far[rng.random(far.shape) < 0.3] = np.nan
    p_near, s_near = depth_noise(near)
    p_far, s_far = depth_noise(far)
    cfg = ConfigChoiceConfig()
    assert p_near > cfg.psnr_thr > p_far and s_near > cfg.ssim_thr > s_far


def test_real_indoor_depth_images_are_indoor(shared_data):
    root = shared_data / "images" / "slambook2_rgbd"
    files = [(f, 1000.0) for f in sorted(glob.glob(str(root / "ch5_rgbd" / "depth" / "*.pgm")))]
    files += [(f, 5000.0) for f in sorted(glob.glob(str(root / "ch7_pair" / "*_depth.png")))]
    assert len(files) == 7
    cfg = ConfigChoiceConfig(config_criterion="psnr")
    for crit in ("psnr", "ssim"):
        ch = ConfigChooser(ConfigChoiceConfig(config_criterion=crit))
        for f, units in files:
            raw = cv2.imread(f, cv2.IMREAD_UNCHANGED).astype(np.float32)
            depth = np.where(raw > 0, raw / units, np.nan).astype(np.float32)
            ch.update(DepthImage("/depth", 1, 1, "cam", depth))
        assert ch.decide(2).profile == "indoor", crit
    assert cfg.psnr_thr < 26.0  # every real frame measures 26-31 dB
