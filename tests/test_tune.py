"""`motioncue tune`: search spaces, the objective, the seeded study (rerun, resume, Dask), presets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncue.errors import ConfigError
from motioncue.scenarios import Scenario, write_recording
from motioncue.tune import ObjectiveWeights, Param, SearchSpace, TuneProblem, run_tune, search_space
from motioncue.tune.objective import build_mca, drive_score, prepare
from motioncue.vestibular import THRESHOLDS

DT = 0.02
#: The classical washout made transparent in yaw (rotational break frequency 0.05 rad/s, far
#: below the drive's 3.1 rad/s) with its yaw channel gain halved: the gain that tracks the
#: perceived yaw best is then about 2, not 1.
YAW_OPTIONS = {"rot_frequency": (0.05, 0.05, 0.05), "rotational_gain": (1.0, 1.0, 0.5)}
YAW_ONLY = ObjectiveWeights(channels=(0.0, 0.0, 0.0, 0.0, 0.0, 1.0), false_cue=0.0)


@pytest.fixture(scope="module")
def yaw_drive(tmp_path_factory):
    """A 2 s yaw oscillation (0.3 rad/s at 0.5 Hz), no translation, as a recording file."""
    t = np.arange(0.0, 2.0 + DT / 2, DT)
    f = np.tile([0.0, 0.0, -9.81], (len(t), 1))
    omega = np.zeros((len(t), 3))
    omega[:, 2] = 0.3 * np.sin(2 * np.pi * 0.5 * t)
    path = tmp_path_factory.mktemp("drives") / "yaw.csv"
    write_recording(Scenario("yaw", t, f, omega), path)
    return str(path)


def _gain_problem(drive, low=0.2, high=4.0):
    space = search_space("classical").subset(["gain"]).with_range("gain", low, high)
    return TuneProblem("classical", space, (drive,), dt=DT, weights=YAW_ONLY, mca_options=YAW_OPTIONS)


def _trials(result):
    return [(r["number"], r["state"], r["params"], r["value"]) for r in result.trials]


@pytest.fixture(scope="module")
def reference_run(yaw_drive, tmp_path_factory):
    """5 trials (batches 0-1, 2-3, 4), seed 5, in process."""
    out = tmp_path_factory.mktemp("ref")
    return run_tune(_gain_problem(yaw_drive), 5, out, seed=5, in_process=True, workers=2, progress=False)


def test_known_optimum_gain_found(yaw_drive, tmp_path):
    problem = prepare(_gain_problem(yaw_drive))
    from motioncue.tune.objective import _run

    mca, platform = build_mca(problem, {"gain": 1.0})
    run1 = _run(problem, yaw_drive, mca, platform)
    mca, platform = build_mca(problem, {"gain": 0.5})
    run_half = _run(problem, yaw_drive, mca, platform)
    felt, felt_half = run1.series["perceived"][:, 5], run_half.series["perceived"][:, 5]
    # the chain (washout yaw channel, servo, vestibular model) is linear in the gain here
    np.testing.assert_allclose(felt_half, 0.5 * felt, rtol=0, atol=1e-6)
    ref = run1.series["ref_perceived_scaled"][:, 5]
    above = np.abs(ref) > THRESHOLDS.as_array()[5]
    # the score is RMS(g felt - ref) over the above-threshold samples: least squares in g
    g_star = float(np.dot(felt[above], ref[above]) / np.dot(felt[above], felt[above]))
    assert 1.8 < g_star < 2.2  # the halved yaw gain, a little more for the servo's lag
    result = run_tune(problem, 16, tmp_path, seed=0, in_process=True, workers=2, progress=False)
    assert result.best["params"]["gain"] == pytest.approx(g_star, rel=0.05)
    best_possible = math.sqrt(np.mean((g_star * felt[above] - ref[above]) ** 2)) / problem.null_rmse[0][5]
    assert result.best["value"] == pytest.approx(best_possible, rel=0.2)
    assert result.best["value"] >= best_possible * (1 - 1e-6)


def test_rerun_with_same_seed_reproduces_trials(yaw_drive, reference_run, tmp_path):
    again = run_tune(_gain_problem(yaw_drive), 5, tmp_path, seed=5, in_process=True, workers=2, progress=False)
    assert _trials(again) == _trials(reference_run)
    other = run_tune(_gain_problem(yaw_drive), 2, tmp_path / "other", seed=6, in_process=True, workers=2,
                     progress=False)
    assert [r["params"] for r in other.trials] != [r["params"] for r in reference_run.trials[:2]]


def test_interrupted_run_resumes_without_losing_or_repeating(yaw_drive, reference_run, tmp_path):
    told = []

    def stop_after_three(res):
        told.append(res["number"])
        if len(told) == 3:  # trial 3 of batch (2, 3) was asked and evaluated, never told
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_tune(_gain_problem(yaw_drive), 5, tmp_path, seed=5, in_process=True, workers=2, progress=False,
                 on_told=stop_after_three)
    from motioncue.tune.runner import open_study

    states = [t.state.name for t in open_study(tmp_path).get_trials()]
    assert states == ["COMPLETE", "COMPLETE", "COMPLETE", "RUNNING"]
    resumed = run_tune(_gain_problem(yaw_drive), 5, tmp_path, seed=5, in_process=True, workers=2,
                       progress=False)
    assert resumed.computed == 2  # the running trial 3, then 4
    assert [r["number"] for r in resumed.trials] == list(range(5))
    assert _trials(resumed) == _trials(reference_run)
    extended = run_tune(_gain_problem(yaw_drive), 6, tmp_path, seed=5, in_process=True, workers=2,
                        progress=False)
    assert extended.computed == 1 and [r["number"] for r in extended.trials] == list(range(6))


def test_resume_with_other_settings_refused(yaw_drive, reference_run):
    with pytest.raises(ConfigError, match="differs in: seed"):
        run_tune(_gain_problem(yaw_drive), 5, reference_run.out, seed=99, in_process=True, progress=False)


def test_dask_and_in_process_give_identical_trials(yaw_drive, reference_run, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0",
                      silence_logs=40) as cluster:
        result = run_tune(_gain_problem(yaw_drive), 5, tmp_path, seed=5, workers=2, progress=False,
                          scheduler=cluster.scheduler_address)
    assert result.backend.startswith("dask")
    assert _trials(result) == _trials(reference_run)


def test_bad_range_and_unknown_parameter_refused():
    space = search_space("classical")
    with pytest.raises(ConfigError, match="'gain' range") as exc:
        space.with_range("gain", 2.0, 1.0).validate()
    assert "\n" not in str(exc.value)
    with pytest.raises(ConfigError, match="low > 0 on a log scale"):
        space.with_range("rot_frequency", 0.0, 1.0).validate()
    with pytest.raises(ConfigError, match="gian") as exc:
        space.subset(["gian"])
    assert "gain" in str(exc.value) and "\n" not in str(exc.value)
    from motioncue.cueing.washout.classical import ClassicalConfig

    renamed = SearchSpace("classical", (Param("hp", 0.1, 1.0, targets=("hp_frequncy[0]",)),))
    with pytest.raises(ConfigError, match="hp_frequncy.*a field of ClassicalConfig") as exc:
        renamed.validate(ClassicalConfig.preset("davsi"))
    assert "\n" not in str(exc.value)


def test_cli_bad_range_refused_before_any_work(tmp_path, capsys):
    from motioncue.cli import main

    out = tmp_path / "never"
    rc = main(["tune", "--mca", "classical", "--train", "slalom", "--trials", "2", "--out", str(out),
               "--range", "gain=2:1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "gain" in err
    assert not out.exists()
    rc = main(["tune", "--mca", "classical", "--train", "slalom", "--out", str(out), "--params", "gain,nope"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "nope" in err and not out.exists()


def test_every_declared_space_resolves_against_its_config():
    from motioncue.cueing.washout.adaptive import AdaptiveConfig
    from motioncue.cueing.washout.classical import ClassicalConfig
    from motioncue.cueing.lmpc import LinearMPCConfig
    from motioncue.cueing.washout.optimal import OptimalConfig

    configs = {"classical": ClassicalConfig.preset("davsi"), "optimal": OptimalConfig.preset("davsi"),
               "adaptive": AdaptiveConfig.preset("davsi"), "lmpc": LinearMPCConfig()}
    for name, config in configs.items():
        space = search_space(name)
        space.validate(config)
        values = {p.name: p.low for p in space.params}
        applied = space.apply(config, values)
        from motioncue.cueing.search_space import get_target

        for p in space.params:
            for path in p.paths:
                assert get_target(applied, path) == pytest.approx(p.low, rel=1e-12)
    nmpc = search_space("nmpc")  # validated against NMPCConfig when built
    assert "perceived_rate.roll" in nmpc.names and "adaptive.position_limit" in nmpc.names


def test_drive_score_by_hand():
    w = ObjectiveWeights(channels=(1.0, 1.0, 0.0, 2.0, 1.0, 1.0), false_cue=0.5)
    thresholds = [0.1, 0.1, 0.1, 0.05, 0.05, 0.05]
    rmse = [0.5, 1.0, 9.0, 0.2, 0.1, 0.3]
    # heave has weight 0; pitch is never above threshold (NaN); yaw's null RMSE is below its threshold
    null = [1.0, 2.0, 1.0, 0.4, float("nan"), 0.04]
    false = [0.0, 1.0, 0.0, 2.0, 0.0, 3.0]
    # judged: surge 0.5, sway 0.5, roll 0.5 (weight 2): (0.5 + 0.5 + 2 * 0.5) / 4 = 0.5
    # false fraction: mean(0, 1, 0, 2, 0, 3) = 1 s over a 10 s drive = 0.1, times 0.5
    assert drive_score(rmse, false, null, 10.0, w, thresholds) == pytest.approx(0.5 + 0.05, rel=1e-12)
    with pytest.raises(ConfigError, match="perception threshold"):
        drive_score(rmse, false, [0.01] * 6, 10.0, w, thresholds)
    with pytest.raises(ConfigError):
        ObjectiveWeights(channels=(0.0,) * 6)


def test_wrong_cue_time_counts_false_and_spurious_samples_once():
    from motioncue.tune.objective import wrong_cue_seconds

    thr = [1.0, 1.0]
    # channel 0: felt with the wrong sign (false, the reference above threshold), felt while the
    # reference is below threshold (spurious), both at once (reference -0.5: spurious and false),
    # right sign above threshold (a good cue), below threshold (unfelt)
    ref = [[2.0, 0.0], [0.5, 0.0], [-0.5, 0.0], [2.0, 0.0], [0.5, 3.0]]
    x = [[-2.0, 0.0], [1.5, 0.0], [1.5, 0.0], [2.0, 0.0], [0.5, 2.0]]
    # channel 0: samples 0, 1, 2 are wrong (3 x 0.1 s); channel 1: sample 4 is a good cue
    assert wrong_cue_seconds(ref, x, thr, 0.1) == pytest.approx([0.3, 0.0], abs=1e-12)


def test_cmaes_rerun_with_same_seed_reproduces_trials(yaw_drive, tmp_path):
    space = search_space("classical").subset(["gain", "rot_frequency"])
    problem = TuneProblem("classical", space, (yaw_drive,), dt=DT, weights=YAW_ONLY, mca_options=YAW_OPTIONS,
                          duration=1.0)
    runs = [run_tune(problem, 4, tmp_path / str(k), seed=2, sampler="cmaes", in_process=True, workers=2,
                     progress=False) for k in range(2)]
    assert _trials(runs[0]) == _trials(runs[1])
    assert len({r["params"]["gain"] for r in runs[0].trials}) == 4  # CMA-ES samples, not one point


def test_values_of_is_the_inverse_of_apply_clipped_into_the_ranges():
    from motioncue.cueing.washout.classical import ClassicalConfig

    preset = ClassicalConfig.preset("davsi")
    space = search_space("classical")
    # the "davsi" preset by hand: gain 0.55, high-pass 2.5 (surge, sway) and 3.0 (heave) rad/s,
    # washout 1.0 rad/s, rotational 1.5 rad/s, tilt bound 12 deg
    expected = {"gain": 0.55, "hp_frequency.xy": 2.5, "hp_frequency.z": 3.0, "washout_frequency": 1.0,
                "rot_frequency": 1.5, "max_tilt": math.radians(12.0)}
    values = space.values_of(preset)
    assert values.keys() == expected.keys()
    for name, value in expected.items():
        assert values[name] == pytest.approx(value, rel=1e-12), name
    assert space.represents(preset)
    narrow = space.with_range("gain", 0.6, 1.0)
    assert narrow.values_of(preset)["gain"] == pytest.approx(0.6, rel=1e-12)   # clipped
    assert not narrow.represents(preset)


def test_trial_zero_is_the_base_config_and_the_best_is_no_worse(reference_run):
    # the yaw problem's base: make("classical")'s gain (the shipped preset's 0.43 over the
    # "davsi" preset's 0.55), inside [0.2, 4.0]
    from motioncue.cueing import shipped

    base_gain = shipped.params("classical").get("gain", 0.55)
    first = reference_run.trials[0]
    assert first["number"] == 0 and first["params"] == {"gain": pytest.approx(base_gain, rel=1e-12)}
    assert reference_run.best["value"] <= first["value"]
    # the base config's train score is trial 0's (not evaluated again)
    assert reference_run.baseline["train"]["value"] == first["value"]


def test_no_start_from_base_samples_trial_zero(yaw_drive, reference_run, tmp_path):
    sampled = run_tune(_gain_problem(yaw_drive), 1, tmp_path, seed=5, in_process=True, workers=2,
                       progress=False, start_from_base=False)
    base_gain = reference_run.trials[0]["params"]["gain"]
    assert sampled.trials[0]["params"]["gain"] != pytest.approx(base_gain, rel=1e-6)
    with pytest.raises(ConfigError, match="differs in: start_from_base"):
        run_tune(_gain_problem(yaw_drive), 1, tmp_path, seed=5, in_process=True, progress=False)


def _yaw_scenario(amplitude=0.3):
    t = np.arange(0.0, 2.0 + DT / 2, DT)
    f = np.tile([0.0, 0.0, -9.81], (len(t), 1))
    omega = np.zeros((len(t), 3))
    omega[:, 2] = amplitude * np.sin(2 * np.pi * 0.5 * t)
    return Scenario("yaw", t, f, omega)


def test_in_memory_drives_are_tuned_and_a_resume_on_other_data_refused(tmp_path):
    space = search_space("classical").subset(["gain"]).with_range("gain", 0.2, 4.0)

    def problem(amplitude):
        return TuneProblem("classical", space, ("yaw",), dt=DT, weights=YAW_ONLY, mca_options=YAW_OPTIONS,
                           scenarios={"yaw": _yaw_scenario(amplitude)})

    import pickle

    shipped = pickle.loads(pickle.dumps(problem(0.3)))     # what a Dask worker gets
    assert shipped.drive_digest("yaw") == problem(0.3).drive_digest("yaw") != problem(0.31).drive_digest("yaw")
    result = run_tune(problem(0.3), 3, tmp_path, seed=1, in_process=True, workers=1, progress=False)
    assert [r["state"] for r in result.trials] == ["complete"] * 3
    assert set(result.trials[0]["drives"]) == {"yaw"}
    again = run_tune(problem(0.3), 3, tmp_path, seed=1, in_process=True, workers=1, progress=False)
    assert again.computed == 0 and _trials(again) == _trials(result)
    with pytest.raises(ConfigError, match="differs in: drive_data"):
        run_tune(problem(0.31), 3, tmp_path, seed=1, in_process=True, workers=1, progress=False)
