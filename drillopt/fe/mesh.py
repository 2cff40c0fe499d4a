"""Mesh and degree-of-freedom map of the string.

DOF order (named once, here): each node carries 6 DOFs in the order
``u v w theta_x theta_y theta_z`` (axial, lateral y, lateral z, torsion, rotations about y and
z; docs/model.md section 2). Global DOF of component ``c`` at node ``n`` is ``6 n + c``; an element
between nodes ``n`` and ``n + 1`` owns the contiguous DOFs ``6 n ... 6 n + 11``. (The seed orders
an element's DOFs ``u1 v1 thz1 w1 thy1 thx1 ...``; only the naming differs.)
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from drillopt.io.case import Case, Section


class DOF(IntEnum):
    """Local index of a node's degrees of freedom."""

    U = 0
    V = 1
    W = 2
    TX = 3
    TY = 4
    TZ = 5


NDOF_NODE = 6

#: DOF components of each motion type, used to classify modes by energy share.
AXIAL_COMPONENTS = (DOF.U,)
TORSIONAL_COMPONENTS = (DOF.TX,)
LATERAL_COMPONENTS = (DOF.V, DOF.W, DOF.TY, DOF.TZ)


@dataclass(frozen=True)
class Mesh:
    """Nodes and elements of the string.

    Attributes
    ----------
    x : numpy.ndarray
        Node positions from the top (m), shape (n_nodes,).
    element_section : numpy.ndarray
        Index of the case section of each element, shape (n_elements,).
    sections : tuple of Section
        The case's sections.
    """

    x: np.ndarray
    element_section: np.ndarray
    sections: tuple[Section, ...]

    @property
    def n_nodes(self) -> int:
        return int(self.x.size)

    @property
    def n_elements(self) -> int:
        return int(self.x.size - 1)

    @property
    def n_dofs(self) -> int:
        return NDOF_NODE * self.n_nodes

    @property
    def length(self) -> float:
        return float(self.x[-1])

    @property
    def element_length(self) -> np.ndarray:
        return np.diff(self.x)

    def dof(self, node: int, component: DOF | int) -> int:
        """Global index of ``component`` at ``node`` (negative nodes count from the bit)."""
        node = int(node) % self.n_nodes
        return NDOF_NODE * node + int(component)

    def dofs(self, component: DOF | int) -> np.ndarray:
        """Global indices of ``component`` at every node."""
        return NDOF_NODE * np.arange(self.n_nodes) + int(component)

    def node_at(self, position: float, tol: float | None = None) -> int:
        """Index of the node at ``position`` (m); ValueError if there is none within ``tol``."""
        tol = 1e-6 * self.length if tol is None else tol
        i = int(np.argmin(np.abs(self.x - position)))
        if abs(self.x[i] - position) > tol:
            raise ValueError(
                f"position {position} m: no node there (nearest nodes at "
                f"{self.x[max(i - 1, 0)]:.6g} m and {self.x[min(i + 1, self.n_nodes - 1)]:.6g} m)"
            )
        return i

    def element_dofs(self, e: int) -> np.ndarray:
        """The 12 global DOFs of element ``e``."""
        return np.arange(NDOF_NODE * e, NDOF_NODE * e + 2 * NDOF_NODE)


def build_mesh(case: Case) -> Mesh:
    """Split each section into its number of equal elements (docs/model.md section 1)."""
    xs = [np.zeros(1)]
    sec_of_el = []
    x0 = 0.0
    for k, s in enumerate(case.sections):
        xs.append(x0 + s.length * np.arange(1, s.elements + 1) / s.elements)
        sec_of_el.append(np.full(s.elements, k))
        x0 += s.length
    return Mesh(
        x=np.concatenate(xs),
        element_section=np.concatenate(sec_of_el).astype(int),
        sections=case.sections,
    )
