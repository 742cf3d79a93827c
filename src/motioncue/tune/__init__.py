"""Search an MCA's parameters on a set of drives (`motioncue tune`).

- :mod:`motioncue.cueing.search_space`: declared search spaces (:class:`Param`, :class:`SearchSpace`) and their
  validation; each MCA declares its own next to its config (``search_space()`` in
  ``motioncue.cueing.washout.classical``, ``optimal``, ``adaptive`` and ``motioncue.cueing.lmpc``; the NMPC's in
  :mod:`.nmpc_space`).
- :mod:`.objective`: the score (perceived RMSE per judged channel over the null MCA's, plus
  a wrong-cue (false or spurious) penalty; infeasible trials pruned).
- :mod:`.runner`: the seeded Optuna study in a journal file, trials in process or on Dask.
- :mod:`.fit`: one MCA fitted to one drive (:func:`~.fit.fit_to_drive`, ``compare --fit
  drive``; :func:`~.fit.fit_classical`).
- :mod:`.report`: the table and the HTML page; :mod:`.preset`: preset TOML files.
"""

from __future__ import annotations

from .objective import ObjectiveWeights, TuneProblem, evaluate
from .runner import TuneResult, run_tune
from ..cueing.search_space import Param, SearchSpace

__all__ = ["Param", "SearchSpace", "ObjectiveWeights", "TuneProblem", "TuneResult", "evaluate",
           "run_tune", "search_space", "MCA_SPACES"]

#: MCAs with a declared search space.
MCA_SPACES = ("classical", "optimal", "adaptive", "lmpc", "nmpc")


def search_space(mca: str) -> SearchSpace:
    """The declared search space of ``mca`` (one of :data:`MCA_SPACES`)."""
    from .._validate import choice

    choice("--mca", mca, MCA_SPACES)
    if mca == "nmpc":
        from .nmpc_space import search_space as nmpc

        return nmpc()
    import importlib

    module = "lmpc" if mca == "lmpc" else f"washout.{mca}"
    return importlib.import_module(f"motioncue.cueing.{module}").search_space()
