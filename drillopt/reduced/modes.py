"""Normal modes, their classification by type, and the reduced model (docs/model.md section 7).

Modes solve (K + K_stab + K_f + K_g(u_S)) phi = omega^2 (M + M_f) phi with the boundary
conditions of docs/model.md section 6 for the eigenproblem: v = w = 0 at the top and the bit, axial
and torsion free at both ends (so one axial and one torsional rigid-body mode exist; the top
rotation is imposed later through a Lagrange multiplier). Each mode is classified by the share of
its kinetic energy phi^T (M + M_f) phi in axial, torsional and lateral DOFs; the basis keeps the
rigid-body modes and the first n of each type (seed: 10 + 10 + 10 + 2), because lateral modes are
dense at low frequency and the modes cannot be taken in the order they appear. With
``[basis] lateral_selection = "collars"`` the lateral modes kept are the first n of those whose
kinetic energy lies mostly (more than :data:`COLLAR_SHARE`) in the last section, the collars of
the bottom-hole assembly (:func:`bha_shares`).

The linear model decouples into independent blocks (axial; torsional; lateral x-y; lateral x-z).
The solver finds them as connected components of the sparsity graph and solves each block on its
own: cheaper, and degenerate lateral pairs come out as pure-plane modes. A model that couples the
DOFs (one block) is solved the same way.

Setpoints change the matrices (docs/model.md section 7): with N_eff = -f_c + n_0(x) - U^2 n_1(x),
K_f proportional to U^2 and C_f = C_f(0) + U C_f'(0),

    K_r(f_c, U) = K_r0 + U^2 K_r2 - f_c K_rg,  C_r = alpha_R M_r + beta_R K_r + C_fr(U) + C_rigid,

with every piece projected once on the basis computed at the reference setpoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from drillopt.fe.assembly import FEModel
from drillopt.fe.mesh import AXIAL_COMPONENTS, DOF, LATERAL_COMPONENTS, TORSIONAL_COMPONENTS
from drillopt.io.case import Basis
from drillopt.reduced.prestress import critical_bit_force, effective_axial_force

#: Blocks up to this size are solved densely (LAPACK); larger ones with ARPACK shift-invert.
DENSE_LIMIT = 2500
#: A mode below this frequency is a rigid-body mode (Hz).
RIGID_FREQUENCY_HZ = 1e-3
TYPES = ("axial", "torsional", "lateral")
#: A lateral mode is a collar mode when more than this share of its kinetic energy lies in the
#: last section (``[basis] lateral_selection = "collars"``, docs/model.md section 7).
COLLAR_SHARE = 0.5


@dataclass(frozen=True)
class ModeSet:
    """Modes of the full FE model, sorted by frequency (plain data).

    Attributes
    ----------
    frequencies_hz : numpy.ndarray
        Natural frequencies (Hz), sign(omega^2) sqrt(|omega^2|) / (2 pi).
    shapes : numpy.ndarray
        Mass-normalised mode shapes, full DOF vectors, shape (n_dofs, n_modes).
    shares : numpy.ndarray
        Kinetic-energy shares (axial, torsional, lateral), shape (n_modes, 3).
    types : tuple of str
        "rigid", "axial", "torsional", "lateral", or "unstable" (omega^2 < 0: the setpoint is
        beyond the buckling limit; its frequency is reported negative).
    directions : tuple of str
        Dominant motion: "axial", "torsional" or "lateral" (the direction of a rigid mode).
    bha_shares : numpy.ndarray
        Share of each mode's kinetic energy in the last section, the collars of the bottom-hole
        assembly (:func:`bha_shares`), shape (n_modes,).
    """

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    shares: np.ndarray
    types: tuple[str, ...]
    directions: tuple[str, ...]
    bha_shares: np.ndarray


def system_matrices(
    fe: FEModel, bit_force: float, inlet_velocity: float | None = None
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Stiffness K + K_stab + K_f + K_g(N_eff) and mass M + M_f at a setpoint."""
    fluid = fe.fluid(inlet_velocity)
    n_eff = effective_axial_force(fe, bit_force, fluid)
    K = fe.K + fe.K_stab + fe.fluid_stiffness(fluid) + fe.geometric_stiffness(n_eff)
    M = fe.M + fe.M_f
    return K.tocsr(), M.tocsr()


def _type_masks(fe: FEModel) -> np.ndarray:
    masks = np.zeros((3, fe.n_dofs), bool)
    for t, comps in enumerate((AXIAL_COMPONENTS, TORSIONAL_COMPONENTS, LATERAL_COMPONENTS)):
        for c in comps:
            masks[t, fe.mesh.dofs(c)] = True
    return masks


def energy_shares(fe: FEModel, M: sp.spmatrix, shapes: np.ndarray) -> np.ndarray:
    """Share of phi^T M phi in axial, torsional and lateral DOFs, shape (n_modes, 3)."""
    Mphi = M @ shapes
    masks = _type_masks(fe)
    parts = np.stack([np.sum(shapes[m] * Mphi[m], axis=0) for m in masks], axis=1)
    return parts / np.sum(parts, axis=1, keepdims=True)


def bha_weights(fe: FEModel) -> np.ndarray:
    """Weight of each DOF in the last section's energy: 1 at the nodes below its top node, 1/2
    at its top node (the joint it shares with the section above), 0 above; shape (n_dofs,)."""
    mesh = fe.mesh
    top = mesh.x[-1] - mesh.sections[-1].length
    tol = 1e-9 * mesh.length
    node_w = np.where(mesh.x > top + tol, 1.0, np.where(mesh.x > top - tol, 0.5, 0.0))
    return np.repeat(node_w, fe.n_dofs // mesh.n_nodes)


def bha_shares(fe: FEModel, M: sp.spmatrix, shapes: np.ndarray) -> np.ndarray:
    """Share of phi^T M phi in the last section (the collars), shape (n_modes,).

    The kinetic energy is split over the DOFs as :func:`energy_shares` splits it by type,
    phi^T M phi = sum_i phi_i (M phi)_i, and the share sums the DOFs of the last section's
    nodes with the weights of :func:`bha_weights` (its top node counts half).
    """
    parts = shapes * (M @ shapes)
    return (bha_weights(fe) @ parts) / np.sum(parts, axis=0)


def _solve_block(
    K: sp.csr_matrix, M: sp.csr_matrix, k: int | None
) -> tuple[np.ndarray, np.ndarray]:
    n = K.shape[0]
    if n <= DENSE_LIMIT or (k is not None and k >= n - 1):
        lam, vec = sla.eigh(K.toarray(), M.toarray())
        return lam, vec
    # shift below zero so that the rigid-body modes are found and the factorisation is regular
    scale = abs(K.diagonal()).max() / abs(M.diagonal()).max()
    sigma = -1e-6 * scale
    lam, vec = spla.eigsh(K.tocsc(), k=k, M=M.tocsc(), sigma=sigma, which="LM")
    order = np.argsort(lam)
    return lam[order], vec[:, order]


def compute_modes(
    fe: FEModel,
    bit_force: float | None = None,
    inlet_velocity: float | None = None,
    basis: Basis | None = None,
) -> ModeSet:
    """All modes needed for ``basis`` (default: the case's) at a setpoint.

    Dense blocks return all their modes; ARPACK blocks return at least enough modes of every
    type the block carries, found by doubling the number requested.

    Parameters
    ----------
    fe : FEModel
        The FE model.
    bit_force, inlet_velocity : float, optional
        Setpoint (defaults: the case's operating point and flow).
    basis : Basis, optional
        Mode counts and the lateral selection (default: the case's).

    Returns
    -------
    ModeSet
    """
    case = fe.case
    basis = case.basis if basis is None else basis
    f_c = case.operating_point.bit_force if bit_force is None else bit_force
    K, M = system_matrices(fe, f_c, inlet_velocity)
    free = fe.free
    Kf, Mf = K[free][:, free], M[free][:, free]
    graph = (abs(Kf) + abs(Mf)).tocsr()
    n_comp, labels = csgraph.connected_components(graph, directed=False)
    masks = _type_masks(fe)[:, free]
    want = np.array([basis.axial, basis.torsional, basis.lateral])
    collars = basis.lateral_selection == "collars"
    lams, vecs = [], []
    for c in range(n_comp):
        idx = np.flatnonzero(labels == c)
        carries = masks[:, idx].any(axis=1)
        need = int(np.sum(want[carries])) + basis.rigid
        if need == 0:
            continue
        Kc, Mc = Kf[idx][:, idx], Mf[idx][:, idx]
        k = min(idx.size - 1, max(2 * need + 10, 20))
        while True:
            lam, v = _solve_block(Kc, Mc, k)
            full = np.zeros((fe.n_dofs, lam.size))
            full[free[idx]] = v
            shares = energy_shares(fe, M, full)
            is_rigid = np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi) < RIGID_FREQUENCY_HZ
            of_type = [~is_rigid & (shares.argmax(1) == t) for t in range(3)]
            if collars:  # enough lateral modes mostly in the collars
                of_type[2] &= bha_shares(fe, M, full) > COLLAR_SHARE
            counts = np.array([np.sum(m) for m in of_type])
            enough = np.all((counts >= want) | ~carries)
            if enough or lam.size >= idx.size - 1:
                break
            k = min(idx.size - 1, 2 * k)
        lams.append(lam)
        vecs.append(full)
    lam = np.concatenate(lams)
    shapes = np.concatenate(vecs, axis=1)
    order = np.argsort(lam, kind="stable")
    lam, shapes = lam[order], shapes[:, order]
    # signed frequency: negative for omega^2 < 0 (a buckled, unstable setpoint)
    freq = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
    shares = energy_shares(fe, M, shapes)
    directions = tuple(TYPES[i] for i in shares.argmax(axis=1))
    types = tuple(_mode_type(f, d) for f, d in zip(freq, directions, strict=True))
    return ModeSet(freq, shapes, shares, types, directions, bha_shares(fe, M, shapes))


def _mode_type(freq_hz: float, direction: str) -> str:
    """Type of a mode from its signed frequency and dominant direction.

    "unstable" for omega^2 < 0 beyond round-off (lateral modes have no rigid-body motion under
    the boundary conditions of docs/model.md section 6), "rigid" near zero, else the direction.
    """
    if freq_hz <= -RIGID_FREQUENCY_HZ or (freq_hz < 0 and direction == "lateral"):
        return "unstable"
    if abs(freq_hz) < RIGID_FREQUENCY_HZ:
        return "rigid"
    return direction


def select_modes(modes: ModeSet, basis: Basis) -> np.ndarray:
    """Indices into ``modes`` of the basis: rigid modes, then the first n of each type.

    The lateral modes are the first ``basis.lateral`` by frequency (``lateral_selection =
    "lowest"``), or the first of those with more than :data:`COLLAR_SHARE` of their kinetic
    energy in the last section (``"collars"``; ``modes.bha_shares``). Ranking the lateral modes
    by that share alone would take the mesh's highest modes (above 3.5 Hz every mode of the seed
    lies in its stiff collars; docs/model.md section 7), so the collar modes are taken from the
    lowest up.

    Raises
    ------
    ValueError
        If the model has fewer modes of a type (or collar modes) than the basis asks for.
    """
    picked: list[int] = []
    for t, n in (
        ("rigid", basis.rigid),
        ("axial", basis.axial),
        ("torsional", basis.torsional),
        ("lateral", basis.lateral),
    ):
        idx = [i for i, ty in enumerate(modes.types) if ty == t]
        what = f"the {t} modes this mesh has"
        if t == "lateral" and basis.lateral_selection == "collars":
            idx = [i for i in idx if modes.bha_shares[i] > COLLAR_SHARE]
            what = (
                f"the lateral modes of this mesh with more than {COLLAR_SHARE:g} of their "
                "kinetic energy in the last section"
            )
        if len(idx) < n:
            raise ValueError(f"basis.{t}: got {n}, expected at most {len(idx)} ({what})")
        picked.extend(idx[:n])
    # rigid modes first, torsional then axial (the order the stored references have): their
    # frequencies are round-off (~1e-8 Hz), so ordering them by frequency made the basis'
    # column order depend on the LAPACK build
    rank = {"torsional": 0, "axial": 1, "lateral": 2}

    def key(i: int):
        if modes.types[i] == "rigid":
            return (0, rank[modes.directions[i]], 0.0, i)
        return (1, 0, modes.frequencies_hz[i], i)

    return np.array(sorted(picked, key=key), dtype=int)


@dataclass(frozen=True)
class ReducedModel:
    """Reduced matrices on a fixed modal basis, as affine functions of the setpoints.

    Everything is plain NumPy data (no CasADi handles), so the object pickles and saves.

    Attributes
    ----------
    frequencies_hz, types, directions, shares
        Of the selected modes at the reference setpoint.
    phi : numpy.ndarray
        Basis, full DOF vectors, shape (n_dofs, n_modes), mass-normalised: phi^T (M + M_f) phi = I.
    reference_bit_force, reference_inlet_velocity : float
        Setpoint at which the basis was computed (N, m/s).
    mass : numpy.ndarray
        M_r = phi^T (M + M_f) phi.
    stiffness_0, stiffness_u2, stiffness_fc : numpy.ndarray
        K_r(f_c, U) = stiffness_0 + U^2 stiffness_u2 - f_c stiffness_fc.
    fluid_damping_0, fluid_damping_u : numpy.ndarray
        phi^T C_f phi = fluid_damping_0 + U fluid_damping_u.
    rigid_damping : numpy.ndarray
        c_1, c_2 on the rigid-body modes: c phi_r(bit)^2 on their diagonal entries.
    rayleigh_mass, rayleigh_stiffness : float
        alpha_R, beta_R.
    dof_rows : dict of str to numpy.ndarray
        Rows of phi for later use: "bit_axial", "bit_torsion", "top_axial", "top_torsion"
        (shape (n_modes,)), "lateral_v", "lateral_w" (shape (n_nodes, n_modes)).
    node_x : numpy.ndarray
        Node positions (m).
    shear : bool
        Whether the FE model had Timoshenko (True) or Euler-Bernoulli shape functions.
    lateral_selection : str
        How the lateral modes were picked (``Basis.lateral_selection``).
    stiffness_stab : numpy.ndarray or None
        phi^T K_stab phi, the stabilizers' springs on the basis (a part of ``stiffness_0``):
        a factor s on their stiffness adds (s - 1) stiffness_stab (the fixed basis).
    """

    frequencies_hz: np.ndarray
    types: tuple[str, ...]
    directions: tuple[str, ...]
    shares: np.ndarray
    phi: np.ndarray
    reference_bit_force: float
    reference_inlet_velocity: float
    mass: np.ndarray
    stiffness_0: np.ndarray
    stiffness_u2: np.ndarray
    stiffness_fc: np.ndarray
    fluid_damping_0: np.ndarray
    fluid_damping_u: np.ndarray
    rigid_damping: np.ndarray
    rayleigh_mass: float
    rayleigh_stiffness: float
    dof_rows: dict[str, np.ndarray] = field(repr=False)
    node_x: np.ndarray = field(repr=False)
    shear: bool = True
    lateral_selection: str = "lowest"
    stiffness_stab: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_modes(self) -> int:
        return int(self.phi.shape[1])

    def stiffness(self, bit_force, inlet_velocity):
        """K_r at a setpoint; works with floats, NumPy arrays and CasADi symbols."""
        return (
            self.stiffness_0 + inlet_velocity**2 * self.stiffness_u2 - bit_force * self.stiffness_fc
        )

    def damping(self, bit_force, inlet_velocity):
        """C_r = alpha_R M_r + beta_R K_r + phi^T C_f phi + C_rigid (docs/model.md section 7)."""
        return (
            self.rayleigh_mass * self.mass
            + self.rayleigh_stiffness * self.stiffness(bit_force, inlet_velocity)
            + self.fluid_damping_0
            + inlet_velocity * self.fluid_damping_u
            + self.rigid_damping
        )


#: the shift sigma of (K + sigma M) psi = e_top, in (rad/s)^2: it makes the free string's
#: stiffness invertible; psi's rigid part is removed afterwards, so its value only scales psi
ATTACHMENT_SHIFT = 1e-2


def top_attachment(fe: FEModel, phi: np.ndarray, bit_force: float, inlet_velocity: float):
    """The top-torque attachment vector of a basis (docs/model.md section 11).

    A free-interface modal basis represents a torque applied at the top through modes whose
    shapes all have zero twist rate there, so a truncated basis misses the string's residual
    compliance at the top (of the order of 2 L / (pi^2 n_t) of pipe for n_t torsional modes)
    and a controlled top drive sees a stiffer string (its reflection coefficient is off by
    several per cent at 1-2 Hz with 80 modes on 8 km). The classical remedy (Craig and Chang's
    residual flexibility, an attachment mode) adds the static response psi to a unit torque at
    the top: (K + sigma M) psi = e_top, then made M-orthogonal to every column of ``phi`` and
    M-normalised. Since K phi_i = w_i^2 M phi_i for the modes, psi is K-orthogonal to them too:
    the reduced mass stays the identity and the reduced stiffness keeps the modes' block.
    """
    K, M = system_matrices(fe, bit_force, inlet_velocity)
    e = np.zeros(K.shape[0])
    e[fe.mesh.dof(0, DOF.TX)] = 1.0
    psi = spla.splu((K + ATTACHMENT_SHIFT * M).tocsc()).solve(e)
    for _ in range(2):  # Gram-Schmidt in the M inner product, twice for round-off
        psi = psi - phi @ (phi.T @ (M @ psi))
    norm = float(np.sqrt(psi @ (M @ psi)))
    if not norm > 0:
        raise ValueError("basis.top_attachment: the top's static response lies in the basis")
    return psi / norm


def reduce(
    fe: FEModel,
    bit_force: float | None = None,
    inlet_velocity: float | None = None,
    basis: Basis | None = None,
    modes: ModeSet | None = None,
) -> ReducedModel:
    """Compute the modal basis at a reference setpoint and project every matrix piece on it.

    Parameters
    ----------
    fe : FEModel
        The FE model.
    bit_force, inlet_velocity : float, optional
        Reference setpoint (defaults: the case's).
    basis : Basis, optional
        Mode counts (default: the case's).
    modes : ModeSet, optional
        Modes already computed at this setpoint (avoids a second eigen-solve).

    Returns
    -------
    ReducedModel
    """
    case = fe.case
    basis = case.basis if basis is None else basis
    f_c = case.operating_point.bit_force if bit_force is None else float(bit_force)
    u_ref = case.fluid.inlet_velocity if inlet_velocity is None else float(inlet_velocity)
    if modes is None:
        modes = compute_modes(fe, f_c, u_ref, basis)
    n_unstable = modes.types.count("unstable")
    if n_unstable:
        f_cr = critical_bit_force(fe, fe.fluid(u_ref))
        raise ValueError(
            f"bit_force: got {f_c:.6g} N, expected less than the critical bit force "
            f"{f_cr:.6g} N at inlet velocity {u_ref:.3g} m/s: the string is buckled there "
            f"({n_unstable} unstable lateral modes), so no basis is built about that state"
        )
    sel = select_modes(modes, basis)
    phi = modes.shapes[:, sel]
    freqs, shares = modes.frequencies_hz[sel], modes.shares[sel]
    types = tuple(modes.types[i] for i in sel)
    directions = tuple(modes.directions[i] for i in sel)
    if basis.top_attachment:
        psi = top_attachment(fe, phi, f_c, u_ref)
        phi = np.column_stack([phi, psi])
        Kr, Mr = system_matrices(fe, f_c, u_ref)
        freqs = np.append(freqs, np.sqrt(max(psi @ (Kr @ psi), 0.0)) / (2 * np.pi))
        shares = np.vstack([shares, energy_shares(fe, Mr, psi[:, None])])
        types, directions = (*types, "attachment"), (*directions, "torsional")

    def proj(A: sp.spmatrix) -> np.ndarray:
        return phi.T @ (A @ phi)

    fl0, fl1 = fe.fluid(0.0), fe.fluid(1.0)
    n0 = effective_axial_force(fe, 0.0, fl0)  # gravity and buoyancy, no flow, f_c = 0
    n1 = effective_axial_force(fe, 0.0, fl1) - n0  # friction part per (m/s)^2
    K0 = fe.K + fe.K_stab + fe.geometric_stiffness(n0)
    K2 = fe.geometric_stiffness(n1) + fe.fluid_stiffness(fl1)
    Cf0 = fe.fluid_damping(fl0)
    Cf1 = fe.fluid_damping(fl1) - Cf0
    mesh = fe.mesh
    rows = {
        "bit_axial": phi[mesh.dof(-1, DOF.U)],
        "bit_torsion": phi[mesh.dof(-1, DOF.TX)],
        "top_axial": phi[mesh.dof(0, DOF.U)],
        "top_torsion": phi[mesh.dof(0, DOF.TX)],
        "lateral_v": phi[mesh.dofs(DOF.V)],
        "lateral_w": phi[mesh.dofs(DOF.W)],
    }
    c_rigid = np.zeros(phi.shape[1])
    for j, (t, d) in enumerate(zip(types, directions, strict=True)):
        if t == "rigid" and d == "axial":
            c_rigid[j] = case.damping.rigid_axial * rows["bit_axial"][j] ** 2
        elif t == "rigid" and d == "torsional":
            c_rigid[j] = case.damping.rigid_torsional * rows["bit_torsion"][j] ** 2
    return ReducedModel(
        frequencies_hz=freqs,
        types=types,
        directions=directions,
        shares=shares,
        phi=phi,
        reference_bit_force=f_c,
        reference_inlet_velocity=u_ref,
        mass=proj(fe.M + fe.M_f),
        stiffness_0=proj(K0),
        stiffness_u2=proj(K2),
        stiffness_fc=proj(fe.unit_geometric_stiffness()),
        fluid_damping_0=proj(Cf0),
        fluid_damping_u=proj(Cf1),
        rigid_damping=np.diag(c_rigid),
        rayleigh_mass=case.damping.rayleigh_mass,
        rayleigh_stiffness=case.damping.rayleigh_stiffness,
        dof_rows=rows,
        node_x=mesh.x.copy(),
        shear=bool(fe.shear),
        lateral_selection=basis.lateral_selection,
        stiffness_stab=proj(fe.K_stab) if fe.K_stab.nnz else None,
    )


def basis_frequency_error(
    fe: FEModel, reduced: ReducedModel, bit_force: float, inlet_velocity: float
) -> np.ndarray:
    """Relative error of the fixed basis' frequencies against a fresh eigen-solve.

    At the setpoint (bit_force, inlet_velocity) the reduced pencil (K_r, M_r) is solved and its
    elastic frequencies compared with those of the same modes (same type and rank) of a new
    full solve (docs/model.md section 7). Rigid modes are left out. Returns |f_r - f| / f per mode.
    """
    keep_modes = [i for i, t in enumerate(reduced.types) if t != "attachment"]
    ix = np.ix_(keep_modes, keep_modes)
    lam = sla.eigh(
        reduced.stiffness(bit_force, inlet_velocity)[ix], reduced.mass[ix], eigvals_only=True
    )
    f_red = np.sqrt(np.maximum(lam, 0)) / (2 * np.pi)
    basis = Basis(
        axial=sum(t == "axial" for t in reduced.types),
        torsional=sum(t == "torsional" for t in reduced.types),
        lateral=sum(t == "lateral" for t in reduced.types),
        rigid=sum(t == "rigid" for t in reduced.types),
        lateral_selection=reduced.lateral_selection,
    )
    fresh = compute_modes(fe, bit_force, inlet_velocity, basis)
    f_new = np.sort(fresh.frequencies_hz[select_modes(fresh, basis)])
    keep = f_new >= RIGID_FREQUENCY_HZ
    return np.abs(np.sort(f_red)[keep] - f_new[keep]) / f_new[keep]
