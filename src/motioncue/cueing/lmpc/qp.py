"""The QP of the linear MPC: its structure, input blocking, exact splitting and condensing.

Shared by :mod:`motioncue.cueing.lmpc.controller` (which builds the QP of thesis C.37 from its cueing
model and eye box) and :mod:`motioncue.cueing.lmpc.solvers` (the back ends that solve it);
it imports neither. The names are re-exported by :mod:`motioncue.cueing.lmpc`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import positive_int
from ...errors import ConfigError

__all__ = ["blocking_matrix", "block_lengths", "QPStructure", "split_qp", "condensed_qp"]


def blocking_matrix(lengths) -> np.ndarray:
    """Blocking matrix T (C.11-C.12) of contiguous blocks of ``lengths`` samples.

    >>> blocking_matrix([1, 1, 3]).astype(int).tolist()      # C.12
    [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1]]
    """
    lengths = [positive_int("blocking length", int(m)) for m in lengths]
    T = np.zeros((sum(lengths), len(lengths)))
    np.put_along_axis(T, np.repeat(np.arange(len(lengths)), lengths)[:, None], 1.0, axis=1)
    return T


def block_lengths(T, n: int) -> tuple[int, ...]:
    """Validate a blocking matrix (n rows, 0/1, one 1 per row, contiguous) -> block lengths."""
    T = np.asarray(T, dtype=float)
    want = f"an {n} x N' matrix of 0/1 with one 1 per row, in contiguous increasing blocks"
    if T.ndim != 2 or T.shape[0] != n or not np.all((T == 0) | (T == 1)) or \
            not np.all(T.sum(axis=1) == 1):
        raise ConfigError("lmpc.blocking", getattr(T, "shape", T), want)
    col = T.argmax(axis=1)
    if col[0] != 0 or np.any(np.diff(col) < 0) or np.any(np.diff(col) > 1) or \
            col[-1] != T.shape[1] - 1:
        raise ConfigError("lmpc.blocking", col.tolist(), want)
    return tuple(int(v) for v in np.bincount(col))


@dataclass(frozen=True)
class QPStructure:
    """Everything that defines the QP except ``x0`` and the reference.

    Model ``x+ = Ad x + Bd u``. Sample ``k`` (0..N) has the cost vector ``z_k = Cz x_k + Dz u_k``
    (``u_N = 0``) weighted by ``Q`` (``Q_terminal`` at N) and constrained outputs
    ``c_k = Cc x_k + Dc u_k`` in ``[c_lo, c_hi]``; inputs lie in ``[u_lo, u_hi]`` and
    ``u_k = u'_{block(k)}`` with blocks of ``lengths`` samples.
    """

    Ad: np.ndarray
    Bd: np.ndarray
    lengths: tuple[int, ...]
    Cz: np.ndarray
    Dz: np.ndarray
    Q: np.ndarray
    Q_terminal: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    u_lo: np.ndarray
    u_hi: np.ndarray

    @property
    def N(self) -> int:
        return sum(self.lengths)

    @property
    def T(self) -> np.ndarray:
        return blocking_matrix(self.lengths)

    def subproblem(self, xs, us, zs, cs) -> QPStructure:
        """The QP restricted to states ``xs``, inputs ``us``, cost rows ``zs``, bounds ``cs``."""
        ix = np.ix_
        return QPStructure(self.Ad[ix(xs, xs)], self.Bd[ix(xs, us)], self.lengths,
                           self.Cz[ix(zs, xs)], self.Dz[ix(zs, us)], self.Q[ix(zs, zs)],
                           self.Q_terminal[ix(zs, zs)], self.Cc[ix(cs, xs)], self.Dc[ix(cs, us)],
                           self.c_lo[cs], self.c_hi[cs], self.u_lo[us], self.u_hi[us])


def split_qp(qp: QPStructure, tol: float = 0.0):
    """Independent sub-QPs: connected components of states, inputs, cost and bound rows.

    Two variables are coupled when a matrix entry links them (``|entry| > tol``). The cueing
    model falls apart into pitch-surge, roll-sway, heave and yaw (the four groups of thesis C.3).

    Returns
    -------
    list of (QPStructure, xs, us, zs, cs)
        Each sub-QP with the indices it takes from the full problem.
    """
    nx, nu, nz, nc = qp.Ad.shape[0], qp.Bd.shape[1], qp.Cz.shape[0], qp.Cc.shape[0]
    off = np.cumsum([0, nx, nu, nz])                 # node ids: states, inputs, z rows, c rows
    parent = list(range(off[-1] + nc))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def link(M, ro, co):
        for r, c in zip(*np.nonzero(np.abs(M) > tol)):
            parent[find(ro + r)] = find(co + c)

    for M, ro, co in ((qp.Ad, 0, 0), (qp.Bd, 0, off[1]), (qp.Cz, off[2], 0),
                      (qp.Dz, off[2], off[1]), (qp.Q, off[2], off[2]), (qp.Cc, off[3], 0),
                      (qp.Dc, off[3], off[1])):
        link(M, ro, co)
    roots = np.array([find(i) for i in range(len(parent))])
    groups = []
    for root in dict.fromkeys(roots[off[1]:off[2]]):  # one group per input component
        mask = roots == root
        idx = [np.nonzero(mask[off[k]:off[k + 1] if k < 3 else None])[0] for k in range(4)]
        groups.append((qp.subproblem(*idx), *idx))
    return groups


def condensed_qp(qp: QPStructure):
    """Dense prediction matrices of the blocked QP (batch form).

    Returns ``(Phi, Gamma, Psi, Pc, Gc)``: the stacked cost vectors ``Z = Phi x0 + Gamma U'``
    ((N+1) nz rows), the stacked constrained outputs ``C = Pc x0 + Gc U'`` and ``U = Psi U'``
    (per-sample inputs); the cost is ``(Z - R)' W (Z - R)`` with ``W = blockdiag(Q.., Q_N)``.
    """
    N, nx, nu = qp.N, qp.Ad.shape[0], qp.Bd.shape[1]
    powers = [np.eye(nx)]
    for _ in range(N):
        powers.append(qp.Ad @ powers[-1])
    AB = [p @ qp.Bd for p in powers]

    def stack(Cy, Dy):
        ny = Cy.shape[0]
        Phi = np.vstack([Cy @ powers[k] for k in range(N + 1)])
        G = np.zeros(((N + 1) * ny, N * nu))
        for k in range(N + 1):
            for i in range(k):
                G[k * ny:(k + 1) * ny, i * nu:(i + 1) * nu] = Cy @ AB[k - 1 - i]
            if k < N:
                G[k * ny:(k + 1) * ny, k * nu:(k + 1) * nu] += Dy
        return Phi, G

    Psi = np.kron(qp.T, np.eye(nu))
    Phi, G = stack(qp.Cz, qp.Dz)
    Pc, Gc = stack(qp.Cc, qp.Dc)
    return Phi, G @ Psi, Psi, Pc, Gc @ Psi
