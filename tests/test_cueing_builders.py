"""MCA builders of motioncue.cueing.make: named NMPC weight presets."""

import pytest


def test_nmpc_weight_presets():
    from motioncue.cueing.builders import TUNED_PERCEIVED_RATE_WEIGHT, nmpc_weights
    from motioncue.cueing.nmpc import CostWeights
    from motioncue.errors import ConfigError

    assert nmpc_weights("table2") == CostWeights()  # the thesis' Table 2 stays the config default
    assert nmpc_weights("tuned").perceived_rate == (TUNED_PERCEIVED_RATE_WEIGHT,) * 3
    assert nmpc_weights("tuned").perceived_force == CostWeights().perceived_force
    with pytest.raises(ConfigError, match="nmpc weights"):
        nmpc_weights("heavy")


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
