"""An example structure hexlin builds itself: a small aluminium grillage (a panel).

The panel is a flat grillage of beams in the plane of the isolator's base joints
(``z = z_G``), ``nx`` by ``ny`` grid nodes over ``size`` (m, centred under G), pinned
at its four corners (translations fixed, rotations free). Every beam is a 3-D
Euler-Bernoulli frame element (axial, torsion, two bending planes; consistent mass) of
a square aluminium tube. Each base joint of the isolator is a node of its own, tied to
the nearest grid node by a short bracket beam (a thicker tube); an instrument (a
lumped mass) sits on a grid node near a corner. The panel's skin is a non-structural
mass shared equally by the grid nodes.

DOFs: six a node (x, y, z, rx, ry, rz, world axes, m and rad), grid nodes first
(row by row in x, then y), then the base-joint nodes in link order, with the pinned
corners' translations removed. :func:`panel` gives the matrices with a per-joint
interface and the outputs ``instrument_x, instrument_y, instrument_z``;
:func:`panel_modal` gives the same structure as its first modes (or all of them),
optionally with the truncated modes' residual flexibility (exact: the panel is grounded).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..io.files import atomic_write_all, npz_writer, text_writer
from .description import Structure, matrices, modal

#: Aluminium: Young's modulus (Pa), shear modulus (Pa), density (kg/m^3).
ALUMINIUM = (70e9, 26e9, 2700.0)


def _tube(width, wall):
    """Area, torsion constant and second moment of a square tube (m, m)."""
    inner = width - 2 * wall
    A = width ** 2 - inner ** 2
    Iy = (width ** 4 - inner ** 4) / 12
    mean = width - wall
    J = wall * mean ** 3  # thin-walled square tube: 4 A_m^2 t / perimeter
    return A, J, Iy


def _frame_element(a, b, section, material=ALUMINIUM):
    """Stiffness and consistent mass (12 x 12, global axes) of a beam from a to b."""
    E, G, rho = material
    A, J, Ib = section
    d = np.asarray(b, float) - np.asarray(a, float)
    L = float(np.linalg.norm(d))
    e1 = d / L
    up = np.array([0.0, 0.0, 1.0]) if abs(e1[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(up, e1)
    e2 /= np.linalg.norm(e2)
    e3 = np.cross(e1, e2)
    k = np.zeros((12, 12))
    ax, tor = E * A / L, G * J / L
    for i, j, v in ((0, 0, ax), (0, 6, -ax), (6, 6, ax), (3, 3, tor), (3, 9, -tor),
                    (9, 9, tor)):
        k[i, j] = k[j, i] = v
    b12, b6, b4, b2 = 12 * E * Ib / L ** 3, 6 * E * Ib / L ** 2, 4 * E * Ib / L, 2 * E * Ib / L
    # bending in the local x-y plane (v, rz) and the x-z plane (w, ry; sign flipped)
    for (v1, r1, v2, r2), sign in (((1, 5, 7, 11), 1.0), ((2, 4, 8, 10), -1.0)):
        block = np.array([[b12, sign * b6, -b12, sign * b6],
                          [sign * b6, b4, -sign * b6, b2],
                          [-b12, -sign * b6, b12, -sign * b6],
                          [sign * b6, b2, -sign * b6, b4]])
        idx = [v1, r1, v2, r2]
        k[np.ix_(idx, idx)] += block
    m = np.zeros((12, 12))
    mass = rho * A * L
    for i, j, v in ((0, 0, 1 / 3), (0, 6, 1 / 6), (6, 6, 1 / 3)):
        m[i, j] = m[j, i] = mass * v
    polar = rho * 2 * Ib * L  # torsional inertia (J_p = 2 I for a square tube)
    for i, j, v in ((3, 3, 1 / 3), (3, 9, 1 / 6), (9, 9, 1 / 3)):
        m[i, j] = m[j, i] = polar * v
    for (v1, r1, v2, r2), sign in (((1, 5, 7, 11), 1.0), ((2, 4, 8, 10), -1.0)):
        block = mass / 420 * np.array(
            [[156, sign * 22 * L, 54, -sign * 13 * L],
             [sign * 22 * L, 4 * L ** 2, sign * 13 * L, -3 * L ** 2],
             [54, sign * 13 * L, 156, -sign * 22 * L],
             [-sign * 13 * L, -3 * L ** 2, -sign * 22 * L, 4 * L ** 2]])
        idx = [v1, r1, v2, r2]
        m[np.ix_(idx, idx)] += block
    R = np.vstack([e1, e2, e3])
    T = scipy.linalg.block_diag(R, R, R, R)
    return T.T @ k @ T, T.T @ m @ T


def panel_matrices(joints=None, reference_point=None, size=(1.0, 0.8), divisions=(7, 5),
                   tube=(0.03, 0.002), bracket=(0.04, 0.004), skin_mass=4.0,
                   instrument_mass=2.0, instrument=(0.4, -0.3), sparse=False):
    """Mass and stiffness of the example grillage and where its DOFs are.

    Parameters
    ----------
    joints : array_like, shape (n_joints, 3), optional
        The isolator's base joints (space frame, m); default Hexapod 2's.
    reference_point : array_like, shape (3,), optional
        G (the panel is centred under it, in its plane); default Hexapod 2's.
    size : tuple of float
        Extent in x and y (m).
    divisions : tuple of int
        Grid nodes in x and y (>= 2 each).
    tube : tuple of float
        Width and wall of the grillage's square tubes (m).
    bracket : tuple of float
        Width and wall of the brackets from the base joints to the grid (m).
    skin_mass : float
        Non-structural mass shared by the grid nodes (kg).
    instrument_mass : float
        The instrument's lumped mass (kg).
    instrument : tuple of float
        Its (x, y) from G (m); it sits on the nearest grid node.
    sparse : bool
        Assemble ``M``, ``K`` as ``scipy.sparse`` CSR arrays (the same entries, to
        round-off of the summation order): a fine grid of tens of thousands of DOFs.

    Returns
    -------
    dict
        ``M``, ``K`` (n x n), ``joints`` (per base joint its six DOF indices),
        ``instrument`` (its x, y, z DOF indices), ``nodes`` (node positions, m).
    """
    if joints is None or reference_point is None:
        from ..description.geometry import preset
        m = preset("hexapod2")
        joints = np.array([link.base_joint for link in m.links]) if joints is None else joints
        reference_point = m.reference_point if reference_point is None else reference_point
    joints = np.asarray(joints, float)
    G = np.asarray(reference_point, float)
    nx, ny = divisions
    xs = G[0] + np.linspace(-size[0] / 2, size[0] / 2, nx)
    ys = G[1] + np.linspace(-size[1] / 2, size[1] / 2, ny)
    grid = np.array([[x, y, G[2]] for y in ys for x in xs])
    nodes = np.vstack([grid, joints])
    N = len(nodes)
    if sparse:
        return _sparse_panel(nodes, grid, joints, G, nx, ny, tube, bracket, skin_mass,
                             instrument_mass, instrument)
    K = np.zeros((6 * N, 6 * N))
    M = np.zeros((6 * N, 6 * N))

    def add(i, j, section):
        k, m = _frame_element(nodes[i], nodes[j], section)
        idx = np.r_[6 * i:6 * i + 6, 6 * j:6 * j + 6]
        K[np.ix_(idx, idx)] += k
        M[np.ix_(idx, idx)] += m
    for i, j, section in _elements(grid, joints, nx, ny, tube, bracket):
        add(i, j, section)
    for i in range(len(grid)):
        M[6 * i:6 * i + 3, 6 * i:6 * i + 3] += skin_mass / len(grid) * np.eye(3)
    target = G[:2] + np.asarray(instrument, float)
    inst = int(np.argmin(np.linalg.norm(grid[:, :2] - target, axis=1)))
    M[6 * inst:6 * inst + 3, 6 * inst:6 * inst + 3] += instrument_mass * np.eye(3)
    corners = [0, nx - 1, nx * (ny - 1), nx * ny - 1]
    fixed = {6 * c + d for c in corners for d in range(3)}
    keep = [d for d in range(6 * N) if d not in fixed]
    new = {d: k for k, d in enumerate(keep)}
    K, M = K[np.ix_(keep, keep)], M[np.ix_(keep, keep)]
    K, M = (K + K.T) / 2, (M + M.T) / 2
    return {"M": M, "K": K,
            "joints": [[new[6 * (len(grid) + j) + d] for d in range(6)]
                       for j in range(len(joints))],
            "instrument": [new[6 * inst + d] for d in range(3)], "nodes": nodes}


def _elements(grid, joints, nx, ny, tube, bracket):
    """The grillage's frame elements ``(node i, node j, section)``: the grid's tubes, then
    the brackets from the base joints to their nearest grid nodes."""
    grid_section, bracket_section = _tube(*tube), _tube(*bracket)
    for r in range(ny):
        for c in range(nx):
            i = r * nx + c
            if c + 1 < nx:
                yield i, i + 1, grid_section
            if r + 1 < ny:
                yield i, i + nx, grid_section
    for j, p in enumerate(joints):
        yield len(grid) + j, int(np.argmin(np.linalg.norm(grid - p, axis=1))), bracket_section


def _sparse_panel(nodes, grid, joints, G, nx, ny, tube, bracket, skin_mass,
                  instrument_mass, instrument) -> dict:
    """:func:`panel_matrices` assembled as sparse arrays (same elements, same order)."""
    import scipy.sparse

    N = len(nodes)
    rows, cols, kv, mv = [], [], [], []

    def add(i, j, section):
        k, m = _frame_element(nodes[i], nodes[j], section)
        idx = np.r_[6 * i:6 * i + 6, 6 * j:6 * j + 6]
        rows.append(np.repeat(idx, 12))
        cols.append(np.tile(idx, 12))
        kv.append(k.ravel())
        mv.append(m.ravel())
    for i, j, section in _elements(grid, joints, nx, ny, tube, bracket):
        add(i, j, section)
    target = G[:2] + np.asarray(instrument, float)
    inst = int(np.argmin(np.linalg.norm(grid[:, :2] - target, axis=1)))
    lumped = np.zeros(6 * N)
    for i in range(len(grid)):
        lumped[6 * i:6 * i + 3] += skin_mass / len(grid)
    lumped[6 * inst:6 * inst + 3] += instrument_mass
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    K = scipy.sparse.coo_array((np.concatenate(kv), (rows, cols)), shape=(6 * N,) * 2).tocsr()
    M = (scipy.sparse.coo_array((np.concatenate(mv), (rows, cols)), shape=(6 * N,) * 2)
         + scipy.sparse.diags_array(lumped)).tocsr()
    corners = [0, nx - 1, nx * (ny - 1), nx * ny - 1]
    fixed = {6 * c + d for c in corners for d in range(3)}
    keep = np.array([d for d in range(6 * N) if d not in fixed])
    new = {d: k for k, d in enumerate(keep)}
    K, M = K[keep][:, keep], M[keep][:, keep]
    K, M = ((X + X.T) / 2 for X in (K, M))
    return {"M": M.tocsr(), "K": K.tocsr(),
            "joints": [[new[6 * (len(grid) + j) + d] for d in range(6)]
                       for j in range(len(joints))],
            "instrument": [new[6 * inst + d] for d in range(3)], "nodes": nodes}


def panel(modal_damping=0.01, **geometry) -> Structure:
    """The example panel as matrices (per-joint interface, instrument outputs).

    Parameters
    ----------
    modal_damping : float
        Damping ratio of every mode.
    **geometry
        Passed to :func:`panel_matrices`.

    Returns
    -------
    Structure
    """
    p = panel_matrices(**geometry)
    return matrices(p["M"], p["K"], modal_damping=modal_damping, joints=p["joints"],
                    outputs={f"instrument_{c}": d for c, d in zip("xyz", p["instrument"])},
                    name="example panel")


def panel_modal(n_modes=None, modal_damping=0.01, residual=False, **geometry) -> Structure:
    """The example panel as its lowest ``n_modes`` modes (mass-normalised shapes at the
    joints and the instrument), from the same matrices as :func:`panel`.

    Parameters
    ----------
    n_modes : int, optional
        Modes kept (default all).
    modal_damping : float
        Damping ratio of every mode.
    residual : bool
        Whether to add the residual flexibility of the truncated modes, exact for this
        model: ``R = S K^-1 S^T - Phi Lambda^-1 Phi^T`` over the joint rows (6 a joint)
        and the instrument rows (the panel is pinned at its corners: K is positive
        definite, no rigid-body modes, no inertia relief needed).
    **geometry
        Passed to :func:`panel_matrices`.

    Returns
    -------
    Structure
    """
    p = panel_matrices(**geometry)
    n = p["M"].shape[0]
    last = n - 1 if n_modes is None else min(int(n_modes), n) - 1
    w2, phi = scipy.linalg.eigh(p["K"], p["M"], subset_by_index=[0, last])
    joints = np.stack([phi[j] for j in p["joints"]])
    R = None
    if residual:
        rows = [d for j in p["joints"] for d in j] + list(p["instrument"])
        pick = np.zeros((n, len(rows)))
        pick[rows, np.arange(len(rows))] = 1.0
        static = pick.T @ scipy.linalg.solve(p["K"], pick, assume_a="pos")
        retained = phi[rows] / w2 @ phi[rows].T
        R = static - retained
        # what is left is the truncated modes' sum_r phi_r phi_r^T / omega_r^2: positive
        # semi-definite, up to round-off of the subtraction (clipped, not hidden)
        sigma, U = np.linalg.eigh((R + R.T) / 2)
        R = (U * np.clip(sigma, 0, None)) @ U.T
    return modal(np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi), modal_damping, joints=joints,
                 outputs=phi[p["instrument"]],
                 output_names=[f"instrument_{c}" for c in "xyz"], name="example panel",
                 residual=R)


def write_panel(folder, n_modes=None, modal_damping=0.01, residual=True,
                band_top_hz=1000.0) -> dict:
    """Write the example panel as structure files: ``panel.toml`` (matrices,
    ``panel.npz``) and ``panel_modes.toml`` (its lowest modes, ``panel_modes.npz``, with
    the truncated modes' residual flexibility under the key ``residual``).

    Parameters
    ----------
    folder : path-like
        Where to write (created if missing; the four files are replaced all-or-nothing,
        :func:`hexlin.io.files.atomic_write_all`).
    n_modes : int, optional
        Modes kept in the modal files; default: enough for a band up to
        ``band_top_hz``, the lowest modes up to the first at or above
        :data:`hexlin.structure.convergence.MODE_MARGIN` times it (43 modes, to 1503 Hz,
        for 1 kHz; :func:`hexlin.structure.convergence.modes_for_band`).
    modal_damping : float
        Damping ratio of every mode (both files).
    residual : bool
        Whether ``panel_modes.npz`` carries the residual flexibility (see
        :func:`panel_modal`).
    band_top_hz : float
        Highest frequency the modal file is meant for (Hz), when ``n_modes`` is not given.

    Returns
    -------
    dict
        ``matrices`` and ``modal``: the paths of the two TOML files.
    """
    import os
    from pathlib import Path

    folder = Path(os.fspath(folder))
    folder.mkdir(parents=True, exist_ok=True)
    p = panel_matrices()
    if n_modes is None:
        from .convergence import modes_for_band

        w2 = scipy.linalg.eigh(p["K"], p["M"], eigvals_only=True)
        n_modes = modes_for_band(np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi), band_top_hz)
    joints = ", ".join("[" + ", ".join(map(str, j)) + "]" for j in p["joints"])
    outputs = ", ".join(f"instrument_{c} = {d}" for c, d in zip("xyz", p["instrument"]))
    matrices_toml = (
        '# The example panel (hexlin.structure.examples): matrices, per-joint interface\n'
        f'[structure]\nkind = "matrices"\nname = "example panel"\nfile = "panel.npz"\n'
        f"modal_damping = {modal_damping!r}\njoints = [{joints}]\n"
        f"outputs = {{ {outputs} }}\n")
    m = panel_modal(n_modes, modal_damping, residual=residual)
    extra = {} if m.residual is None else {"residual": m.residual}
    modes = {"frequencies_hz": np.sqrt(np.diag(m.K)) / (2 * np.pi),
             "joints": m.shapes["joints"].reshape(-1, 6, m.n), "outputs": m.shapes["outputs"],
             **extra}
    modal_toml = (
        f"# The example panel's lowest {m.n} modes"
        f"{' and their residual flexibility' if extra else ''} (hexlin.structure.examples)\n"
        f'[structure]\nkind = "modal"\nname = "example panel"\nfile = "panel_modes.npz"\n'
        f"modal_damping = {modal_damping!r}\n"
        'outputs = ["instrument_x", "instrument_y", "instrument_z"]\n')
    atomic_write_all([(folder / "panel.npz", npz_writer({"M": p["M"], "K": p["K"]}, False)),
                      (folder / "panel.toml", text_writer(matrices_toml)),
                      (folder / "panel_modes.npz", npz_writer(modes, False)),
                      (folder / "panel_modes.toml", text_writer(modal_toml))])
    return {"matrices": folder / "panel.toml", "modal": folder / "panel_modes.toml"}


__all__ = ["ALUMINIUM", "panel", "panel_matrices", "panel_modal", "write_panel"]
