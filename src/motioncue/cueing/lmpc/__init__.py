"""Linear MPC motion cueing with a constant eye-point box (thesis appendix C).

Modules
-------
* :mod:`.config` - typed frozen configuration (:class:`LinearMPCConfig`, :class:`LinearMPCWeights`);
* :mod:`.eyebox` - the eye-point box of C.2.2/C.4 and the eye <-> pose maps;
* :mod:`.qp` - the QP's structure and its transforms: input blocking, the split into
  independent sub-QPs, condensing;
* :mod:`.solvers` - the QP back ends (acados/HPIPM, CasADi's conic plugins);
* :mod:`.controller` - the cueing model (C.2.1), the QP of C.37 and :class:`LinearMPC`.

The imports run one way: config -> eyebox, qp; solvers -> qp; controller -> all of them.
acados and CasADi are imported only when a solver is built.
"""

from __future__ import annotations

from .config import SOLVERS, LinearMPCConfig, LinearMPCWeights
from .controller import CueingModel, LinearMPC, cueing_model, qp_structure, search_space
from .eyebox import AttitudeBounds, EyeBox, compute_eye_box
from .qp import QPStructure, blocking_matrix, condensed_qp, split_qp

__all__ = ["LinearMPC", "LinearMPCConfig", "LinearMPCWeights", "CueingModel", "cueing_model",
           "qp_structure", "QPStructure", "blocking_matrix", "condensed_qp", "split_qp",
           "AttitudeBounds", "EyeBox", "compute_eye_box", "SOLVERS", "search_space"]
