"""A solver build that fails on the operator's settings is reported as the setting, not as a
missing shared library."""

import pytest

from motioncue.cueing.nmpc import NMPCConfig, NonlinearMPC, SolverOptions, uniform_steps
from motioncue.errors import ConfigError
from motioncue.platform import StewartPlatform

pytestmark = pytest.mark.acados


def test_compile_flags_the_compiler_refuses_are_named(tmp_path, monkeypatch):
    monkeypatch.setenv("MOTIONCUE_CACHE", str(tmp_path))   # the user's cache stays clean
    flags = "-O2 -fno-such-flag-xyz"
    cfg = NMPCConfig(dt=0.02, time_steps=uniform_steps(4, 0.02),
                     solver=SolverOptions(compile_flags=flags))
    platform = StewartPlatform.preset("davsi")
    for _ in range(2):   # a second attempt fails the same way, not on a half-built directory
        with pytest.raises(ConfigError) as exc:
            NonlinearMPC(cfg, platform)
        assert exc.value.field == "solver.compile_flags" and exc.value.value == flags
        assert "no-such-flag-xyz" in exc.value.expected and "\n" not in str(exc.value)
