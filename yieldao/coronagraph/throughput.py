"""Off-axis PSF core throughput and core area of the coronagraph vs separation.

What an AYO-style exposure-time calculation needs (Stark et al. 2014, ApJ 795, 122; paper
section 4.3 ``subsec:yield_performance``): the fraction of a planet's light that ends up
in the photometric aperture at the detector, and that aperture's solid angle (which sets
how much stellar leakage, zodi and exozodi is collected).

Definition (paper silent; AYO habit): a point source at separation s along +x (angle in
lambda0/D) is propagated through apodizer, occulting mask and Lyot stop; its image is
sampled on a fine local grid centred on the source's geometric position. Then

* ``"aperture"``: core = disk of radius ``core_radius_lod`` (default 0.7 lambda0/D) around
  the geometric position; area = pi r^2;
* ``"halfmax"``: core = pixels brighter than half the band-averaged PSF peak; area = pixel
  count x pixel area;

and the core throughput is the energy in the core divided by the energy entering the
telescope pupil (sum of |P|^2, Parseval), averaged over the wavelengths with equal weights.
"""
from __future__ import annotations

import numpy as np

from .._fourier import centered_coords, fourier_matrix
from ..errors import InputError, check_choice, check_finite, check_positive
from .aplc import APLC, annulus

__all__ = ["core_throughput"]


def core_throughput(model: APLC, separation_lod, definition: str = "aperture",
                    core_radius_lod: float = 0.7, local_sampling: float = 8.0,
                    local_half_width_lod: float = 1.5, chunk: int = 8):
    """Core throughput and core area of off-axis point sources.

    Parameters
    ----------
    model : APLC
    separation_lod : (n_sep,) array
        Source separations [lambda0/D], >= 0.
    definition : {"aperture", "halfmax"}
    core_radius_lod : float
        Radius of the "aperture" core [lambda0/D].
    local_sampling : float
        Sampling of the local image grid [px per lambda0/D].
    local_half_width_lod : float
        Half-width of the local grid [lambda0/D]; must contain the core.
    chunk : int
        Separations propagated at once.

    Returns
    -------
    throughput : (n_sep,) float64
    area_lod2 : (n_sep,) float64
    """
    sep = np.atleast_1d(check_finite("separation_lod", separation_lod)).astype(float)
    if sep.ndim != 1 or np.any(sep < 0):
        raise InputError("separation_lod must be a 1-D array of values >= 0")
    check_choice("definition", definition, ("aperture", "halfmax"))
    check_positive("core_radius_lod", core_radius_lod)
    check_positive("local_sampling", local_sampling)
    if core_radius_lod > local_half_width_lod:
        raise InputError(f"core_radius_lod = {core_radius_lod} exceeds the local grid "
                         f"half-width {local_half_width_lod}")
    n = model.n_pixels
    x = centered_coords(n, 1.0 / n)
    m = 2 * int(np.ceil(local_half_width_lod * local_sampling))
    v = centered_coords(m, 1.0 / local_sampling)
    du = 1.0 / local_sampling
    ratio = model.band_center_m / model.wavelengths_m
    in_core = annulus(v, 0.0, core_radius_lod, supersampling=8)   # anti-aliased disk
    a_y = np.stack([fourier_matrix(v * r, x, 1.0 / n) for r in ratio])
    energy_in = np.sum(np.abs(model.pupil_transmission) ** 2) / n ** 2
    thr = np.empty(sep.size)
    area = np.empty(sep.size)
    for start in range(0, sep.size, chunk):
        s = sep[start:start + chunk]
        # tilt: exp(2 pi i s (lambda0/lambda) x) with x in units of D
        tilt = np.exp(2j * np.pi * (s[:, None, None] * ratio[None, :, None]) * x[None, None, :])
        field = model.entrance[None, None] * tilt[:, :, None, :]      # (S, K, N, N)
        lyot = model.lyot_plane(field)
        a_x = np.stack([[fourier_matrix((v + si) * r, x, 1.0 / n) for r in ratio] for si in s])
        img = np.einsum("kmy,skyx,skpx->skmp", a_y, lyot, a_x, optimize=True)
        # energy per pixel: |E|^2 x pixel area in lambda/D units at each wavelength
        e_pix = np.abs(img) ** 2 * (du * ratio[None, :, None, None]) ** 2
        if definition == "aperture":
            core = np.broadcast_to(in_core, e_pix.shape[-2:])[None, None]
            thr[start:start + chunk] = (e_pix * core).sum(axis=(2, 3)).mean(axis=1) / energy_in
            area[start:start + chunk] = np.pi * core_radius_lod ** 2
        else:
            band = (np.abs(img) ** 2).mean(axis=1)                   # (S, m, m)
            core = band >= 0.5 * band.max(axis=(1, 2), keepdims=True)
            thr[start:start + chunk] = ((e_pix * core[:, None]).sum(axis=(2, 3)).mean(axis=1)
                                        / energy_in)
            area[start:start + chunk] = core.sum(axis=(1, 2)) * du ** 2
    return thr, area
