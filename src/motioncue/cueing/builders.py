"""Builders of the real MCAs for :func:`motioncue.cueing.make`.

Each builder takes the platform, the sample time, optionally the scenario (the washout
filters' gain is tuned to it, the largest that keeps the legs in range open loop;
``tune=False`` keeps the preset; fitting every parameter in closed loop, as the thesis tunes
the classical washout "to maximize the tracking performance within the allowed workspace",
is ``motioncue.tune.fit`` and ``compare --fit drive``) and the reference settings, plus a
few named options that the CLI and the studies use. Anything finer is set through the MCA's own config class.
"""

from __future__ import annotations

from .._validate import horizon_steps
from .registry import register

#: Distance from the leg limits that tuned filters keep [m]: the emulator's servo follows the
#: open-loop trajectory the tuning checked to within a few millimetres.
TUNING_MARGIN = 0.01


def _tuned(config, platform, scenario, reference, tune: bool, margin: float):
    """``config`` with the largest gain (<= 1) whose open-loop motion on ``scenario`` keeps
    every leg in range (:func:`~motioncue.cueing.washout.tuning.tune`); unchanged without a
    scenario or with ``tune=False``."""
    if not tune or scenario is None:
        return config
    from .washout.tuning import tune as tune_gain

    scale = 0.5 if reference is None else reference.scale
    # gain <= 1: past the scaled reference a larger gain only exaggerates the cues
    tuned, _report = tune_gain(config, platform, scenario, reference_scale=scale, margin=margin,
                               max_gain=1.0)
    return tuned


def _with_shipped(mca: str, config, platform, overrides: dict):
    """``config`` with the shipped preset of ``mca`` applied (:mod:`.shipped`), when there is
    one for ``platform``; fields the caller set in ``overrides`` keep the caller's value."""
    from . import shipped
    from .preset_files import apply_params

    if not shipped.applies_to(mca, platform):
        return config
    fields = {k: v for k, v in shipped.params(mca).items() if k not in overrides}
    return apply_params(config, fields, owner=f"shipped {mca} preset params")


@register("classical")
def classical(platform, dt, scenario=None, reference=None, *, preset: str = "davsi", tune: bool = True,
              margin: float = TUNING_MARGIN, shipped: bool = True, **overrides):
    """Classical washout (B.1): the platform's preset (``preset``) with the shipped preset
    made by ``motioncue tune`` applied (``shipped=False``: the preset alone; the shipped file
    only applies on the platform it was tuned on), its gain tuned to the scenario when one is
    given (``motioncue.tune.fit.fit_classical`` fits every parameter)."""
    from .washout.classical import ClassicalConfig, ClassicalWashout

    cfg = ClassicalConfig.preset(preset, dt=dt, **overrides)
    if shipped and preset == "davsi":
        cfg = _with_shipped("classical", cfg, platform, overrides)
    return ClassicalWashout(_tuned(cfg, platform, scenario, reference, tune, margin), platform=platform)


@register("optimal")
def optimal(platform, dt, scenario=None, reference=None, *, preset: str = "davsi", tune: bool = True,
            margin: float = TUNING_MARGIN, **overrides):
    """Optimal washout (B.2), gain tuned to the scenario when one is given."""
    from .washout.optimal import OptimalConfig, OptimalWashout

    cfg = OptimalConfig.preset(preset, dt=dt, **overrides)
    return OptimalWashout(_tuned(cfg, platform, scenario, reference, tune, margin), platform=platform)


@register("adaptive")
def adaptive(platform, dt, scenario=None, reference=None, *, preset: str = "davsi", tune: bool = True,
             margin: float = TUNING_MARGIN, **overrides):
    """Adaptive washout (B.3), gain tuned to the scenario when one is given."""
    from .washout.adaptive import AdaptiveConfig, AdaptiveWashout

    cfg = AdaptiveConfig.preset(preset, dt=dt, **overrides)
    return AdaptiveWashout(_tuned(cfg, platform, scenario, reference, tune, margin), platform=platform)


@register("lmpc")
def lmpc(platform, dt, scenario=None, reference=None, *, horizon: int = 50, **overrides):
    """Linear MPC with the constant eye-point box (C.2); ``horizon`` shooting intervals."""
    from .lmpc import LinearMPC, LinearMPCConfig

    return LinearMPC(LinearMPCConfig(dt=dt, horizon_steps=horizon, **overrides), platform=platform)


#: Perceived angular-velocity weights (roll, pitch, yaw) of the "tuned" NMPC weights
#: [1/(rad/s)^2]; the preset, its training drives and its scores live in
#: :mod:`motioncue.cueing.nmpc.presets` (and docs/nmpc.md).
from .nmpc.presets import PERCEIVED_RATE as TUNED_PERCEIVED_RATE_WEIGHT  # noqa: E402


def nmpc_weights(name: str):
    """Named NMPC cost weights: ``"table2"`` (the thesis' Table 2, the config default) or
    ``"tuned"`` (:func:`motioncue.cueing.nmpc.presets.default_weights`, the product default)."""
    from .._validate import choice
    from .nmpc import CostWeights
    from .nmpc.presets import default_weights

    choice("nmpc weights", name, ("table2", "tuned"))
    return CostWeights() if name == "table2" else default_weights()


def nmpc_adaptive(name: str):
    """The adaptive weights (eq. 45) that go with the named cost weights: Table 2's with
    ``"table2"``, :func:`motioncue.cueing.nmpc.presets.default_adaptive` with ``"tuned"``."""
    from .._validate import choice
    from .nmpc import AdaptiveWeights
    from .nmpc.presets import default_adaptive

    choice("nmpc weights", name, ("table2", "tuned"))
    return AdaptiveWeights() if name == "table2" else default_adaptive()


@register("nmpc")
def nmpc(platform, dt, scenario=None, reference=None, *, horizon: int | None = None,
         adaptive_weights: bool | None = None, solver: str | None = None, time_steps=None,
         weights="tuned", feedback: str | None = None, shipped: bool = True, **overrides):
    """Nonlinear MPC (chapter 1, appendix D).

    Parameters
    ----------
    horizon : int, optional
        Uniform grid of ``horizon`` intervals of ``dt`` (default: the preset's graded 2 s
        grid, :func:`motioncue.cueing.nmpc.presets.default_time_steps`, with the tuned
        weights; 50 intervals with ``weights="table2"``).
    adaptive_weights : bool, optional
        False switches eq. 45 off (constant weights).
    solver : {"acados", "ipopt"}, optional
        RTI (default) or the converged IPOPT reference.
    time_steps : sequence of float, optional
        An explicit (e.g. graded) grid [s]; overrides ``horizon``.
    weights : {"tuned", "table2"} or CostWeights
        Cost weights, see :func:`nmpc_weights`; a name also selects the adaptive weights
        that go with it (:func:`nmpc_adaptive`) unless ``adaptive=`` is given.
    feedback : {"advanced_step", "qp"}, optional
        ``SolverOptions.feedback`` (default: the advanced step).
    shipped : bool
        With ``weights="tuned"``, apply the shipped preset made by ``motioncue tune``
        (:mod:`motioncue.cueing.shipped`) on the platform it was tuned on, when there is one;
        False: the hand-written preset it started from.
    """
    from dataclasses import replace

    from .nmpc import NMPCConfig, NonlinearMPC, uniform_steps

    from .nmpc.presets import default_integrator, default_time_steps

    tuned = isinstance(weights, str) and weights == "tuned"
    asked = set(overrides)
    if isinstance(weights, str):
        overrides.setdefault("adaptive", nmpc_adaptive(weights))
        weights = nmpc_weights(weights)
    if tuned:
        # the preset's 2 s graded horizon (presets.default_time_steps); Table 2's is 50 x dt
        overrides.setdefault("integrator", default_integrator())
    steps = default_time_steps(dt) if tuned else uniform_steps(50, dt)
    cfg = NMPCConfig(dt=dt, time_steps=steps, weights=weights, **overrides)
    if tuned and shipped:
        # the shipped preset (made by `motioncue tune` from the hand-written one above)
        cfg = _with_shipped("nmpc", cfg, platform, asked)
    if time_steps is not None:
        cfg = replace(cfg, time_steps=tuple(time_steps))
    elif horizon is not None:
        horizon = horizon_steps("horizon", horizon)
        cfg = replace(cfg, time_steps=uniform_steps(horizon, dt))
    if adaptive_weights is not None and not adaptive_weights:
        cfg = replace(cfg, adaptive=replace(cfg.adaptive, mode="constant"))
    if solver is not None:
        cfg = replace(cfg, backend=solver)
    if feedback is not None:
        cfg = replace(cfg, solver=replace(cfg.solver, feedback=feedback))
    return NonlinearMPC(cfg, platform=platform)


def nmpc_model(platform, dt: float, **nmpc_options):
    """The :class:`~motioncue.cueing.nmpc.model.NMPCModel` of ``make("nmpc", ...)``.

    The NMPC's builder is asked for its configuration (with the IPOPT backend on a one-node
    horizon, which builds no acados code), so the oracle always solves the problem of the
    NMPC a user gets, with the same options (e.g. ``weights="table2"``).
    """
    from .preset_files import apply_nested
    from .registry import check_options

    check_options("nmpc", nmpc_options)
    options = dict(nmpc_options)
    for key in ("horizon", "time_steps", "solver", "feedback"):
        options.pop(key, None)
    # dotted names replace fields of the nested configs, as in make("nmpc", ...)
    nested = {k: options.pop(k) for k in list(options) if "." in k}
    mpc = nmpc(platform, dt, solver="ipopt", horizon=1, **options)
    return (apply_nested(mpc, "nmpc", nested, platform) if nested else mpc).model


@register("oracle", realtime=False, forwards_nested=True)
def oracle(platform, dt, scenario=None, reference=None, *, grid_step: float | None = None,
           tol: float = 1e-6, max_iter: int = 3000, print_level: int = 0, **nmpc_options):
    """The offline optimum: the NMPC's problem over the whole ``scenario`` (IPOPT), replayed.

    ``grid_step`` [s], ``tol``, ``max_iter`` and ``print_level`` set the whole-drive NLP
    (:class:`~motioncue.cueing.oracle.OracleConfig`); every other option is the NMPC's.
    """
    from .oracle import build_oracle

    return build_oracle(platform, dt, nmpc_model(platform, dt, **nmpc_options), scenario=scenario,
                        reference=reference, grid_step=grid_step, tol=tol, max_iter=max_iter,
                        print_level=print_level)
