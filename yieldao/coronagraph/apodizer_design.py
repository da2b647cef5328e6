"""APLC apodizer optimisation posed as a linear program (cvxpy), on a converged grid.

Formulation of Zimmerman et al. 2016 (JATIS 2, 011012) and N'Diaye et al. 2016 (ApJ
818, 163), as used for the LUVOIR-A APLC designs the paper relies on (section 2.3,
``subsec:Modal_Contrast``): the science-plane field of the compact model is *linear* in
the apodizer transmission A, E = G A, and so is the unocculted peak amplitude
p = h . A. The program

    maximise    sum(P A L)  or  sum(P A)                (objective, see below)
    subject to  |Re E_k(u) +- Im E_k(u)| <= sqrt(c) p  for every dark-hole pixel u and
                                                        every wavelength k,
                0 <= A <= 1,

bounds the normalised intensity |E/p|^2 by c *per pixel* (the four half-planes form a
square inscribed in the circle of radius sqrt(c) p; STScI's convention is c = 1e-10).
Symmetries of the pupil reduce the size: with a pupil symmetric in x (LUVOIR-A, struts
included) the apodizer is taken symmetric, A(x, y) = A(-x, y); then E(u, v) = E(-u, v),
and since the Lyot-plane field is real E(-u, -v) = conj E(u, v), so only the quadrant
u > 0, v > 0 of the dark hole is constrained. ``symmetry="xy"`` (pupil also symmetric in
y, e.g. LUVOIR-A without struts) halves the variables again.

Two grids (issue 25). The apodizer is piecewise constant on ``cells x cells`` cells (the
LP's variables); the constraints are the exact propagation of each cell through the
compact model on an N-px pupil (N = ``design_pupil_npix``, a multiple of the cells). A
design is only as good as the model at N: designed and evaluated on a 128-px pupil, the
old shipped apodizer gave 8.5e-11 there and 1.1e-7 on a 256-px pupil (the LP had tuned
it to that grid's pixel values). With area-exact pupils the model
converges by ~10x in intensity per doubling of N (:mod:`yieldao.coronagraph.aplc`), and a
design made at N = 1024 holds at 2048 (:func:`yieldao.coronagraph.design_default.
verify_design`). STScI's designs reach convergence by progressive refinement from a coarse
grid at full apodizer resolution; here the apodizer's resolution (the LP's size) and the
constraints' sampling are separate, which gets there in one LP: 64 x 64 cells on the
1024-px pupil, 752 variables (128 x 128 cells gave 1 % more core throughput for 6x the
time).

Assembly of G at large N. Propagating one basis image per variable costs N^2 per cell
and wavelength (minutes at 1024 px). Instead, with the model's matrices (pupil -> mask
A_f, mask -> Lyot plane B, Lyot plane -> image A_i, mask hole M, Lyot stop L)

    E_c = A_i (L P 1_c) A_i^T  -  sum_{w, w'} K[u, w, v, w'] M[w, w'] F_c[w, w'],
    F_c = A_f (P 1_c) A_f^T,    K[u, w, v, w'] = sum_{x, y} A_i[u, x] B[x, w] L[x, y] B[y, w'] A_i[v, y],

the two cell-local transforms cost the cell's own pixels only, and K -- the map from the
mask-plane field to the constrained pixels -- is built once per wavelength by two matrix
products of size (U m) x N x N. At N = 1024, 7 wavelengths, 64 cells: 42 s instead of
~30 min; equal to the basis-by-basis propagation to 1e-15 (tests).

Measured on the shared 2-core machine (HiGHS simplex, xy symmetry, 20 % band, 7
wavelengths, 2 px per lambda0/D, 5768 constraints, 64 cells = 752 variables): G 40-46 s
at N = 1024, LP 27-34 s. ``benchmarks/coronagraph.py`` records the sizes and times.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._solvers import quiet_highs
from ..defaults import (DESIGN_OBJECTIVES, DESIGN_SOLVERS, LUVOIR_A_DIAMETER_M,
                        CoronagraphParams)
from ..errors import InputError, check_choice, check_in_range, check_integer
from .aplc import APLC, band_wavelengths_m, dark_hole_mask, make_aplc

__all__ = ["ApodizerDesign", "design_apodizer", "lp_size", "cell_field_matrix"]


@dataclass(frozen=True)
class ApodizerDesign:
    """Result of :func:`design_apodizer`.

    Attributes
    ----------
    apodizer : (cells, cells) float64
        Transmission in [0, 1] of each apodizer cell (zero on cells the pupil does not
        reach); resample it to any pupil grid with
        :func:`yieldao.coronagraph.apodizer.resample_area`.
    contrast_target : float
        The LP's bound c on the normalised intensity per dark-hole pixel.
    transmission : float
        sum(P A) / sum(P) on the design pupil.
    n_variables, n_constraints : int
        Size of the dense LP (bounds not counted).
    pupil_npix : int
        Pixels across the pupil the constraints were computed on.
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
    pupil_npix: int

    @property
    def cells(self) -> int:
        return self.apodizer.shape[0]

    def record(self) -> dict:
        """The design's scalar fields (for JSON records)."""
        return {"contrast_target": self.contrast_target, "transmission": self.transmission,
                "n_variables": self.n_variables, "n_constraints": self.n_constraints,
                "build_time_s": self.build_time_s, "solve_time_s": self.solve_time_s,
                "solver": self.solver, "status": self.status, "symmetry": self.symmetry,
                "pupil_npix": self.pupil_npix, "apodizer_cells": self.cells}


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


def _design_model(pupil, params, image_sampling, diameter_m=LUVOIR_A_DIAMETER_M):
    """Clear-apodizer model on the design band and constraint grid (``diameter_m``: the
    width of the pupil array, the D of lambda/D and of the Lyot stop's reference)."""
    q = params.design_image_sampling_px_per_lod if image_sampling is None else image_sampling
    half = params.dark_hole_outer_lod + 1.0 / q
    wl = band_wavelengths_m(params.band_center_m, params.design_bandwidth_fraction,
                            params.design_n_wavelengths)
    return make_aplc(pupil, None, params, wavelengths_m=wl, image_sampling_px_per_lod=q,
                     image_half_width_lod=half, diameter_m=diameter_m)


def _constraint_pixels(model, params, symmetry):
    u = model.image_lod
    dh = dark_hole_mask(u, params.dark_hole_inner_lod, params.dark_hole_outer_lod)
    if symmetry != "none":
        dh &= (u[None, :] > 0) & (u[:, None] > 0)
    return dh


def _cells(pupil: np.ndarray, cells: int) -> int:
    """Pupil pixels per apodizer cell for ``cells`` cells across (validated)."""
    n = pupil.shape[0]
    cells = check_integer("cells", cells, 2, n)
    if n % cells or cells % 2:
        raise InputError(f"cells = {cells} must be even and divide the pupil size {n} "
                         f"(allowed: even divisors of {n})")
    return n // cells


def lp_size(pupil: np.ndarray, params: CoronagraphParams = CoronagraphParams(),
            symmetry: str = "auto", image_sampling: float | None = None,
            cells: int | None = None) -> tuple[int, int]:
    """(n_variables, n_constraints) of the LP for a pupil, without building it.

    The constraint count assumes a complex field (4 rows per pixel and wavelength); with
    ``symmetry="xy"`` the field is real and half of them are dropped.
    """
    check_choice("symmetry", symmetry, ("auto", "none", "x", "xy"))
    pupil = np.asarray(pupil, float)
    symmetry = _auto_symmetry(pupil, symmetry)
    block = _cells(pupil, pupil.shape[0] if cells is None else cells)
    model = _design_model(pupil, params, image_sampling)
    n_dh = int(_constraint_pixels(model, params, symmetry).sum())
    n_var = _variables(pupil, symmetry, block)[0].shape[1]
    per_pixel = 2 if symmetry == "xy" else 4
    return n_var, per_pixel * n_dh * model.n_wavelengths


def cell_field_matrix(model: APLC, pupil: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                      block: int, pixels: np.ndarray) -> np.ndarray:
    """Unnormalised science field at ``pixels`` of each apodizer-cell orbit (exact in the
    compact model, see the module docstring for the factorisation).

    Parameters
    ----------
    model : APLC
        Clear-apodizer model on the pupil grid (its matrices, mask and Lyot stop are used).
    pupil : (N, N) float
    rows, cols : (orbit size, n_var) int
        Cells of each orbit (:func:`_variables`), on the grid of ``block`` x ``block`` cells.
    block : int
        Pupil pixels per cell side.
    pixels : (M, M) bool
        Science-plane pixels wanted.

    Returns
    -------
    (n_wl, n_pixels, n_var) complex128
        Field of the apodizer equal to 1 on the orbit's cells and 0 elsewhere, in the
        model's unnormalised units (divide by the peak amplitude for contrast).
    """
    n = pupil.shape[0]
    nc, b, n_var = n // block, block, rows.shape[1]
    orbit = np.zeros((nc * nc, n_var))                  # cell -> orbit (0/1)
    for r, c in zip(rows, cols):
        np.add.at(orbit, (r * nc + c, np.arange(n_var)), 1.0)
    iu, iv = np.nonzero(pixels)
    ru, inv_u = np.unique(iu, return_inverse=True)
    rv, inv_v = np.unique(iv, return_inverse=True)
    lyot_pupil = (model.lyot * pupil).reshape(nc, b, nc, b)
    pupil4 = pupil.reshape(nc, b, nc, b)
    hole = model.fpm_mask.ravel()
    inside = np.flatnonzero(hole)
    m = model.fpm_lod.size
    out = np.empty((model.n_wavelengths, iu.size, n_var), complex)
    for k in range(model.n_wavelengths):
        a_r, a_c = model.a_img[k][ru], model.a_img[k][rv]
        # term 1, the light the mask does not touch: A_i (L P 1_c) A_i^T, cell by cell
        half = np.einsum("uia,iajb->uijb", a_r.reshape(ru.size, nc, b), lyot_pupil)
        direct = np.einsum("uijb,vjb->uvij", half, a_c.reshape(rv.size, nc, b))
        direct = (direct.reshape(ru.size * rv.size, nc * nc) @ orbit)
        direct = direct.reshape(ru.size, rv.size, n_var)[inv_u, inv_v]
        # the mask-plane field of each orbit, F = A_f (P 1_c) A_f^T (rows of cells at once)
        a_f = model.a_fpm[k].reshape(m, nc, b)
        mask_field = np.zeros((inside.size, n_var), complex)
        step = max(1, (1 << 22) // (m * m * nc))
        for i0 in range(0, nc, step):
            i1 = min(nc, i0 + step)
            part = np.einsum("wia,iajb->wijb", a_f[:, i0:i1], pupil4[i0:i1])
            part = np.einsum("wijb,zjb->wzij", part, a_f).reshape(m * m, -1)
            mask_field += part[inside] @ orbit[i0 * nc:i1 * nc]
        # term 2, the light through the hole: K (mask plane -> wanted pixels) once
        back = model.b_fpm[k]                                     # (N, m)
        c_r = (a_r[:, None, :] * back.T[None]).reshape(ru.size * m, n)
        c_c = (a_c[:, None, :] * back.T[None]).reshape(rv.size * m, n)
        kern = ((c_r @ model.lyot) @ c_c.T).reshape(ru.size, m, rv.size, m)
        kern = kern[inv_u, :, inv_v, :].reshape(iu.size, m * m)[:, inside] * hole[inside]
        out[k] = direct - kern @ mask_field
    return out


def design_apodizer(pupil_transmission: np.ndarray,
                    params: CoronagraphParams = CoronagraphParams(), *,
                    contrast: float | None = None, image_sampling: float | None = None,
                    symmetry: str = "auto", cells: int | None = None,
                    solver: str | None = None, objective: str | None = None,
                    solver_options: dict | None = None, verbose: bool = False,
                    diameter_m: float = LUVOIR_A_DIAMETER_M) -> ApodizerDesign:
    """Optimise a grey APLC apodizer for ``pupil_transmission`` by linear programming.

    Parameters
    ----------
    pupil_transmission : (N, N) float
        Entrance pupil on the constraint grid (area-exact, e.g.
        ``make_luvoir_a_pupil(params.design_pupil_npix).transmission``).
    params : CoronagraphParams
        Mask, Lyot stop, dark hole (paper section 2.3), the design band
        (``design_bandwidth_fraction``, ``design_n_wavelengths``), bound and objective.
    contrast : float, optional
        Bound c on the normalised intensity per dark-hole pixel (default
        ``params.design_contrast``).
    image_sampling : float, optional
        Constraint-grid sampling [px per lambda0/D] (default
        ``params.design_image_sampling_px_per_lod``; 2 = Nyquist for the intensity).
    symmetry : {"auto", "x", "xy", "none"}
        Pupil symmetry exploited (see module docstring); "auto" takes the largest the
        pupil has (LUVOIR-A: "xy" without struts, "x" with them).
    cells : int, optional
        Apodizer cells across the pupil (default ``params.design_apodizer_npix``, or N
        when that does not divide N): the LP has one variable per cell orbit while the
        constraints are exact at the full pupil resolution N.
    solver : str, optional
        cvxpy solver name, "HIGHS" (default) or "CLARABEL".
    objective : {"transmission", "peak"}, optional
        What the LP maximises (default ``params.design_objective``):
        ``"transmission"`` = sum(P A), the apodizer transmission
        (Zimmerman et al. 2016); ``"peak"`` = sum(P A L), the on-axis amplitude of the
        unocculted PSF behind the Lyot stop L, i.e. the square root of the planet's peak
        intensity -- the figure the core throughput follows. "transmission" rewards light
        the Lyot stop then blocks (the pupil rim outside the stop), where it costs the
        constraints nothing.
    solver_options : dict, optional
        Passed to cvxpy's ``solve`` (e.g. ``{"highs_options": {"solver": "ipm"}}``).
    diameter_m : float
        Width of the pupil array (the D of lambda/D, of the mask radius in mas and of the
        Lyot stop's reference diameter); LUVOIR-A's 15 m by default.

    Returns
    -------
    ApodizerDesign
    """
    pupil = np.asarray(pupil_transmission, float)
    check_choice("symmetry", symmetry, ("auto", "none", "x", "xy"))
    c = params.design_contrast if contrast is None else contrast
    check_in_range("contrast", c, 0.0, 1.0, low_inclusive=False)
    solver = params.design_solver if solver is None else solver
    check_choice("solver", solver, DESIGN_SOLVERS)
    objective = params.design_objective if objective is None else objective
    check_choice("objective", objective, DESIGN_OBJECTIVES)
    t0 = time.perf_counter()
    model = _design_model(pupil, params, image_sampling, diameter_m)   # validates the pupil
    n = pupil.shape[0]
    if cells is None:
        cells = params.design_apodizer_npix if n % params.design_apodizer_npix == 0 else n
    block = _cells(pupil, cells)
    symmetry = _auto_symmetry(pupil, symmetry)
    _check_symmetry(pupil, symmetry)
    rows, cols = _variables(pupil, symmetry, block)
    n_var = rows.shape[1]
    dh = _constraint_pixels(model, params, symmetry)
    g = cell_field_matrix(model, pupil, rows, cols, block, dh).reshape(-1, n_var)
    weight = np.zeros(n_var)
    peak = np.zeros(n_var)
    p_cells = _block_sum(pupil, block)
    pl_cells = _block_sum(pupil * model.lyot, block)
    for r, cc in zip(rows, cols):
        weight += p_cells[r, cc]
        peak += pl_cells[r, cc] / n ** 2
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
    a_cells = np.zeros((cells, cells))
    val = np.clip(np.asarray(x.value), 0.0, 1.0)
    for r, cc in zip(rows, cols):
        a_cells[r, cc] = val
    transmission = float(np.sum(p_cells * a_cells) / np.sum(pupil))
    if not transmission > 1e-9:
        # x = 0 always satisfies the contrast rows: "optimal" then means no design exists
        raise InputError(f"the LP found only the opaque apodizer: no {cells} x {cells}-cell "
                         f"apodizer reaches the bound {c:.3g} over the band on this pupil; "
                         "use more cells (coronagraph.design_apodizer_npix) or a looser "
                         "bound (coronagraph.design_contrast)")
    return ApodizerDesign(a_cells, float(c), transmission, n_var, a_ub.shape[0], build, solve,
                          solver, str(prob.status), symmetry, n)
