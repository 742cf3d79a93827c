"""The presets shipped with the package (``motioncue/data/presets``): each records how
``motioncue tune`` made it, the builders apply it on the platform it was tuned on only, and a
field the caller sets wins over it."""

import pytest

from motioncue import scenarios
from motioncue.cueing import make, shipped
from motioncue.cueing.nmpc import CostWeights, presets
from motioncue.platform import StewartPlatform


def _nmpc_config(platform, **options):
    # the IPOPT backend on a one-node horizon builds no acados code: the config is enough
    return make("nmpc", platform=platform, dt=0.01, solver="ipopt", horizon=1, **options).config


def test_every_shipped_preset_records_how_it_was_made():
    names = shipped.shipped_names()
    assert {"nmpc", "classical"} <= set(names)
    for mca in names:
        rec = shipped.record(mca)
        assert rec["trials"] >= 1 and rec["complete"] >= 1 and rec["platform"] == "davsi"
        train, test = set(rec["train"]), set(rec["test"])
        assert train and test and not train & test
        # chosen without the lap and at least two more built-in scenarios, and held out on them
        unseen = set(scenarios.names()) - train
        assert "lap" in unseen and len(unseen - {"lap"}) >= 2 and "lap" in test
        # better than the preset it started from on the drives it was chosen on and on the others
        assert rec["score"] < rec["base_score"] and rec["test_score"] < rec["base_test_score"]


def test_the_shipped_preset_applies_only_on_its_platform():
    davsi, home = StewartPlatform.preset("davsi"), StewartPlatform.preset("home150")
    assert _nmpc_config(davsi).weights != presets.default_weights()
    assert _nmpc_config(home).weights == presets.default_weights()
    assert _nmpc_config(davsi, shipped=False).weights == presets.default_weights()


def test_the_shipped_classical_preset_is_the_tuned_file_over_the_davsi_preset():
    import tomllib
    from importlib import resources

    from motioncue.cueing.washout.classical import ClassicalConfig

    davsi, home = StewartPlatform.preset("davsi"), StewartPlatform.preset("home150")
    # read here with tomllib, not through the package's reader
    text = resources.files("motioncue").joinpath("data", "presets", "classical.toml").read_text()
    fields = tomllib.loads(text)["params"]
    got = make("classical", platform=davsi, dt=0.01).config
    base = ClassicalConfig.preset("davsi", dt=0.01)
    assert got.gain == pytest.approx(fields["gain"], rel=0, abs=0)
    for name in ("hp_frequency", "washout_frequency", "rot_frequency", "max_tilt"):
        assert getattr(got, name) == pytest.approx(tuple(fields[name]), rel=0, abs=0), name
    # everything the tune did not search is the davsi preset's
    assert got.hp_damping == base.hp_damping and got.tilt_lowpass == base.tilt_lowpass
    assert make("classical", platform=davsi, dt=0.01, shipped=False).config == base
    # on another platform the washout's gains do not carry over
    assert make("classical", platform=home, dt=0.01).config == base
    # a field the caller sets wins
    assert make("classical", platform=davsi, dt=0.01, gain=0.3).config.gain == 0.3


def test_a_field_the_caller_sets_wins_over_the_shipped_one():
    davsi = StewartPlatform.preset("davsi")
    mine = CostWeights(perceived_rate=(0.5, 0.5, 0.5))
    assert _nmpc_config(davsi, weights=mine).weights == mine
    # the horizon and the integrator are the hand-written preset's; the tune did not search them
    assert _nmpc_config(davsi).integrator == presets.default_integrator()


@pytest.mark.parametrize("mca", ["optimal", "adaptive", "lmpc"])   # classical: tested above
def test_mcas_without_a_shipped_preset_are_unchanged(mca):
    if mca in shipped.shipped_names():
        pytest.skip(f"{mca} has a shipped preset")
    assert shipped.params(mca) == {} and not shipped.applies_to(mca, StewartPlatform.preset("davsi"))
