"""Workspace: single-axis excursions vs docs/platforms.md and Table 3, reachability, leg demand."""

from __future__ import annotations

import numpy as np
import pytest

from motioncue.errors import WorkspaceError
from motioncue.platform import AXES, StewartPlatform
from motioncue.platform.workspace import leg_demand, single_axis_excursions

# docs/platforms.md, "The davsi preset": computed single-axis excursions [m, deg]
DESIGN = {
    "surge": (-0.508, 0.562), "sway": (-0.486, 0.486), "heave": (-0.444, 0.423),
    "roll": (-24.26, 24.26), "pitch": (-27.78, 23.54), "yaw": (-26.39, 26.39),
}
# thesis Table 3 excursions [m, deg], typed from the seed text
TABLE3 = {
    "surge": (-0.51, 0.63), "sway": (-0.51, 0.51), "heave": (-0.42, 0.42),
    "roll": (-24.3, 24.3), "pitch": (-25.4, 28.4), "yaw": (-25.0, 25.0),
}


@pytest.fixture(scope="module")
def p() -> StewartPlatform:
    return StewartPlatform.preset("davsi")


@pytest.fixture(scope="module")
def table(p):
    return p.excursions()


def _si(axis: str, value: float) -> float:
    return np.deg2rad(value) if axis in AXES[3:] else value


def test_excursions_match_design(table):
    for axis, (lo, hi) in DESIGN.items():
        e = table[axis]
        atol = np.deg2rad(0.05) if e.rotational else 2e-3
        np.testing.assert_allclose([e.minimum, e.maximum], [_si(axis, lo), _si(axis, hi)],
                                   rtol=0, atol=atol, err_msg=axis)


def test_excursion_ranges_within_15_percent_of_table3(p, table):
    text = table.format(p.limits.reference)
    print("\n" + text)
    # the limiting actuators are named 1-6, as the plots name them
    e = table["surge"]
    assert f"actuator {e.minimum_leg + 1} {e.minimum_bound}" in text and "leg 0" not in text
    for axis, (lo, hi) in TABLE3.items():
        want = _si(axis, hi) - _si(axis, lo)
        np.testing.assert_allclose(table[axis].range, want, rtol=0.15,
                                   err_msg=f"{axis}\n{text}")
    # docs/platforms.md's tighter claim: within 7 %
    for axis, (lo, hi) in TABLE3.items():
        want = _si(axis, hi) - _si(axis, lo)
        np.testing.assert_allclose(table[axis].range, want, rtol=0.07,
                                   err_msg=f"{axis}\n{text}")


def test_limiting_leg_sits_on_its_bound(p, table):
    g = p.geometry
    for k, e in enumerate(table):
        for value, leg, bound in ((e.minimum, e.minimum_leg, e.minimum_bound),
                                  (e.maximum, e.maximum_leg, e.maximum_bound)):
            pose = np.zeros(6)
            pose[k] = value
            l = p.leg_lengths(pose)
            np.testing.assert_allclose(l[leg], getattr(g, bound), rtol=0, atol=1e-9,
                                       err_msg=f"{e.axis} {value}")
            assert np.all(l >= g.leg_min - 1e-9) and np.all(l <= g.leg_max + 1e-9)
            # just beyond the limit the pose is out of reach, just inside it is reachable
            step = np.sign(value) * 1e-6
            out, inside = pose.copy(), pose.copy()
            out[k] += step
            inside[k] -= step
            assert not p.is_reachable(out) and p.is_reachable(inside)


def test_mirror_symmetric_axes(table):
    # the layout is symmetric about the x-z plane: sway, roll and yaw are symmetric ranges
    for axis in ("sway", "roll", "yaw"):
        e = table[axis]
        np.testing.assert_allclose(-e.minimum, e.maximum, rtol=1e-9, err_msg=axis)


def test_is_reachable_batch_and_margin(p, table):
    poses = np.zeros((3, 2, 6))
    poses[0, 0, 0] = 0.9 * table["surge"].maximum
    poses[1, 1, 4] = 1.1 * table["pitch"].minimum
    reach = p.is_reachable(poses)
    assert reach.shape == (3, 2)
    assert reach.tolist() == [[True, True], [True, False], [True, True]]
    # a margin of 0.1 m excludes the pose at 90 % of the surge range (legs within 0.1 m)
    assert not p.is_reachable(poses[0, 0], margin=0.1)


def test_check_reachable_names_the_leg(p, table):
    pose = np.zeros(6)
    pose[0] = table["surge"].maximum + 0.01
    leg = table["surge"].maximum_leg
    with pytest.raises(WorkspaceError, match=rf"actuator {leg + 1} length"):
        p.check_reachable(pose)
    p.check_reachable(np.zeros(6))
    batch = np.zeros((4, 6))
    batch[2] = pose
    with pytest.raises(WorkspaceError, match=rf"pose \(2,\): actuator {leg + 1}"):
        p.check_reachable(batch)


def test_free_function_matches_cached(p, table):
    again = single_axis_excursions(p.geometry)
    np.testing.assert_allclose(again.minimum, table.minimum, rtol=0, atol=1e-12)
    np.testing.assert_allclose(again.maximum, table.maximum, rtol=0, atol=1e-12)
    assert set(table.as_dict()) == set(AXES)


def test_preset_leg_limits_are_table3_demand_rounded_up(p, table):
    """The file's leg speed / acceleration are leg_demand(Table 3) rounded up (see davsi.toml)."""
    ref = p.limits.reference
    speed, accel = leg_demand(p.geometry, ref.velocity_max, ref.acceleration_max, table)
    lim = p.limits
    assert speed <= lim.leg_velocity_max < speed + 0.01
    assert accel <= lim.leg_acceleration_max < accel + 0.1
    # hand check at neutral: heave at 0.61 m/s moves every leg at 0.61 * 1.182 / 1.582 m/s
    rate = p.leg_rates(np.zeros(6), [0, 0, 0.61, 0, 0, 0])
    np.testing.assert_allclose(np.abs(rate), 0.61 * 1.182 / p.neutral_legs[0], rtol=1e-12)
