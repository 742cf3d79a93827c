"""The contracts between the MCAs and their users: one registry, one platform reader, the
declared optional protocol parts (platform, real-time split), named solver options and the C
helpers as package data."""

from __future__ import annotations

import fnmatch
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from motioncue import cueing, scenarios, simulate
from motioncue.cueing import registry
from motioncue.errors import ConfigError
from motioncue.platform import StewartPlatform, load_platform
from motioncue.protocol import PlatformBound, RealTimeSplit, check_platform

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ one MCA registry
class _ToyMCA:
    """Stays neutral; has the optional real-time split."""

    name, dt, horizon = "toy_registered", 0.01, np.empty(0)

    def __init__(self, dt):
        self.dt = dt
        self.defer_preparation = False
        self.prepared = 0

    def reset(self, state):
        pass

    def step(self, inp, state):
        from motioncue.protocol import PlatformCommand

        return PlatformCommand.hold(np.zeros(6))

    def diagnostics(self):
        return {}

    def prepare(self):
        self.prepared += 1


@pytest.fixture
def toy():
    """Register ``toy_registered`` (real time) and ``toy_offline`` for one test, then remove them."""
    registry.register("toy_registered")(lambda platform, dt, scenario=None, reference=None: _ToyMCA(dt))
    registry.register("toy_offline", realtime=False)(
        lambda platform, dt, scenario=None, reference=None: _ToyMCA(dt))
    yield "toy_registered"
    for name in ("toy_registered", "toy_offline"):
        registry._BUILDERS.pop(name, None)
        registry._OFFLINE.discard(name)


def test_a_registered_mca_is_made_and_listed(toy):
    assert toy in cueing.names() and toy in cueing.NAMES and toy in registry.NAMES
    assert isinstance(cueing.make(toy, dt=0.02), _ToyMCA)


def test_a_registered_mca_reaches_the_server_config(toy):
    from motioncue.server import config as server_config

    cfg = server_config.ServerConfig(mca=toy)
    assert cfg.mca == toy
    assert toy in server_config.MCA_NAMES
    # offline MCAs (the oracle, a register(..., realtime=False)) are refused by the server
    assert "oracle" not in server_config.MCA_NAMES and "toy_offline" not in server_config.MCA_NAMES
    with pytest.raises(ConfigError, match="mca"):
        server_config.ServerConfig(mca="toy_offline")


def test_a_registered_mca_reaches_the_cli(toy):
    from motioncue import cli

    args = cli.build_parser().parse_args(["run", "--scenario", "step", "--mca", toy])
    assert args.mca == toy
    assert cli._mca_list(f"{toy},null") == (toy, "null")
    assert toy in cli.MCA_NAMES and "toy_offline" in cli.MCA_NAMES


def test_the_builtin_names_are_unchanged():
    assert cueing.names() == ("null", "direct", "classical", "optimal", "adaptive", "lmpc", "nmpc",
                              "oracle")
    assert cueing.names(realtime=True) == cueing.names()[:-1]


def test_register_refuses_a_name_that_is_no_identifier():
    with pytest.raises(ConfigError, match="name"):
        registry.register("two words")


def test_the_server_arms_a_declared_real_time_split(toy):
    from motioncue.server.config import ServerConfig
    from motioncue.server.pipeline import build_mca

    mca = build_mca(ServerConfig(mca=toy), StewartPlatform.preset("davsi"))
    assert isinstance(mca, RealTimeSplit) and mca.defer_preparation is True


# ------------------------------------------------------------------ one load_platform
def test_cli_server_and_tune_read_platforms_with_one_function():
    from motioncue import cli
    from motioncue.server import pipeline
    from motioncue.tune import objective

    assert pipeline.load_platform is load_platform and objective.load_platform is load_platform
    for spec in ("nosuch", "missing_platform.toml"):
        with pytest.raises(ConfigError) as from_cli:
            cli.load_platform(spec)
        with pytest.raises(ConfigError) as from_server:
            pipeline.load_platform(spec)
        assert from_cli.value.field == "--platform" and from_server.value.field == "platform"
        # the same message but for the name of the setting
        assert str(from_cli.value).replace("--platform", "platform") == str(from_server.value)
        assert "davsi" in str(from_cli.value) and "file" in str(from_cli.value)


def test_load_platform_reads_presets_and_files(tmp_path):
    davsi = load_platform("davsi")
    path = davsi.to_file(tmp_path / "mine.toml")
    assert load_platform(str(path)).geometry == davsi.geometry
    with pytest.raises(ConfigError, match="directory"):
        load_platform(str(tmp_path))


# ------------------------------------------------------------------ the platform an MCA was built for
@pytest.fixture(scope="module")
def lab400():
    return StewartPlatform.preset("lab400")


def test_an_mca_declares_the_platform_it_was_built_for(lab400):
    for name in ("classical", "optimal", "adaptive"):
        mca = cueing.make(name, platform=lab400)
        assert isinstance(mca, PlatformBound) and mca.platform is lab400


def test_simulate_refuses_an_mca_built_for_another_platform(lab400):
    mca = cueing.make("classical", platform=lab400)
    with pytest.raises(ConfigError) as err:
        simulate(scenarios.get("step"), mca, StewartPlatform.preset("davsi"), duration=0.05)
    assert err.value.field == "platform"
    assert "'davsi'" in str(err.value) and "'lab400'" in str(err.value)


def test_simulate_runs_an_mca_on_the_platform_it_was_built_for(lab400):
    mca = cueing.make("classical", platform=lab400)
    # the same platform read again (a new object with an equal geometry) is accepted
    check_platform(mca, StewartPlatform.preset("lab400"))
    result = simulate(scenarios.get("step"), mca, duration=0.05)
    assert result.metadata["platform"]["name"] == "lab400"


def test_the_server_refuses_an_mca_built_for_another_platform(lab400):
    from motioncue.server.config import ServerConfig
    from motioncue.server.pipeline import CueingPipeline

    with pytest.raises(ConfigError) as err:
        CueingPipeline(ServerConfig(platform="davsi"), mca=cueing.make("classical", platform=lab400))
    assert "'davsi'" in str(err.value) and "'lab400'" in str(err.value)


# ------------------------------------------------------------------ named solver options
def test_nmpc_qp_options_are_enums_and_old_integers_convert():
    from motioncue._acados import QPWarmStart, RiccatiAlgorithm, SolverStatus
    from motioncue.cueing.nmpc import SolverOptions

    default = SolverOptions()
    # the defaults a user gets are the documented integers 1 (primal) and 1 (square-root)
    assert default.qp_warm_start is QPWarmStart.PRIMAL and default.qp_warm_start == 1
    assert default.qp_ric_alg is RiccatiAlgorithm.SQUARE_ROOT and default.qp_ric_alg == 1
    assert SolverOptions(qp_warm_start=2).qp_warm_start is QPWarmStart.PRIMAL_DUAL
    assert SolverOptions(qp_warm_start=0).qp_warm_start is QPWarmStart.COLD
    assert SolverOptions(qp_ric_alg="classical").qp_ric_alg is RiccatiAlgorithm.CLASSICAL
    for field, bad in (("qp_warm_start", 3), ("qp_warm_start", True), ("qp_ric_alg", "fast")):
        with pytest.raises(ConfigError) as err:
            SolverOptions(**{field: bad})
        assert err.value.field == f"solver.{field}"
        assert "primal (1)" in str(err.value) or "square_root (1)" in str(err.value)
    # acados' MAXITER return code, which the NMPC counts as qp_maxiter
    assert SolverStatus.MAXITER == 2


# ------------------------------------------------------------------ the C helpers as package data
@pytest.mark.parametrize("package, names", [
    ("motioncue.cueing.nmpc", ("mc_custom.c", "mc_custom.h")),
    ("motioncue.cueing.lmpc", ("lmpc_io.c", "lmpc_io.h")),
])
def test_the_c_helpers_are_package_data(package, names):
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["motioncue"]
    for name in names:
        res = resources.files(package).joinpath("csrc", name)
        assert res.is_file(), name
        assert "custom_update_function" in res.read_text()
        rel = package.removeprefix("motioncue.").replace(".", "/") + "/csrc/" + name
        assert any(fnmatch.fnmatch(rel, p) for p in patterns), f"{rel} is not declared package data"


def test_the_nmpc_solver_key_hashes_the_c_helper(monkeypatch):
    from motioncue.cueing.nmpc import acados_solver

    before = acados_solver._source_digest()
    real = acados_solver.helper_source
    monkeypatch.setattr(acados_solver, "helper_source", lambda name: real(name) + "/* changed */\n")
    assert acados_solver._source_digest() != before


def test_the_nmpc_solver_key_follows_the_code_not_its_docs(tmp_path):
    from motioncue.cueing.nmpc import acados_solver

    base = 'class C:\n    """Doc."""\n    x: float = 1.0\n    """What x is."""\n\n\ndef f(a):\n    return a + 1\n'
    variants = {
        "docs": base.replace("Doc.", "Other doc.").replace("What x is.", "x, in m") + "# a comment\n",
        "value": base.replace("1.0", "2.0"),
        "code": base.replace("a + 1", "a - 1"),
    }
    (tmp_path / "base.py").write_text(base)
    ref = acados_solver._code_of(tmp_path / "base.py")
    for name, text in variants.items():
        (tmp_path / f"{name}.py").write_text(text)
    assert acados_solver._code_of(tmp_path / "docs.py") == ref
    assert acados_solver._code_of(tmp_path / "value.py") != ref
    assert acados_solver._code_of(tmp_path / "code.py") != ref


def test_a_registered_replacement_of_a_builtin_stays(monkeypatch):
    """register("classical") before the built-in builders load is not undone when they do."""
    import sys

    monkeypatch.setattr(registry, "_BUILDERS", dict(registry._BUILDERS))
    monkeypatch.delitem(sys.modules, "motioncue.cueing.builders", raising=False)
    registry._BUILDERS.pop("classical", None)
    registry._BUILDERS.pop("lmpc", None)
    registry.register("classical")(lambda platform, dt, scenario=None, reference=None: _ToyMCA(dt))
    assert isinstance(cueing.make("classical"), _ToyMCA)
    registry._builder("lmpc")  # imports the built-in builders
    assert isinstance(cueing.make("classical"), _ToyMCA)


def test_cached_solvers_are_keyed_by_the_acados_installation(monkeypatch):
    """A generated solver links the libacados of the installation it was built against by
    path. A cache entry built in another clone's .venv failed to load once that clone was
    deleted (OSError: libacados.so: cannot open shared object file, in 33 LMPC and NMPC
    tests of a fresh clone sharing ~/.cache/motioncue): the key must tell them apart."""
    from motioncue import _acados

    monkeypatch.setenv("ACADOS_SOURCE_DIR", "/one/.venv/site-packages/acados/install")
    one = _acados.cache_key("lmpc", 1, {"a": 2})
    assert _acados.cache_key("lmpc", 1, {"a": 2}) == one
    monkeypatch.setenv("ACADOS_SOURCE_DIR", "/two/.venv/site-packages/acados/install")
    assert _acados.cache_key("lmpc", 1, {"a": 2}) != one
    assert _acados.cache_key("lmpc", 1, {"a": 3}) != _acados.cache_key("lmpc", 1, {"a": 2})
