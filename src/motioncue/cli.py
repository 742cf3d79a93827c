"""The ``motioncue`` command line.

Every subcommand reports a user's mistake (unknown scenario, bad file, infeasible setting) as
one line on stderr naming the flag (or field) and the value, and exits with status 2; the
flags of ``run`` and ``compare`` are checked before any simulation starts.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .cueing.registry import names as mca_names
from .errors import MotioncueError


def __getattr__(name: str):
    # MCA_NAMES: read from the MCA registry at each use, so a register()ed MCA is a choice
    if name == "MCA_NAMES":
        return mca_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--platform", default="davsi",
                   help="platform preset name or a TOML/YAML platform file (default: davsi)")
    p.add_argument("--dt", type=float, default=0.01, help="controller sample time [s] (default 0.01)")
    p.add_argument("--scale", type=float, default=0.5,
                   help="scaling K of the non-gravity specific force and of the angular velocity [-] (default 0.5)")
    p.add_argument("--prediction", choices=("constant", "known", "trend"), default="constant",
                   help="reference prediction over the MPC horizon: constant (today's sample held), "
                        "known (the drive's future, offline only) or trend (the slope of the last "
                        "0.05 s continued for about 0.5 s) (default constant)")
    p.add_argument("--duration", type=float, default=None, help="simulate only the first S seconds [s]")
    p.add_argument("--resample", action="store_true",
                   help="resample a recording onto --dt by linear interpolation (otherwise a recording "
                        "must be sampled at --dt, or uniformly)")
    p.add_argument("--mca-opt", action="append", default=[], metavar="[MCA.]KEY=VALUE",
                   help="an option of the MCA's builder or config, e.g. horizon=100, or with dots "
                        "a field of a nested config, e.g. nmpc.constraints.perceived_yaw=none "
                        "(repeatable; numbers, true/false and none are parsed, anything else is a "
                        "string)")
    p.add_argument("--scenario-opt", action="append", default=[], metavar="KEY=VALUE",
                   help="a parameter of the built-in scenario, e.g. amplitude=2 (repeatable; see "
                        "`motioncue scenarios --json`)")
    p.add_argument("--limiter", action="store_true",
                   help="pass every command through the server's final limiter (its defaults) on its way "
                        "to the emulator, as on a rig; each command it changes is a command_limited "
                        "event (default: the MCA's commands as they are)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="motioncue",
        description="Motion cueing for driving simulators: run and compare MCAs on a Stewart platform.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"motioncue {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="run one MCA on a scenario; writes result, indicators and plots")
    run.add_argument("--scenario", required=True, help="built-in scenario name or a CSV/Parquet recording")
    run.add_argument("--mca", required=True, choices=mca_names(), help="motion cueing algorithm")
    run.add_argument("--out", default="out/run", help="output directory (default out/run)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--preset", default=None, metavar="FILE",
                     help="preset TOML written by `motioncue tune` for this MCA")
    _add_common(run)

    from .tune.fit import FIT_TRIALS

    cmp_ = sub.add_parser("compare", help="run several MCAs on a scenario; table, HTML report and JSON")
    cmp_.add_argument("--scenario", default="lap", help="built-in scenario name or a CSV/Parquet recording (default lap)")
    cmp_.add_argument("--mca", default="classical,lmpc,nmpc",
                      help="comma-separated MCAs (default classical,lmpc,nmpc; also optimal, adaptive, null, "
                           "direct, and oracle: the offline optimum, every RMSE is then also a ratio to its)")
    cmp_.add_argument("--out", default="out/compare", help="output directory (default out/compare)")
    cmp_.add_argument("--no-known", action="store_true",
                      help="skip the extra MPC runs with the known prediction")
    cmp_.add_argument("--fit", choices=("none", "drive"), default="none",
                      help="none: every MCA on its presets (default); drive: tune every MCA with a search "
                           "space (classical, optimal, adaptive, lmpc, nmpc) on the scenario it is then "
                           "scored on, with the same trial budget")
    cmp_.add_argument("--fit-trials", type=int, default=None, metavar="N",
                      help=f"trial budget of each --fit drive tune, trial 0 the preset (default {FIT_TRIALS})")
    cmp_.add_argument("--fit-seed", type=int, default=0, help="sampler seed of the --fit drive tunes (default 0)")
    cmp_.add_argument("--preset", action="append", default=[], metavar="FILE",
                      help="preset TOML written by `motioncue tune`, for the MCA it names (repeatable)")
    _add_common(cmp_)

    st = sub.add_parser("study", help="appendix E case studies as grids of runs on a Dask cluster")
    st.add_argument("name", choices=("sampling", "horizon", "prediction", "adaptive"), help="which study")
    st.add_argument("--scenario", default="slalom", help="built-in scenario or recording (default slalom)")
    st.add_argument("--out", default="out/study", help="output directory; per-run cache in OUT/NAME/cache")
    st.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="address of an existing Dask scheduler (default: a local cluster)")
    st.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster (default 2)")
    st.add_argument("--in-process", action="store_true", help="run the grid in this process, without Dask")
    st.add_argument("--quick", action="store_true", help="short runs and a small grid (a smoke run)")
    st.add_argument("--no-cache", action="store_true", help="recompute every point")

    from .tune.command import add_tune_arguments

    add_tune_arguments(sub.add_parser("tune", help="search an MCA's parameters on drives (Optuna, on Dask); writes a preset"))

    from .server import add_replay_arguments, add_serve_arguments

    add_serve_arguments(sub.add_parser("serve", help="real-time server: UDP telemetry in, platform commands out"))
    add_replay_arguments(sub.add_parser("replay", help="play a server recording back through the same pipeline"))
    from .server.rig import add_rig_arguments

    add_rig_arguments(sub.add_parser("rig", help="commissioning: move a rig by hand (test, jog, park) or show its counts"))

    sc = sub.add_parser("scenarios", help="list the built-in scenarios")
    sc.add_argument("--json", action="store_true", help="print as JSON")

    pf = sub.add_parser("platform", help="print a platform's geometry and single-axis workspace")
    pf.add_argument("--platform", default="davsi", help="preset name or platform file")

    bench = sub.add_parser("bench", help="run benchmarks and write their JSON under benchmarks/results")
    bench.add_argument("name", choices=("emulator", "lmpc", "nmpc", "serve", "all"), help="which benchmark")
    bench.add_argument("--quick", action="store_true", help="fewer samples (a smoke run)")
    bench.add_argument("--out", default="benchmarks/results", help="directory of the JSON files")

    demo = sub.add_parser("demo", help="the main job on the default scenario; writes its report")
    demo.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    return parser


def load_platform(spec: str):
    """A platform preset by name or from a TOML/YAML file (``--platform``)."""
    from .platform import load_platform as load

    return load(spec, field="--platform")


# --- checks of the common flags, before any work ----------------------------------------------------

def _parse_value(text: str):
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_options(flag: str, items) -> dict:
    """``KEY=VALUE`` strings as a dict; values become int, float, bool, None or str.

    Raises
    ------
    ConfigError
        Naming ``flag`` for an item without ``=`` or with an empty key.
    """
    from .errors import ConfigError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(flag, item, "KEY=VALUE")
        out[key.strip()] = _parse_value(value)
    return out


def _check_common(args) -> None:
    """The flags shared by run and compare: one message per flag, whatever the bad value."""
    import math

    from .errors import ConfigError

    if not (math.isfinite(args.dt) and args.dt > 0):
        raise ConfigError("--dt", args.dt, "a finite number > 0 [s]")
    if not (math.isfinite(args.scale) and 0 < args.scale <= 2):
        raise ConfigError("--scale", args.scale, "a gain > 0 and <= 2 [-]")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration >= args.dt):
        raise ConfigError("--duration", args.duration, f"a finite number >= --dt ({args.dt:g}) [s]")


def _writable(out: Path) -> Path:
    """Create ``out`` and check a file can be written there, else a ConfigError naming --out."""
    import tempfile

    from .errors import ConfigError

    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise ConfigError("--out", str(out), f"a writable directory ({exc.strerror or exc})") from None
    return out


def _load_scenario(args):
    """The scenario of ``--scenario`` at ``--dt``; a recording at another step needs ``--resample``."""
    from . import scenarios
    from .errors import ConfigError

    opts = parse_options("--scenario-opt", args.scenario_opt)
    if args.scenario in scenarios.names():
        allowed = [k for k in scenarios.parameters(args.scenario) if k != "dt"]
        for key, value in opts.items():
            if key not in allowed:
                raise ConfigError(f"--scenario-opt {key}", value, f"a parameter of {args.scenario!r}: one of "
                                  + ", ".join(allowed) + " (the sample time is --dt)")
        # built-ins are generated at --dt: nothing to resample
        try:
            return scenarios.get(args.scenario, dt=args.dt, **opts)
        except ConfigError as exc:
            if exc.field == f"{args.scenario}.dt":
                raise ConfigError("--dt", args.dt, f"{exc.expected} for the built-in scenarios") from None
            if exc.field.startswith(f"{args.scenario}."):
                raise ConfigError(f"--scenario-opt {exc.field.split('.', 1)[1]}", exc.value,
                                  exc.expected) from None
            raise
    if opts:
        raise ConfigError("--scenario-opt", args.scenario_opt[0], "nothing for a recording (parameters "
                          "belong to the built-in scenarios)")
    scenario = scenarios.load(args.scenario, dt=args.dt if args.resample else None)
    if args.resample:
        print(f"note: {args.scenario} resampled onto --dt {args.dt:g} s by linear interpolation",
              file=sys.stderr)
    elif abs(scenario.dt - args.dt) > 1e-9 * args.dt:
        raise ConfigError("--dt", args.dt, f"the recording's step {scenario.dt:g} s, or add --resample "
                          f"to interpolate it onto {args.dt:g} s")
    return scenario


def _mca_options(args, mcas) -> dict[str, dict]:
    """``--mca-opt [MCA.]KEY=VALUE`` per MCA. A key without a prefix goes to every MCA that takes
    it (with one MCA, to that one); a key no MCA takes is refused with the allowed names. KEY
    may name a field of a nested config (``constraints.perceived_yaw=none``)."""
    from .cueing.registry import allowed_options, check_options
    from .errors import ConfigError

    per: dict[str, dict] = {m: {} for m in mcas}
    for key, value in parse_options("--mca-opt", args.mca_opt).items():
        prefix, dot, name = key.partition(".")
        if dot and prefix not in per and prefix in mca_names():
            raise ConfigError("--mca-opt", key, "KEY or MCA.KEY with MCA one of " + ", ".join(mcas))
        if dot and prefix in per:
            targets = [prefix]
        else:   # a key of every MCA that takes it; a dotted key by its first part
            name = key
            takers = [m for m in mcas if (allowed_options(m) is None or prefix in allowed_options(m))]
            targets = takers if takers and len(mcas) > 1 else list(mcas)
        for m in targets:
            per[m][name] = value
    for m, options in per.items():
        try:
            check_options(m, options)
        except ConfigError as exc:
            raise ConfigError("--mca-opt", f"{exc.field}={exc.value!r}", exc.expected) from None
    return per


def _cmd_run(args) -> int:
    from . import cueing
    from .plots import plot_all
    from .reference import ReferenceConfig
    from .limiter import LimiterConfig
    from .simulation import simulate
    from ._json import dumps
    from .tables import format_table

    _check_common(args)
    out = _writable(Path(args.out))
    platform = load_platform(args.platform)
    options = _mca_options(args, [args.mca])[args.mca]
    scenario = _load_scenario(args)
    reference = ReferenceConfig(scale=args.scale, prediction=args.prediction)
    if args.preset:
        options = {**options, "preset": args.preset}
    mca = cueing.make(args.mca, platform=platform, dt=args.dt, scenario=scenario, reference=reference,
                      **options)
    result = simulate(scenario, mca, platform, reference=reference, duration=args.duration, progress=True,
                      limiter=LimiterConfig() if args.limiter else None)
    result.save(out / "result.parquet")
    indicators = result.indicators()
    (out / "indicators.json").write_text(dumps(indicators, indent=2))
    if not args.no_plots:
        plot_all(result, out)
    print(format_table({mca.name: indicators}))
    print(f"wrote {out / 'result.parquet'}, {out / 'indicators.json'}" + ("" if args.no_plots else " and figures"))
    return 0


def _mca_list(text: str) -> tuple[str, ...]:
    from .errors import ConfigError

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    for n in names:
        if n not in mca_names():
            raise ConfigError("--mca", n, "one of " + ", ".join(mca_names()))
    if not names:
        raise ConfigError("--mca", text, "at least one MCA name")
    return names


def _preset_options(files, mcas) -> dict[str, dict]:
    """``compare`` options from ``--preset`` files: each applies to the MCA it names."""
    from .errors import ConfigError
    from .cueing.preset_files import read_preset

    options: dict[str, dict] = {}
    for path in files:
        name = read_preset(path)["mca"]
        if name not in mcas or name in options:
            raise ConfigError("--preset", path, f"one preset per compared MCA ({', '.join(mcas)}); "
                              f"this one is for {name!r}")
        options[name] = {"preset": path}
    return options


def _merge_options(*parts: dict[str, dict]) -> dict[str, dict]:
    """Per-MCA option dicts merged (``--mca-opt`` and ``--preset``)."""
    out: dict[str, dict] = {}
    for part in parts:
        for name, opts in part.items():
            out.setdefault(name, {}).update(opts)
    return out


def _cmd_compare(args) -> int:
    from .compare import compare, format_comparison
    from .reference import ReferenceConfig
    from .report import write_comparison
    from .limiter import LimiterConfig

    mcas = _mca_list(args.mca)
    _check_common(args)
    _writable(Path(args.out))
    platform = load_platform(args.platform)
    options = _mca_options(args, mcas)
    scenario = _load_scenario(args)
    if args.duration is not None:
        scenario = scenario.slice(float(scenario.t[0]), float(scenario.t[0]) + args.duration)
    reference = ReferenceConfig(scale=args.scale, prediction=args.prediction)
    comp = compare(scenario, mcas, platform, dt=args.dt, reference=reference, known=not args.no_known,
                   progress=True, options=_merge_options(options, _preset_options(args.preset, mcas)),
                   fit=args.fit, fit_trials=args.fit_trials, fit_seed=args.fit_seed,
                   limiter=LimiterConfig() if args.limiter else None)
    paths = write_comparison(comp, Path(args.out))
    print(format_comparison(comp))
    print()
    for f in comp.findings:
        mark = {True: "holds", False: "does not hold", None: "not judged"}[f["holds"]]
        print(f"[{mark}] {f['finding']}" + (f" ({f['score']})" if f.get("score") else ""))
    print(f"\nreport: {paths['report'].resolve()}\nnumbers: {paths['json'].resolve()}")
    return 0


def _cmd_study(args) -> int:
    from .study import run_study

    study = run_study(args.name, args.scenario, out_dir=args.out, quick=args.quick, scheduler=args.scheduler,
                      workers=args.workers, in_process=args.in_process, use_cache=not args.no_cache)
    print(study.table())
    print(f"{study.computed} of {len(study.points)} runs computed ({study.backend}); "
          f"results in {Path(args.out) / args.name / 'study.json'}")
    return 0


def _cmd_tune(args) -> int:
    from .tune.command import run_tune_command

    return run_tune_command(args)


def _cmd_serve(args) -> int:
    from .server import run_serve

    return run_serve(args)


def _cmd_replay(args) -> int:
    from .server import run_replay

    return run_replay(args)


def _cmd_rig(args) -> int:
    from .server.rig import run_rig

    return run_rig(args)


def _plain(text: str) -> str:
    """reStructuredText roles and literals as plain text (":func:`~a.b`" -> "b", "``x``" -> "x")."""
    import re

    text = re.sub(r":\w+:`~?(?:[\w.]*\.)?([^`]+)`", r"\1", text)
    return re.sub(r"``([^`]*)``", r"\1", text)


def _cmd_scenarios(args) -> int:
    import inspect

    from . import scenarios
    from .scenarios import registry

    rows = []
    for name in scenarios.names():
        doc = _plain(inspect.getdoc(registry._builder(name)) or "")
        rows.append({"name": name, "description": doc.split("\n\n")[0].replace("\n", " "),
                     "parameters": {k: v for k, v in scenarios.parameters(name).items()
                                    if isinstance(v, (int, float, str, bool, type(None)))}})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        for row in rows:
            print(f"{row['name']:<12} {row['description']}")
    return 0


def _cmd_platform(args) -> int:
    platform = load_platform(args.platform)
    g, lim = platform.geometry, platform.limits
    print(f"platform {platform.name}: legs {lim.leg_min:.3f} .. {lim.leg_max:.3f} m (neutral "
          f"{platform.neutral_legs.mean():.3f} m), leg speed <= {lim.leg_velocity_max:g} m/s, "
          f"leg acceleration <= {lim.leg_acceleration_max:g} m/s^2, eye point ({', '.join(f'{v:+.3f}' for v in g.eye_point)}) m from P0 (PF)")
    print("single-axis excursions of P0 (each axis alone), against the reference table:")
    print(platform.excursions().format(platform.limits.reference))
    return 0


def _cmd_bench(args) -> int:
    from . import bench

    for path in bench.run(args.name, Path(args.out), quick=args.quick):
        print(f"wrote {path}")
    return 0


#: The scenario of ``motioncue demo`` (and ``make demo``).
DEMO_SCENARIO = "lap"


def _cmd_demo(args) -> int:
    """The main job: the platform's workspace, then ``compare`` on the full lap with the default
    MCAs (classical washout, linear and nonlinear MPC, the MPCs also with the known prediction);
    writes the HTML report, the JSON of its numbers and every run's result."""
    import time

    tic = time.perf_counter()
    print("== platform: davsi preset ==")
    main(["platform"])
    print(f"\n== comparison on the built-in scenario {DEMO_SCENARIO!r} ==")
    status = main(["compare", "--scenario", DEMO_SCENARIO, "--out", str(args.out)])
    report = Path(args.out).resolve() / "report.html"
    print(f"demo finished in {time.perf_counter() - tic:.0f} s; open {report}")
    return status


COMMANDS = {"run": _cmd_run, "compare": _cmd_compare, "study": _cmd_study, "tune": _cmd_tune, "serve": _cmd_serve,
            "replay": _cmd_replay, "scenarios": _cmd_scenarios, "platform": _cmd_platform,
            "bench": _cmd_bench, "demo": _cmd_demo, "rig": _cmd_rig}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return COMMANDS[args.command](args)
    except MotioncueError as exc:
        print(f"motioncue {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (e.g. `motioncue platform | head`): stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
