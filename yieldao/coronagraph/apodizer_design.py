"""APLC apodizer optimisation posed as a linear program (cvxpy).

Formulation of Zimmerman et al. 2016 (JATIS 2, 011012) and N'Diaye et al. 2016 (ApJ
818, 163), as used for the LUVOIR-A APLC designs the paper relies on (section 2.3,
``subsec:Modal_Contrast``): the science-plane field of the compact model is *linear* in
the apodizer transmission A, E = G A, and so is the unocculted peak amplitude
p = h . A. The program

    maximise    sum(P A)                                (apodizer transmission)
    subject to  |Re E_k(u) +- Im E_k(u)| <= sqrt(c) p  for every dark-hole pixel u and
                                                        every wavelength k,
                0 <= A <= 1,

bounds the normalised intensity |E/p|^2 by c (the four half-planes form a square
inscribed in the circle of radius sqrt(c) p). Symmetries of the pupil reduce the size:
with a pupil symmetric in x (LUVOIR-A, struts included) the apodizer is taken
symmetric, A(x, y) = A(-x, y); then E(u, v) = E(-u, v), and since the Lyot-plane field
is real E(-u, -v) = conj E(u, v), so only the quadrant u > 0, v > 0 of the dark hole is
constrained. ``symmetry="xy"`` (pupil also symmetric in y, e.g. LUVOIR-A without struts)
halves the variables again.

The dense LP grows as (variables ~ N^2 / 2) x (constraints ~ 4 n_wl x dark-hole pixels / 4):
measure with :func:`lp_size` before choosing N; benchmarks/coronagraph.py records it.
Measured on the shared 2-core machine (HiGHS, xy symmetry, 10 % band, 5 wavelengths,
2 px per lambda0/D, 4120 constraints): 32 px 196 variables, solve 7 s; 48 px 426, 18 s;
64 px 750, 30 s; 128 px with 2 x 2 cells 752, 35-63 s (build 27 s). x symmetry alone
doubles the variables and the rows (complex field): 32 px took 25 s. A full-resolution
128-pixel design (~2800 variables) was not attempted (estimated > 5 min).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._solvers import quiet_highs
from ..defaults import CoronagraphParams
from ..errors import InputError, check_choice, check_in_range, check_integer
from .aplc import band_wavelengths_m, dark_hole_mask, make_aplc

__all__ = ["ApodizerDesign", "design_apodizer", "lp_size"]


@dataclass(frozen=True)
class ApodizerDesign:
    """Result of :func:`design_apodizer`.

    Attributes
    ----------
    apodizer : (N, N) float64
        Transmission in [0, 1] (zero outside the pupil).
    contrast_target : float
        The LP's bound c on the normalised intensity in the dark hole.
    transmission : float
        sum(P A) / sum(P): the LP objective, normalised.
    n_variables, n_constraints : int
        Size of the dense LP (bounds not counted).
    block : int
        Apodizer cell size in pupil pixels.
    build_time_s, solve_time_s : float
        Wall time to assemble G and to solve the LP.
    solver, status : str
    symmetry : str
    """

    apodizer: np.ndarray
    contrast_target: float
    transmission: float
    n_variables: int
    n_constraints: int
    build_time_s: float
    solve_time_s: float
    solver: str
    status: str
    symmetry: str
    block: int = 1


def _block_sum(a: np.ndarray, block: int) -> np.ndarray:
    n = a.shape[0] // block
    return a.reshape(n, block, n, block).sum(axis=(1, 3))


def _variables(pupil: np.ndarray, symmetry: str, block: int = 1):
    """Orbits of apodizer cells under the symmetry, on the grid of block x block cells.

    Returns (rows, cols), each (orbit size, n_variables), indices on the cell grid.
    """
    cells = _block_sum(pupil, block)
    n = cells.shape[0]
    half = n // 2
    ii, jj = np.nonzero(cells > 0)
    if symmetry == "none":
        keep = np.ones(ii.size, bool)
    elif symmetry == "x":
        keep = jj < half
    else:
        keep = (jj < half) & (ii < half)
    ii, jj = ii[keep], jj[keep]
    orbit_i = [ii]
    orbit_j = [jj]
    if symmetry in ("x", "xy"):
        orbit_i.append(ii)
        orbit_j.append(n - 1 - jj)
    if symmetry == "xy":
        orbit_i += [n - 1 - ii, n - 1 - ii]
        orbit_j += [jj, n - 1 - jj]
    return np.stack(orbit_i), np.stack(orbit_j)


def _auto_symmetry(pupil: np.ndarray, symmetry: str) -> str:
    """Resolve ``"auto"``: the largest symmetry group the pupil has ("xy", "x", "none")."""
    if symmetry != "auto":
        return symmetry
    tol = 1e-9
    sym_x = np.abs(pupil - pupil[:, ::-1]).max() <= tol
    sym_y = np.abs(pupil - pupil[::-1, :]).max() <= tol
    return "xy" if sym_x and sym_y else ("x" if sym_x else "none")


def _check_symmetry(pupil: np.ndarray, symmetry: str):
    tol = 1e-9
    if symmetry in ("x", "xy") and np.abs(pupil - pupil[:, ::-1]).max() > tol:
        raise InputError(f"symmetry={symmetry!r} needs a pupil symmetric in x "
                         f"(max |P - P[:, ::-1]| = {np.abs(pupil - pupil[:, ::-1]).max():.3g}); "
                         "use symmetry='none'")
    if symmetry == "xy" and np.abs(pupil - pupil[::-1, :]).max() > tol:
        raise InputError("symmetry='xy' needs a pupil symmetric in y too; use 'x'")


def _design_model(pupil, params, image_sampling):
    """Clear-apodizer model on the design band and constraint grid."""
    q = params.design_image_sampling_px_per_lod if image_sampling is None else image_sampling
    half = params.dark_hole_outer_lod + 1.0 / q
    wl = band_wavelengths_m(params.band_center_m, params.design_bandwidth_fraction,
                            params.design_n_wavelengths)
    return make_aplc(pupil, None, params, wavelengths_m=wl, image_sampling_px_per_lod=q,
                     image_half_width_lod=half)


def _constraint_pixels(model, params, symmetry):
    u = model.image_lod
    dh = dark_hole_mask(u, params.dark_hole_inner_lod, params.dark_hole_outer_lod)
    if symmetry != "none":
        dh &= (u[None, :] > 0) & (u[:, None] > 0)
    return dh


def _check_block(pupil: np.ndarray, block: int) -> int:
    block = check_integer("block", block, 1, pupil.shape[0])
    if pupil.shape[0] % block or (pupil.shape[0] // block) % 2:
        raise InputError(f"block = {block} must divide the pupil size {pupil.shape[0]} "
                         "into an even number of cells")
    return block


def lp_size(pupil: np.ndarray, params: CoronagraphParams = CoronagraphParams(),
            symmetry: str = "auto", image_sampling: float | None = None,
            block: int = 1) -> tuple[int, int]:
    """(n_variables, n_constraints) of the LP for a pupil, without building it.

    The constraint count assumes a complex field (4 rows per pixel and wavelength); with
    ``symmetry="xy"`` the field is real and half of them are dropped.
    """
    check_choice("symmetry", symmetry, ("auto", "none", "x", "xy"))
    pupil = np.asarray(pupil, float)
    symmetry = _auto_symmetry(pupil, symmetry)
    block = _check_block(pupil, block)
    model = _design_model(pupil, params, image_sampling)
    n_dh = int(_constraint_pixels(model, params, symmetry).sum())
    n_var = _variables(pupil, symmetry, block)[0].shape[1]
    per_pixel = 2 if symmetry == "xy" else 4
    return n_var, per_pixel * n_dh * model.n_wavelengths


def design_apodizer(pupil_transmission: np.ndarray,
                    params: CoronagraphParams = CoronagraphParams(), *,
                    contrast: float | None = None, image_sampling: float | None = None,
                    symmetry: str = "auto", block: int = 1, solver: str | None = None,
                    objective: str | None = None, solver_options: dict | None = None,
                    chunk: int = 128, verbose: bool = False) -> ApodizerDesign:
    """Optimise a grey APLC apodizer for ``pupil_transmission`` by linear programming.

    Parameters
    ----------
    pupil_transmission : (N, N) float
        Entrance pupil at the design resolution (N sets the LP size).
    params : CoronagraphParams
        Mask, Lyot stop, dark hole (paper section 2.3) and the design band
        (``design_bandwidth_fraction``, ``design_n_wavelengths``) and contrast.
    contrast : float, optional
        Bound c on the normalised intensity (default ``params.design_contrast``).
    image_sampling : float, optional
        Constraint-grid sampling [px per lambda0/D] (default
        ``params.design_image_sampling_px_per_lod``; 2 = Nyquist for the intensity).
    symmetry : {"auto", "x", "xy", "none"}
        Pupil symmetry exploited (see module docstring); "auto" takes the largest the
        pupil has (LUVOIR-A: "xy" without struts, "x" with them).
    block : int
        Apodizer cells of ``block x block`` pupil pixels: the LP has the size of an
        N/block design while the propagation (hence the constraints) is exact at the full
        pupil resolution N -- the coarse apodizer is then valid on the fine pupil as is.
    solver : str, optional
        cvxpy solver name, "HIGHS" (default) or "CLARABEL".
    objective : {"transmission", "peak"}, optional
        What the LP maximises (default ``params.design_objective``):
        ``"transmission"`` = sum(P A), the apodizer transmission
        (Zimmerman et al. 2016; the shipped 10 % design); ``"peak"`` = sum(P A L), the
        on-axis amplitude of the unocculted PSF behind the Lyot stop L, i.e. the square
        root of the planet's peak intensity -- the figure the core throughput follows.
        "transmission" rewards light the Lyot stop then blocks (the pupil rim outside
        98.2 % of 13.5 m), where it costs the constraints nothing; at 20 % bandwidth it
        put nearly all its transmission there (measured, see the 20 % design record).
    solver_options : dict, optional
        Passed to cvxpy's ``solve`` (e.g. ``{"highs_options": {"solver": "ipm"}}``).
    chunk : int
        Basis images propagated at once while assembling G.

    Returns
    -------
    ApodizerDesign
    """
    pupil = np.asarray(pupil_transmission, float)
    check_choice("symmetry", symmetry, ("auto", "none", "x", "xy"))
    c = params.design_contrast if contrast is None else contrast
    check_in_range("contrast", c, 0.0, 1.0, low_inclusive=False)
    solver = params.design_solver if solver is None else solver
    check_choice("solver", solver, ("HIGHS", "CLARABEL"))
    objective = params.design_objective if objective is None else objective
    check_choice("objective", objective, ("transmission", "peak"))
    t0 = time.perf_counter()
    model = _design_model(pupil, params, image_sampling)      # validates the pupil
    symmetry = _auto_symmetry(pupil, symmetry)
    _check_symmetry(pupil, symmetry)
    block = _check_block(pupil, block)
    rows, cols = _variables(pupil, symmetry, block)
    n_var = rows.shape[1]
    dh = _constraint_pixels(model, params, symmetry)
    n = pupil.shape[0]
    # G: unnormalised science field of each basis image (P on one symmetry orbit)
    g = np.empty((model.n_wavelengths, int(dh.sum()), n_var), complex)
    for start in range(0, n_var, chunk):
        idx = np.arange(start, min(start + chunk, n_var))
        cells = np.zeros((idx.size, n // block, n // block))
        for r, cc in zip(rows, cols):
            cells[np.arange(idx.size), r[idx], cc[idx]] = 1.0
        basis = cells.repeat(block, axis=1).repeat(block, axis=2) * pupil
        field = np.broadcast_to(basis[:, None], (idx.size, model.n_wavelengths, n, n))
        image = model.propagate_apodized(np.array(field, complex), normalise=False)
        g[:, :, idx] = np.moveaxis(image[:, :, dh], 0, -1)
    weight = np.zeros(n_var)
    peak = np.zeros(n_var)
    p_cells = _block_sum(pupil, block)
    pl_cells = _block_sum(pupil * model.lyot, block)
    for r, cc in zip(rows, cols):
        weight += p_cells[r, cc]
        peak += pl_cells[r, cc] / n ** 2
    g = g.reshape(-1, n_var)
    re, im = g.real, g.imag
    s = np.sqrt(c) * peak[None, :]
    if np.abs(im).max() <= 1e-10 * np.abs(re).max():   # real field: |Re E| <= sqrt(c) p
        a_ub = np.vstack([re - s, -re - s])
    else:
        a_ub = np.vstack([re + im - s, -re - im - s, re - im - s, -re + im - s])
    build = time.perf_counter() - t0

    import cvxpy as cp
    x = cp.Variable(n_var)
    scale = 1.0 / np.abs(a_ub).max()                    # well-conditioned rows
    goal = weight / weight.sum() if objective == "transmission" else peak / peak.sum()
    prob = cp.Problem(cp.Maximize(goal @ x), [(a_ub * scale) @ x <= 0, x >= 0, x <= 1])
    t1 = time.perf_counter()
    try:
        if not verbose:
            quiet_highs()      # no HiGHS banner on the command's stdout
        prob.solve(solver=solver, verbose=verbose, **(solver_options or {}))
    except cp.error.SolverError as exc:
        raise InputError(f"LP solver {solver} failed: {exc}") from None
    solve = time.perf_counter() - t1
    if x.value is None:
        raise InputError(f"LP solver {solver} returned status {prob.status!r}")
    a_cells = np.zeros((n // block, n // block))
    val = np.clip(np.asarray(x.value), 0.0, 1.0)
    for r, cc in zip(rows, cols):
        a_cells[r, cc] = val
    a = a_cells.repeat(block, axis=0).repeat(block, axis=1) * (pupil > 0)
    transmission = float(np.sum(pupil * a) / np.sum(pupil))
    return ApodizerDesign(a, float(c), transmission, n_var, a_ub.shape[0], build, solve,
                          solver, str(prob.status), symmetry, block)
