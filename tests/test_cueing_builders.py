"""MCA builders of motioncue.cueing.make: named NMPC weight presets."""

import pytest

from motioncue.cueing import make
from motioncue.errors import ConfigError


def test_nmpc_weight_presets():
    from motioncue.cueing.builders import (TUNED_PERCEIVED_RATE_WEIGHT, nmpc_adaptive,
                                           nmpc_weights)
    from motioncue.cueing.nmpc import AdaptiveWeights, CostWeights
    from motioncue.cueing.nmpc import presets
    from motioncue.errors import ConfigError

    assert nmpc_weights("table2") == CostWeights()  # the thesis' Table 2 stays the config default
    assert nmpc_adaptive("table2") == AdaptiveWeights()
    assert nmpc_weights("tuned").perceived_rate == tuple(TUNED_PERCEIVED_RATE_WEIGHT)
    assert nmpc_weights("tuned").perceived_force == CostWeights().perceived_force
    assert nmpc_adaptive("tuned").velocity_neutral == presets.VELOCITY_NEUTRAL
    # the preset records disjoint training and held-out drives
    assert not set(presets.TRAINING) & set(presets.HELD_OUT)
    with pytest.raises(ConfigError, match="nmpc weights"):
        nmpc_weights("heavy")


def test_make_nmpc_defaults_use_the_shipped_preset_and_table2_its_own(monkeypatch):
    import motioncue.cueing.nmpc as nmpc_pkg
    from motioncue.cueing import make
    from motioncue.cueing.nmpc import AdaptiveWeights, CostWeights, presets

    built = []
    monkeypatch.setattr(nmpc_pkg, "NonlinearMPC",
                        lambda cfg, platform=None: built.append(cfg) or cfg)
    make("nmpc")
    make("nmpc", weights="table2")
    make("nmpc", adaptive=AdaptiveWeights(mode="constant"))
    make("nmpc", shipped=False)
    # the default is the shipped preset (read here with tomllib, not through the package's
    # reader) over the hand-written one; shipped=False is the hand-written one
    import tomllib
    from dataclasses import replace
    from importlib import resources

    path = resources.files("motioncue").joinpath("data", "presets", "nmpc.toml")
    params = tomllib.loads(path.read_text())["params"]
    tuple_fields = {k: tuple(v) if isinstance(v, list) else v for k, v in params["weights"].items()}
    assert built[0].weights == replace(presets.default_weights(), **tuple_fields)
    assert built[0].adaptive == replace(presets.default_adaptive(), **params["adaptive"])
    assert built[0].weights != presets.default_weights()
    assert built[3].weights == presets.default_weights()
    assert built[3].adaptive == presets.default_adaptive()
    assert built[1].weights == CostWeights() and built[1].adaptive == AdaptiveWeights()
    assert built[2].adaptive == AdaptiveWeights(mode="constant")     # an explicit one wins
    assert built[0].constraints.rotation_excess   # the Table 1 bound beyond the vehicle


def test_nmpc_feedback_option_reaches_the_solver_options(monkeypatch):
    import motioncue.cueing.nmpc as nmpc_pkg
    from motioncue.cueing import make
    from motioncue.errors import ConfigError

    built = []
    monkeypatch.setattr(nmpc_pkg, "NonlinearMPC",
                        lambda cfg, platform=None: built.append(cfg) or cfg)
    make("nmpc", feedback="qp")
    make("nmpc")
    assert [c.solver.feedback for c in built] == ["qp", "advanced_step"]
    with pytest.raises(ConfigError, match="solver.feedback"):
        make("nmpc", feedback="sensitivity")


@pytest.mark.parametrize("mca, options, field", [
    ("nmpc", {"horizon": 10**6}, "horizon"),
    ("nmpc", {"horizon": 0}, "horizon"),
    ("nmpc", {"time_steps": (0.01,) * 1001}, "time_steps"),
    ("lmpc", {"horizon": 10**6}, "lmpc.horizon_steps"),
])
def test_a_horizon_no_real_time_mca_can_solve_is_refused_before_anything_is_built(mca, options, field):
    """A careless 10**6 once took all 23 GB of the machine building the NMPC's problem."""
    with pytest.raises(ConfigError) as exc:
        make(mca, solver="ipopt", **options) if mca == "nmpc" else make(mca, **options)
    assert exc.value.field == field, exc.value
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("margin", [0.3, 0.5])
def test_a_leg_margin_that_leaves_no_stroke_around_neutral_is_refused(margin):
    """The DAVSI's legs run 1.297-1.937 m: a margin this wide puts the neutral legs outside
    the planned range, which the soft leg rows would only pay for."""
    with pytest.raises(ConfigError) as exc:
        make("nmpc", solver="ipopt", **{"constraints.leg_margin": margin})
    assert exc.value.field == "constraints.leg_margin" and "neutral" in exc.value.expected
