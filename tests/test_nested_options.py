"""Fields of nested configs from a preset file, ``make(**{"a.b": v})`` and ``--mca-opt a.b=v``,
and None spelled ``"none"`` where TOML has no null."""

from __future__ import annotations

import argparse

import pytest

from motioncue.cueing import make
from motioncue.cueing.nmpc import Constraints, NMPCConfig
from motioncue.cueing.preset_files import apply_params, read_preset, write_preset
from motioncue.errors import ConfigError


def test_a_preset_switches_off_an_optional_constraint_with_none(tmp_path):
    """``perceived_yaw = "none"`` is None; before, the string reached Constraints and was refused."""
    path = tmp_path / "n.toml"
    path.write_text('mca = "nmpc"\n[params.constraints]\nperceived_yaw = "none"\n'
                    'yaw_ceiling = "None"\n')
    cfg = apply_params(NMPCConfig(), read_preset(path)["params"], source=str(path))
    assert cfg.constraints.perceived_yaw is None and cfg.constraints.yaw_ceiling is None
    # the fields the file does not name keep their defaults
    assert cfg.constraints.rotation_ceiling == Constraints().rotation_ceiling


def test_none_round_trips_through_a_written_preset(tmp_path):
    """A written preset keeps a None: before, None fields were left out of the file and read
    back as the default (0.85), so a band switched off came back on."""
    off = Constraints(perceived_yaw=None, rotation_ceiling=None)
    path = write_preset(tmp_path / "w.toml", "nmpc", {"constraints": off})
    assert 'perceived_yaw = "none"' in path.read_text()
    back = apply_params(NMPCConfig(), read_preset(path)["params"])
    assert back.constraints == off


def test_none_for_a_field_that_cannot_be_none_names_the_field(tmp_path):
    path = tmp_path / "b.toml"
    path.write_text('mca = "nmpc"\n[params.constraints]\nslack_l1 = "none"\n')
    with pytest.raises(ConfigError, match="slack_l1"):
        apply_params(NMPCConfig(), read_preset(path)["params"], source=str(path))


def test_make_takes_a_dotted_option_for_a_nested_field():
    mca = make("nmpc", solver="ipopt", **{"constraints.perceived_yaw": None,
                                          "solver.qp_tol": 1e-3})
    assert mca.config.constraints.perceived_yaw is None
    assert mca.config.solver.qp_tol == pytest.approx(1e-3, rel=1e-12)
    assert mca.model.perceived_rows == {}
    # every other field is what make("nmpc") gives: the shipped preset's weights among them
    assert mca.config.weights == make("nmpc", solver="ipopt").config.weights


@pytest.mark.parametrize("options, field", [
    ({"constraints.perceived_yawx": 0.5}, "nmpc.constraints.perceived_yawx"),
    ({"constraints.perceived_yaw": -1.0}, "constraints.perceived_yaw"),
    ({"horizon.steps": 3}, "nmpc.horizon"),
    ({"constraints.accel.x": 1.0}, "constraints.accel"),
    ({"weigths.legs": 1.0}, "nmpc.weigths"),
])
def test_a_bad_dotted_option_is_refused_naming_it(options, field):
    with pytest.raises(ConfigError) as exc:
        make("nmpc", solver="ipopt", **options)
    assert field in str(exc.value) and "\n" not in str(exc.value)


def test_mca_opt_sends_a_dotted_key_to_the_mca_whose_config_has_it():
    from motioncue.cli import _mca_options

    args = argparse.Namespace(mca_opt=["constraints.perceived_yaw=none", "nmpc.solver.qp_cond_n=25",
                                       "gain=0.5"])
    assert _mca_options(args, ["classical", "nmpc"]) == {
        "classical": {"gain": 0.5},
        "nmpc": {"constraints.perceived_yaw": None, "solver.qp_cond_n": 25}}


def test_mca_opt_with_an_mca_that_is_not_compared_is_refused():
    from motioncue.cli import _mca_options

    with pytest.raises(ConfigError, match="MCA.KEY with MCA one of classical, nmpc"):
        _mca_options(argparse.Namespace(mca_opt=["lmpc.horizon=5"]), ["classical", "nmpc"])
