"""Issue 16, item 2: the signed axis map, per-axis gain and clip limit of the telemetry
(``input.axis_map``, ``axis_gain``, ``axis_limit``; ``serve --axis-map`` ...), with hand-derived
values."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from motioncue.errors import ConfigError
from motioncue.server.config import InputConfig, ServerConfig, load_config
from motioncue.server.formats import make_adapter
from motioncue.server.packets import AxisMap, encode_native

G = 9.81
F = (1.0, 2.0, -G + 0.5)          # 1 m/s^2 forward, 2 right, 0.5 up-ward deviation of heave
W = (0.1, 0.2, 0.3)


def decode(seq=0, f=F, w=W, **inp):
    adapter = make_adapter(InputConfig(**inp))
    return adapter.decode(encode_native(seq, 0.01 * seq, f, w), 0.0)


def test_default_is_the_identity_and_skipped():
    assert InputConfig().axes().identity
    assert make_adapter(InputConfig()).axes is None
    s = decode()
    assert tuple(s.f) == F and tuple(s.omega) == W      # bit for bit


def test_signed_map_moves_and_flips_channels_about_rest():
    # x takes -y, y takes x: (1, 2, 0.5) deviation -> (-2, 1, 0.5)
    s = decode(axis_map="x=-y,y=x")
    np.testing.assert_allclose(s.f, (-2.0, 1.0, -G + 0.5), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.omega, W, rtol=0, atol=0)
    s = decode(axis_map="roll=pitch, pitch=roll, yaw=-yaw")
    np.testing.assert_allclose(s.omega, (0.2, 0.1, -0.3), rtol=0, atol=1e-15)
    # z flipped: the heave deviation changes sign, gravity still points down
    s = decode(axis_map={"z": "-z"})
    np.testing.assert_allclose(s.f, (1.0, 2.0, -G - 0.5), rtol=0, atol=1e-12)


def test_gain_scales_the_deviation_from_rest_and_the_limit_clips_it():
    s = decode(axis_gain="y=0.5,z=2,yaw=2")
    np.testing.assert_allclose(s.f, (1.0, 1.0, -G + 1.0), rtol=0, atol=1e-12)   # gravity unscaled
    np.testing.assert_allclose(s.omega, (0.1, 0.2, 0.6), rtol=0, atol=1e-15)
    s = decode(axis_limit={"y": 1.5, "yaw": 0.25})
    np.testing.assert_allclose(s.f, (1.0, 1.5, -G + 0.5), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.omega, (0.1, 0.2, 0.25), rtol=0, atol=1e-15)
    s = decode(f=(1.0, -2.0, -G + 0.5), w=(0.1, 0.2, -0.3), axis_limit=[None, 1.5, None, None, None, 0.25])
    np.testing.assert_allclose(s.f, (1.0, -1.5, -G + 0.5), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.omega, (0.1, 0.2, -0.25), rtol=0, atol=1e-15)
    # the order: map, then gain, then limit (y = 0.5 * x_in = 0.5, clipped to 0.4)
    s = decode(axis_map="x=y,y=x", axis_gain="y=0.5", axis_limit="y=0.4")
    np.testing.assert_allclose(s.f[:2], (2.0, 0.4), rtol=0, atol=1e-12)


def test_lever_arm_acts_in_the_mapped_frame():
    # a sender that puts the yaw rate on the roll channel; mapped back, the eye 1 m ahead of
    # the reference point feels the centripetal -r^2 along x (f_eye = f + w x (w x r))
    r = 0.5
    adapter = make_adapter(InputConfig(axis_map="roll=yaw,yaw=roll", lever_arm=(1.0, 0.0, 0.0)))
    for k in range(2):
        s = adapter.decode(encode_native(k, 0.01 * k, (0.0, 0.0, -G), (r, 0.0, 0.0)), 0.0)
    np.testing.assert_allclose(s.omega, (0.0, 0.0, r), rtol=0, atol=0)
    np.testing.assert_allclose(s.f, (-r * r, 0.0, -G), rtol=0, atol=1e-12)


def test_angular_acceleration_is_mapped_like_the_rates():
    m = AxisMap(source=("+x", "+y", "+z", "-yaw", "+pitch", "+roll"))
    f, w, a = m.remap((0.0, 0.0, -G), (1.0, 2.0, 3.0), (10.0, 20.0, 30.0), G)
    np.testing.assert_allclose(w, (-3.0, 2.0, 1.0), rtol=0, atol=0)
    np.testing.assert_allclose(a, (-30.0, 20.0, 10.0), rtol=0, atol=0)
    np.testing.assert_allclose(f, (0.0, 0.0, -G), rtol=0, atol=0)


@pytest.mark.parametrize("key, value, field, words", [
    ("axis_map", "x=-y", "input.axis_map", "permutation"),
    ("axis_map", "x=roll", "input.axis_map", "forces mapped from forces"),
    ("axis_map", "surge=x", "input.axis_map", "channels named"),
    ("axis_map", "x=y,x=z", "input.axis_map", "each channel once"),
    ("axis_map", 3, "input.axis_map", "a table"),
    ("axis_gain", "yaw=11", "input.axis_gain.yaw", "[0, 10]"),
    ("axis_gain", "yaw=-1", "input.axis_gain.yaw", "[0, 10]"),
    ("axis_gain", {"x": "fast"}, "input.axis_gain.x", "finite number"),
    ("axis_limit", "x=0", "input.axis_limit.x", "> 0"),
    ("axis_limit", [1, 2, 3], "input.axis_limit", "list of six"),
])
def test_bad_values_are_refused_at_load_naming_field_and_value(key, value, field, words):
    with pytest.raises(ConfigError) as info:
        ServerConfig.from_dict({"input": {key: value}}, source="serve.toml")
    msg = str(info.value)
    assert info.value.field == field and words in msg and "serve.toml" in msg


def test_toml_file_and_round_trip(tmp_path):
    path = tmp_path / "serve.toml"
    path.write_text('[input]\nformat = "bng1"\naxis_map = "yaw = -yaw, f_x = x"\n'
                    'axis_gain = { omega_z = 0.5 }\naxis_limit = [6, 6, 4, "none", "none", 1.0]\n')
    cfg = load_config(path)
    assert cfg.input.axis_map == ("+x", "+y", "+z", "+roll", "+pitch", "-yaw")
    assert cfg.input.axis_gain == (1.0, 1.0, 1.0, 1.0, 1.0, 0.5)
    assert cfg.input.axis_limit == (6.0, 6.0, 4.0, None, None, 1.0)
    again = ServerConfig.from_dict(cfg.to_dict())
    assert again.input == cfg.input


def test_serve_flag_is_checked_before_the_server_starts():
    out = subprocess.run([sys.executable, "-m", "motioncue.cli", "serve", "--input", "native:0",
                          "--axis-map", "x=roll"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "input.axis_map" in out.stderr and "x=roll" in out.stderr
    assert "Traceback" not in out.stderr
