"""Photometric terms of the coronagraph vs separation: what an exposure-time calculator needs.

What an AYO-style exposure-time calculation needs (Stark et al. 2014, ApJ 795, 122, sec.
2.2; Stark et al. 2019, JATIS 5, 024009, sec. 2; paper section 4.3
``subsec:yield_performance``), all computed from *this* coronagraph model so that the yield
stage's photometry belongs to the contrast map it reads:

* core throughput: the fraction of a planet's light that ends up in the photometric
  aperture at the detector, and that aperture's solid angle (core area), which sets how
  much stellar leakage, zodi and exozodi is collected;
* extended-source ("sky") throughput T_sky(s): the fraction of the energy of a point
  source at s that reaches the detector *anywhere* -- apodizer x focal-plane-mask
  transmission at s x Lyot stop. A uniform source of surface brightness B then gives
  B x A x T_sky(s) per unit solid angle at s (each image point collects the light of the
  sources around it; :func:`offaxis_photometry`);
* the normalisation of raw contrast: the peak of the *unocculted coronagraphic* PSF
  (apodizer and Lyot stop, no mask) per (lambda0/D)^2, as a fraction of the energy
  entering the pupil (:func:`unocculted_peak_per_lod2`). The raw contrast C of the
  contrast stage is relative to this peak (:mod:`yieldao.coronagraph.aplc`), so the
  stellar leakage in an aperture of Omega (lambda0/D)^2 is C x peak x Omega of the
  stellar energy -- not C x (A / D^2) x Omega, the peak of the bare telescope.

Definition (paper silent; the package's choice): a point source at separation s along +x
(angle in lambda0/D) is propagated through apodizer, occulting mask and Lyot stop; its
image is sampled on a fine local grid centred on the source's geometric position. (yippy,
``compute_throughput_curve``, centres its aperture on the PSF's peak "to match AYO's
behavior", and EXOSIMS' ``process_opticalsys_package`` on its centroid: near the mask,
which pushes the peak outwards, they collect more -- 1.5 / 1.14 / 1.02x at 3.5 / 4 /
4.5 lambda0/D for the default APLC, measured in ``tests/contrast/test_yip_export.py``.)
Then

* ``"aperture"``: core = disk of radius ``core_radius_lod`` (default 0.7 lambda0/D) around
  the geometric position; area = pi r^2;
* ``"halfmax"``: core = pixels brighter than half the band-averaged PSF peak; area = pixel
  count x pixel area;

and the core throughput is the energy in the core divided by the energy entering the
telescope pupil, averaged over the wavelengths with equal weights.

Energy entering the pupil (:func:`yieldao._raster.open_area`): the pupil is a binary aperture whose
pixels hold their open-area fraction a (:mod:`yieldao._raster`), so a pixel lets in the
energy a (the sum of P), not the a^2 (the sum of |P|^2, Parseval) its grey amplitude would
carry: the light a grey pixel "loses" in the model is diffracted by the sub-pixel edges
beyond the grid's reach, far from the star. The core field itself is right at any grid,
so with this normalisation the photometry is grid-independent (issue 25; default design,
a design at a 2.2e-10 bound, core throughput at 7 lambda0/D: 0.2317 on 128 px and on 1024
px; with sum |P|^2 it was 0.2354 and 0.2332, because sum a^2 / sum a = 0.984 at 128 px and
0.994 at 1024). Every
product this module returns (collecting area, core and sky throughput, unocculted peak)
uses the same normalisation, so photometry built from them (area x throughput) does not
depend on the choice.
"""
from __future__ import annotations

import numpy as np

from .._fourier import centered_coords, fourier_matrix
from .._raster import disk_coverage, open_area
from ..defaults import CORE_DEFINITIONS
from ..errors import InputError, check_choice, check_finite, check_positive
from .aplc import APLC

__all__ = ["core_throughput", "offaxis_photometry", "unocculted_peak_per_lod2",
           "pupil_collecting_area_m2"]



def pupil_collecting_area_m2(pupil_transmission: np.ndarray, diameter_m: float) -> float:
    """Collecting area of the entrance pupil [m^2]: open area, sum(P) x (D / N)^2.

    The photometry of the yield stage uses this, the area of the pupil the coronagraph
    model actually propagated (155.3 m^2 = 120 hexagons for the package's strut-free
    LUVOIR-A pupil at any N), rather than an independent number.
    """
    p = check_finite("pupil_transmission", pupil_transmission)
    check_positive("diameter_m", diameter_m)
    return open_area(p) * diameter_m ** 2


def unocculted_peak_per_lod2(model: APLC) -> float:
    """Peak of the unocculted coronagraphic PSF per (lambda0/D)^2, relative to the energy
    entering the pupil (band average).

    The unocculted PSF (apodizer and Lyot stop, no mask) has on-axis amplitude
    ``model.peak_amplitude`` = sum(P A L) / N^2 in units where the pupil spans 1 x 1; its
    intensity per (lambda/D)^2 at wavelength lambda is that squared (Parseval with the
    matrix Fourier transforms of :mod:`yieldao.coronagraph.aplc`), i.e.
    peak^2 (lambda0 / lambda)^2 per (lambda0/D)^2. Divided by the entering energy (the
    open area, module notes) and averaged over the band's wavelengths with equal weights.
    For a clear unobstructed pupil this is A / D^2 (Fraunhofer); the default APLC gives
    ~0.22 against A / D^2 ~ 0.69.
    """
    energy_in = open_area(model.pupil_transmission)
    ratio = model.band_center_m / model.wavelengths_m
    return float(np.mean(np.abs(model.peak_amplitude) ** 2 * ratio ** 2) / energy_in)


def core_throughput(model: APLC, separation_lod, definition: str = "aperture",
                    core_radius_lod: float = 0.7, local_sampling: float = 8.0,
                    local_half_width_lod: float = 1.5, chunk: int = 8):
    """Core throughput and core area of off-axis point sources (see
    :func:`offaxis_photometry`, which also returns the extended-source throughput)."""
    thr, area, _ = offaxis_photometry(model, separation_lod, definition, core_radius_lod,
                                      local_sampling, local_half_width_lod, chunk)
    return thr, area


def offaxis_photometry(model: APLC, separation_lod, definition: str = "aperture",
                       core_radius_lod: float = 0.7, local_sampling: float = 8.0,
                       local_half_width_lod: float = 1.5, chunk: int = 8):
    """Core throughput, core area and extended-source throughput of off-axis point sources.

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
    sky_throughput : (n_sep,) float64
        Energy of the source reaching the detector (after apodizer, mask and Lyot stop;
        Parseval: the Lyot-plane energy) over the energy entering the pupil, band mean.
        By reciprocity of the shift-invariant part this is the throughput of a uniform
        extended source (zodi, exozodi) at that separation.
    """
    sep = np.atleast_1d(check_finite("separation_lod", separation_lod)).astype(float)
    if sep.ndim != 1 or np.any(sep < 0):
        raise InputError("separation_lod must be a 1-D array of values >= 0")
    check_choice("definition", definition, CORE_DEFINITIONS)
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
    in_core = disk_coverage(v, core_radius_lod, du)               # exact-area disk
    a_y = np.stack([fourier_matrix(v * r, x, 1.0 / n) for r in ratio])
    energy_in = open_area(model.pupil_transmission)
    thr = np.empty(sep.size)
    area = np.empty(sep.size)
    sky = np.empty(sep.size)
    for start in range(0, sep.size, chunk):
        s = sep[start:start + chunk]
        # tilt: exp(2 pi i s (lambda0/lambda) x) with x in units of D
        tilt = np.exp(2j * np.pi * (s[:, None, None] * ratio[None, :, None]) * x[None, None, :])
        field = model.entrance[None, None] * tilt[:, :, None, :]      # (S, K, N, N)
        lyot = model.lyot_plane(field)
        sky[start:start + chunk] = ((np.abs(lyot) ** 2).sum(axis=(2, 3)).mean(axis=1)
                                    / n ** 2 / energy_in)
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
    return thr, area, sky
