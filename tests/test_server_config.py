"""Server configuration: defaults, TOML/YAML files, and errors that name the bad field."""

import pytest

from motioncue.errors import ConfigError
from motioncue.server.config import ServerConfig, load_config


def test_defaults_and_round_trip():
    c = ServerConfig()
    assert c.dt == pytest.approx(0.01, abs=0)
    assert (c.mode, c.feedback, c.input.format, c.rate_hz) == ("realtime", "emulator", "native", 100.0)
    assert ServerConfig.from_dict(c.to_dict()) == c


def test_toml_and_yaml_files(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('mca = "direct"\nmode = "lockstep"\n[input]\nformat = "outsim"\nport = 0\n'
                    'lever_arm = [0.5, 0.0, -0.2]\n[safety]\nwatchdog_timeout = 0.25\n')
    c = load_config(toml)
    assert (c.mca, c.mode, c.input.format, c.input.port) == ("direct", "lockstep", "outsim", 0)
    assert c.input.lever_arm == (0.5, 0.0, -0.2)
    assert c.safety.watchdog_timeout == 0.25
    yml = tmp_path / "s.yaml"
    yml.write_text("mca: null\nrate_hz: 50.0\ninput:\n  format: bng1\nreference:\n  scale: 0.7\n")
    with pytest.raises(ConfigError) as exc:  # YAML null is not an MCA name
        load_config(yml)
    assert exc.value.field == "mca"
    yml.write_text("mca: 'null'\nrate_hz: 50.0\ninput:\n  format: bng1\nreference:\n  scale: 0.7\n")
    c = load_config(yml)
    assert (c.mca, c.rate_hz, c.input.format, c.reference.scale) == ("null", 50.0, "bng1", 0.7)


BAD = [
    ('rate_hz = -5.0', "rate_hz"),
    ('rate_hz = 5000.0', "rate_hz"),
    ('mca = "nope"', "mca"),
    ('mode = "fast"', "mode"),
    ('feedback = "imu"', "feedback"),
    ('realtime_priority = 100', "realtime_priority"),
    ('realtime_priority = true', "realtime_priority"),
    ('colour = "red"', "colour"),
    ('[input]\nformat = "gt7"', "input.format"),
    ('[input]\nport = 70000', "input.port"),
    ('[input]\nlever_arm = [1.0, 2.0]', "input.lever_arm"),
    ('[input]\nmax_angular_rate = 0.0', "input.max_angular_rate"),
    ('[input]\nspeed = 3', "input.speed"),
    ('[output]\nport = 0', "output.port"),
    ('[output]\nhost = ""', "output.host"),
    ('[control]\nenabled = "yes"', "control.enabled"),
    ('[safety]\nwatchdog_timeout = 0.0', "safety.watchdog_timeout"),
    ('[safety]\nwatchdog_timeout = 0.001', "safety.watchdog_timeout"),  # < one period at 100 Hz
    ('[safety]\nwashout_time = "long"', "safety.washout_time"),
    ('[safety]\nramp_velocity_fraction = 1.5', "safety.ramp_velocity_fraction"),
    ('[limiter]\nleg_margin = -0.01', "limiter.leg_margin"),
    ('[limiter]\nacceleration_fraction = 0.0', "limiter.acceleration_fraction"),
    ('[status]\nwindow = 3', "status.window"),
    ('[recording]\npath = "run.csv"', "recording.path"),
    ('[reference]\nscale = 3.0', "reference.scale"),
    ('[reference]\nprediction = "known"', "reference.prediction"),
    ('[reference]\nvestibular = "martian"', "reference.vestibular"),
    ('[reference]\nprediction = "trend"\ntrend_time = -1.0', "reference.trend_time"),
    ('input = 3', "input"),
]


@pytest.mark.parametrize("text, field", BAD)
def test_bad_fields_are_named(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    assert exc.value.field == field
    assert str(path) in str(exc.value)


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError) as exc:
        load_config(tmp_path / "missing.toml")
    assert exc.value.field == "config"
    bad = tmp_path / "broken.toml"
    bad.write_text("mca = \n")
    with pytest.raises(ConfigError) as exc:
        load_config(bad)
    assert exc.value.field == "config"
    other = tmp_path / "s.json"
    other.write_text("{}")
    with pytest.raises(ConfigError) as exc:
        load_config(other)
    assert exc.value.field == "config"


def test_park_leg_length_outside_the_limiter_range_is_named():
    from motioncue.server.pipeline import CueingPipeline

    cfg = ServerConfig.from_dict({"mca": "null", "safety": {"park_leg_length": 1.0}})
    with pytest.raises(ConfigError) as exc:
        CueingPipeline(cfg)
    assert exc.value.field == "safety.park_leg_length"


def test_the_documented_example_configuration_loads():
    from pathlib import Path

    from motioncue.server import load_config

    cfg = load_config(Path(__file__).resolve().parents[1] / "docs" / "server-example.toml")
    assert cfg.mca == "classical" and cfg.input.format == "outsim" and cfg.output.host == "127.0.0.1"


# ------------------------------------------------------------------ numbers written as strings
def _numeric_fields():
    """(table, field, valid value) of every numeric setting, found by introspection."""
    import dataclasses
    import typing

    tables = {"": ServerConfig}
    for f in dataclasses.fields(ServerConfig):
        if f.default_factory is not dataclasses.MISSING and dataclasses.is_dataclass(f.default_factory):
            tables[f.name] = f.default_factory
    # a valid value for the settings whose default is None
    none_values = {("safety", "park_leg_length"): 1.4, ("", "realtime_priority"): 10,
                   ("reference", "rotation_scale"): 0.4, ("output", "bits"): 12,
                   ("output", "min_count"): 0, ("output", "max_count"): 4095,
                   ("output", "stroke_min"): 1.3, ("output", "stroke_max"): 1.9}
    out = []
    for table, klass in tables.items():
        hints = typing.get_type_hints(klass)
        for f in dataclasses.fields(klass):
            hint = hints[f.name]
            args = set(typing.get_args(hint)) | {hint}
            if typing.get_origin(hint) is tuple or not args & {float, int}:
                continue  # vectors (lever_arm) are read element by element; see below
            value = f.default if f.default is not dataclasses.MISSING else None
            if value is None:
                value = none_values[(table, f.name)]
            if isinstance(value, bool):
                continue
            out.append((table, f.name, value))
    return out


NUMERIC = _numeric_fields()


def test_the_introspection_finds_the_safety_numbers():
    names = {(t, n) for t, n, _ in NUMERIC}
    assert {("safety", "washout_time"), ("safety", "estop_deceleration_fraction"),
            ("safety", "estop_park_velocity_fraction"), ("safety", "crossfade_time"),
            ("", "rate_hz"), ("input", "port"), ("reference", "scale")} <= names


def _yaml_number(value) -> str:
    # no decimal point: PyYAML (YAML 1.1) reads "3e0" as a *string*, the trap of an unquoted exponent
    mantissa, exp = f"{float(value):e}".split("e")
    digits = mantissa.replace(".", "").rstrip("0") or "0"
    return f"{digits}e{int(exp) - (len(digits) - 1) if '.' in mantissa else int(exp)}"


@pytest.mark.parametrize("fmt", ["toml", "yaml"])
@pytest.mark.parametrize("table, name, value", NUMERIC, ids=[f"{t or 'top'}.{n}" for t, n, _ in NUMERIC])
def test_every_numeric_setting_given_as_a_string_is_converted_or_refused(tmp_path, fmt, table, name, value):
    text = _yaml_number(value) if fmt == "yaml" else str(value)
    assert float(text) == pytest.approx(value, rel=1e-12, abs=0)
    if fmt == "toml":
        line = f'{name} = "{text}"\n'
        body = line if not table else f"[{table}]\n{line}"
    else:
        body = f"{name}: {text}\n" if not table else f"{table}:\n  {name}: {text}\n"
    path = tmp_path / f"s.{fmt}"
    path.write_text(body)
    try:
        cfg = load_config(path)
    except ConfigError as exc:  # refused at load, naming the field: fine
        assert exc.value is not None and exc.field == (f"{table}.{name}" if table else name)
        return
    got = getattr(getattr(cfg, table) if table else cfg, name)
    # converted: the stored value is a number, not the string
    assert type(got) in (float, int), f"{table}.{name} kept {got!r}"
    assert got == pytest.approx(value, rel=1e-12, abs=0)
    # and nothing of it survives as a string in the round trip
    assert ServerConfig.from_dict(cfg.to_dict()) == cfg


STRINGY_SAFETY = {"washout_time": "1.0", "crossfade_time": "0.5", "estop_deceleration_fraction": "1.0",
                  "estop_park_velocity_fraction": "0.5", "watchdog_timeout": "0.05", "min_ramp_time": "0.5",
                  "ramp_velocity_fraction": "1.0", "ramp_acceleration_fraction": "1.0"}


def _run_safety_paths(cfg):
    """Start, cue, lose telemetry (washout), resume (cross-fade), e-stop, park; the outputs."""
    import numpy as np

    from motioncue.server.packets import Control, encode_native
    from motioncue.server.pipeline import CueingPipeline, Phase

    pipe = CueingPipeline(cfg)
    now, dt, seq, out, phases = 0.0, cfg.dt, 0, [], set()

    def tick(n, feed):
        nonlocal now, seq
        for _ in range(n):
            if feed:
                pipe.feed(encode_native(seq, now, [0.5, 1.0, -9.81], [0.0, 0.0, 0.1]), now)
                seq += 1
            out.append(pipe.tick(now))
            phases.add(out[-1].phase)
            now += dt

    tick(200, False)                  # start ramp to WAITING
    tick(100, True)                   # cueing
    tick(30, False)                   # telemetry lost: washout
    tick(100, True)                   # back: cross-fade
    pipe.request(Control.ESTOP)
    tick(600, True)                   # braking and the park ramp
    assert {Phase.RUNNING, Phase.WASHOUT, Phase.RESUMING, Phase.ESTOP_BRAKING, Phase.ESTOP_PARKING,
            Phase.PARKED} <= phases
    assert pipe.phase is Phase.PARKED
    return np.array([o.legs for o in out])


@pytest.mark.parametrize("fmt", ["toml", "yaml"])
def test_string_numbers_never_crash_the_washout_crossfade_and_estop(tmp_path, fmt):
    import numpy as np

    if fmt == "toml":
        body = 'mca = "classical"\nmode = "lockstep"\n[safety]\n' + "".join(
            f'{k} = "{v}"\n' for k, v in STRINGY_SAFETY.items())
    else:  # unquoted exponents without a decimal point are strings to PyYAML
        body = "mca: classical\nmode: lockstep\nsafety:\n" + "".join(
            f"  {k}: {_yaml_number(float(v))}\n" for k, v in STRINGY_SAFETY.items())
    path = tmp_path / f"s.{fmt}"
    path.write_text(body)
    legs = _run_safety_paths(load_config(path))
    numeric = ServerConfig.from_dict({"mca": "classical", "mode": "lockstep",
                                      "safety": {k: float(v) for k, v in STRINGY_SAFETY.items()}})
    # the same run as with the numbers written as numbers, bit for bit
    np.testing.assert_allclose(legs, _run_safety_paths(numeric), rtol=0, atol=0)


def test_a_vector_given_as_strings_is_stored_as_floats(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("input:\n  lever_arm: [5e-1, '0', -2e-1]\n")
    arm = load_config(path).input.lever_arm
    assert arm == (0.5, 0.0, -0.2) and all(type(x) is float for x in arm)


# ------------------------------------------------------------------ settings that disable safety
UNSAFE = [
    ({"safety": {"watchdog_timeout": 1e6}}, "safety.watchdog_timeout"),
    ({"safety": {"washout_time": 1e6}}, "safety.washout_time"),
    ({"safety": {"min_ramp_time": 1e6}}, "safety.min_ramp_time"),
    ({"safety": {"estop_deceleration_fraction": 0.01}}, "safety.estop_deceleration_fraction"),
    ({"control": {"enabled": False}, "status": {"http": False}}, "control.enabled"),
]


@pytest.mark.parametrize("data, field", UNSAFE, ids=[f for _, f in UNSAFE])
def test_settings_that_disable_safety_are_refused_unless_allow_unsafe(data, field):
    with pytest.raises(ConfigError) as exc:
        ServerConfig.from_dict(data)
    assert exc.value.field == field and "allow_unsafe" in exc.value.expected
    cfg = ServerConfig.from_dict({**data, "allow_unsafe": True})
    assert cfg.allow_unsafe is True
    assert [f for f, _ in cfg.unsafe_settings()] == [field]


def test_the_safety_bounds_themselves_are_allowed():
    from motioncue.server.config import SAFE_LIMITS

    cfg = ServerConfig.from_dict({"safety": {k: v for k, v in SAFE_LIMITS.items()
                                             if k != "estop_deceleration_fraction"}})
    assert cfg.unsafe_settings() == [] and ServerConfig().unsafe_settings() == []


def test_ipv6_and_bad_hosts_are_refused_clearly():
    for table in ("input", "control", "output"):
        with pytest.raises(ConfigError) as exc:
            ServerConfig.from_dict({table: {"host": "::1"}})
        assert exc.value.field == f"{table}.host" and "IPv6" in exc.value.expected


def test_unknown_mca_options_are_refused_at_load_naming_the_allowed_keys():
    with pytest.raises(ConfigError) as exc:
        ServerConfig.from_dict({"mca": "classical", "mca_options": {"horizn": 5}})
    assert exc.value.field == "mca_options.horizn" and "tune" in exc.value.expected
    with pytest.raises(ConfigError) as exc:
        ServerConfig.from_dict({"mca": "null", "mca_options": {"horizon": 5}})
    assert exc.value.field == "mca_options.horizon" and "none" in exc.value.expected
    cfg = ServerConfig.from_dict({"mca": "lmpc", "mca_options": {"horizon": 20}})
    assert cfg.mca_options == {"horizon": 20}
    # an option the builder reads from the MCA's own config class is known too
    ServerConfig.from_dict({"mca": "classical", "mca_options": {"tune": False}})


def test_the_trend_prediction_is_accepted_live(tmp_path):
    """Causal, so a live server may run it (the known one stays refused, above)."""
    path = tmp_path / "trend.toml"
    path.write_text('[reference]\nprediction = "trend"\ntrend_time = 0.3\n')
    c = load_config(path)
    assert c.reference.prediction == "trend" and c.reference.trend_time == 0.3


def test_mca_options_reach_nested_config_fields_as_dotted_keys_or_tables(tmp_path):
    """A field of a nested config (the LMPC's weights here) is set either with a dotted key
    or with a table under [mca_options]; the table is read as the dotted keys."""
    dotted = tmp_path / "dotted.toml"
    dotted.write_text('mca = "lmpc"\n[mca_options]\n"weights.terminal" = 2.5\nhorizon = 20\n')
    table = tmp_path / "table.toml"
    table.write_text('mca = "lmpc"\n[mca_options]\nhorizon = 20\n[mca_options.weights]\nterminal = 2.5\n')
    assert load_config(dotted).mca_options == {"weights.terminal": 2.5, "horizon": 20}
    assert load_config(table).mca_options == {"horizon": 20, "weights.terminal": 2.5}
    # what was accepted builds: the field is set, the rest is make("lmpc")'s
    from motioncue.cueing import make
    from motioncue.server.pipeline import build_mca

    cfg = load_config(table)
    mca = build_mca(cfg, None)
    assert mca.config.weights.terminal == pytest.approx(2.5, rel=1e-12)
    assert mca.config.horizon_steps == 20
    base = make("lmpc", dt=cfg.dt, horizon=20).config.weights
    assert {k: v for k, v in vars(mca.config.weights).items() if k != "terminal"} == \
        {k: v for k, v in vars(base).items() if k != "terminal"}


@pytest.mark.parametrize("options, field", [
    ({"weights.legz": 1.0}, "mca_options.weights.legz"),
    ({"weights": {"legz": 1.0}}, "mca_options.weights.legz"),
    ({"horizon.steps": 3}, "mca_options.horizon"),
    ({"weightz.terminal": 1.0}, "mca_options.weightz.terminal"),
])
def test_a_bad_nested_mca_option_is_refused_at_load(options, field):
    with pytest.raises(ConfigError) as exc:
        ServerConfig.from_dict({"mca": "lmpc", "mca_options": options})
    assert exc.value.field == field, exc.value
    assert "\n" not in str(exc.value)
