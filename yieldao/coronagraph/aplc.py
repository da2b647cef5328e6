"""Compact forward model of the LUVOIR-A narrow-field apodized pupil Lyot coronagraph.

Paper section 2.3 (``subsec:Modal_Contrast``): "compact" model, i.e. every aberration is
in the entrance pupil and only Fourier propagation separates the planes

    entrance pupil P exp(2 pi i OPD / lambda)  x  apodizer A
      -> occulting mask (opaque disk of 26.5 mas radius = 3.5 lambda0/D)
      -> Lyot stop (annulus 12 % / 98.2 % of D)
      -> science focal plane (grid in lambda0/D at band centre),

polychromatic over a 20 % band at 550 nm. Every Fourier transform is a matrix Fourier
transform (Soummer et al. 2007, Opt. Express 15, 15935), and the opaque mask is applied
with Babinet's principle (the field after an opaque disk is the incident field minus the
field transmitted by a hole of the same size), so that only the small disk region of the
mask plane is ever sampled.

Normalisation: fields are divided, at each wavelength, by the peak amplitude of the
unocculted PSF (same apodizer and Lyot stop, no mask, no aberration), so ``|E|^2`` is the
normalised intensity ("contrast") of the paper.

Choices where the paper is silent (defaults in :class:`yieldao.defaults.CoronagraphParams`):

* wavelengths: ``n_wavelengths`` values equally spaced over the band, end points
  included; band averages are equal-weight means (flat stellar spectrum across the band);
* D is the circumscribed diameter (the pupil array's width) and lambda/D refers to it;
  the Lyot-stop fractions (12 % / 98.2 %) refer to the inscribed diameter 13.5 m, as in
  the STScI LUVOIR-A APLC survey the paper's design comes from (aplc-optimization,
  ``lyot_ref_diam = 13.5``); the Lyot stop has no struts (pupil without struts);
* the occulting mask is fixed in angle, so in lambda/D it scales as lambda0/lambda; the
  mask plane is sampled at ``fpm_sampling_px_per_lod`` and every mask, Lyot-stop and pupil
  pixel holds its exact open-area fraction (:mod:`yieldao._raster`);
* pixels are points: every transform is the midpoint sum over pixel centres (each
  pupil-plane pixel holds the mean of the true transmission over it). Issue 25 measured
  the alternative, "box" pixels (each row times the pixel transfer function sinc(u dx),
  the exact transform of a piecewise-constant array): it explains how a design moves
  when the same 128-px arrays are replicated onto 256 and 512 px (a factor
  1 - (pi u dx)^2 / 6 of the field, 1.2e-3 at the 3.5 lambda0/D mask edge), but it is
  wrong for the smooth factors (an off-axis source's tilt: core throughput -2 % at 12
  lambda0/D on 128 px) and, on the converged grid, immaterial (E0 of the default design
  at 1024 px: 8.82e-11 midpoint, 8.84e-11 box, for a design at a 2.2e-10 bound). The
  model is converged by its sampling
  instead:

Convergence (issue 25): a design holds its dark hole only on a pupil fine enough that the
sub-pixel geometry (6 mm gaps, segment edges, the Lyot-stop circles) no longer matters.
Measured for the default design (``studies/coronagraph_convergence.py``), the mean
|E0_N - E0_2048|^2 over the dark hole is 2.9e-9 at N = 128, 3.1e-10 at 256, 2.4e-11 at 512
and 2.7e-12 at 1024 (a factor ~10 per doubling): the static field needs N = 1024
(``CoronagraphParams.pupil_npix``); the field changes dE_i of the modes (B's dynamic term
0.8 % high at 128 px) and the off-axis photometry (core throughput within 2e-5), which are
not cancellations, are converged on the modes' 128 px (``sensitivity_pupil_npix``).
"""
from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from .._fourier import (SandwichOperator, centered_coords, fourier_matrix, from_batch_last,
                        to_batch_last)
from .._raster import annulus_coverage, disk_coverage
from ..defaults import LUVOIR_A_DIAMETER_M, MAS_PER_RAD, MAX_PUPIL_NPIX, CoronagraphParams
from ..errors import InputError, check_finite, check_in_range, check_integer, check_positive

__all__ = ["APLC", "make_aplc", "band_wavelengths_m", "fpm_radius_lod", "dark_hole_mask",
           "lyot_stop"]


def band_wavelengths_m(center_m: float, bandwidth_fraction: float, n: int) -> np.ndarray:
    """``n`` wavelengths equally spaced over ``center * (1 +- bandwidth / 2)``, ends included.

    A single wavelength (``n = 1``) is the band centre (monochromatic model).
    """
    check_positive("band_center_m", center_m)
    check_in_range("bandwidth_fraction", bandwidth_fraction, 0.0, 1.0, high_inclusive=False)
    n = check_integer("n_wavelengths", n, 1, 101)
    if n == 1:
        return np.array([float(center_m)])
    return center_m * (1.0 + bandwidth_fraction * np.linspace(-0.5, 0.5, n))


def fpm_radius_lod(params: CoronagraphParams, diameter_m: float) -> float:
    """Occulting-mask radius in lambda0/D at band centre (26.5 mas -> 3.50 lambda/D)."""
    lod_mas = params.band_center_m / diameter_m * MAS_PER_RAD
    return params.fpm_radius_mas / lod_mas


def lyot_stop(n_pixels: int, inner_fraction: float, outer_fraction: float,
              reference_fraction: float = 1.0) -> np.ndarray:
    """Annular Lyot stop on the pupil grid, each pixel its exact open-area fraction.

    Inner and outer diameters are ``inner_fraction`` and ``outer_fraction`` of a reference
    diameter that is ``reference_fraction`` of the array width D (13.5 / 15 for the
    LUVOIR-A inscribed diameter, the convention of the STScI APLC designs).
    """
    check_in_range("lyot_outer_fraction", outer_fraction, 0.0, 1.0, low_inclusive=False)
    check_in_range("lyot_inner_fraction", inner_fraction, 0.0, outer_fraction,
                   high_inclusive=False)
    check_in_range("lyot reference fraction", reference_fraction, 0.0, 1.0,
                   low_inclusive=False)
    x = centered_coords(n_pixels, 1.0 / n_pixels)
    return annulus_coverage(x, inner_fraction * reference_fraction / 2,
                            outer_fraction * reference_fraction / 2, 1.0 / n_pixels)


def dark_hole_mask(u_lod: np.ndarray, inner_lod: float, outer_lod: float) -> np.ndarray:
    """Boolean dark-hole annulus on the science grid (pixel centres, no anti-aliasing)."""
    r = np.hypot(u_lod[None, :], u_lod[:, None])
    return (r >= inner_lod) & (r <= outer_lod)


@dataclass(frozen=True)
class APLC:
    """A compact APLC with its propagation matrices precomputed for every wavelength.

    Build it with :func:`make_aplc`. Pupil-plane arrays are (N, N) on the pupil grid (pitch
    D/N); science-plane arrays are (M, M) on ``image_lod`` (lambda0/D at band centre).

    Attributes
    ----------
    pupil_transmission, apodizer, lyot : (N, N) float64
        Entrance-pupil amplitude transmission, apodizer transmission in [0, 1], Lyot stop.
    wavelengths_m : (n_wl,) float64
    band_center_m : float
    fpm_radius_lod : float
        Mask radius in lambda0/D.
    fpm_lod : (m,) float64
        Mask-plane sample coordinates [lambda0/D].
    fpm_mask : (m, m) float64
        Transmission of the *hole* used by Babinet's trick (1 inside the disk).
    image_lod : (M,) float64
        Science-plane sample coordinates [lambda0/D].
    a_fpm, b_fpm, a_img : complex128 arrays
        (n_wl, m, N) pupil -> mask plane, (n_wl, N, m) mask plane -> Lyot plane,
        (n_wl, M, N) Lyot plane -> science plane.
    peak_amplitude : (n_wl,) float64
        On-axis amplitude of the unocculted PSF (normalisation of every field).
    """

    pupil_transmission: np.ndarray
    apodizer: np.ndarray
    lyot: np.ndarray
    wavelengths_m: np.ndarray
    band_center_m: float
    fpm_radius_lod: float
    fpm_lod: np.ndarray
    fpm_mask: np.ndarray
    image_lod: np.ndarray
    a_fpm: np.ndarray
    b_fpm: np.ndarray
    a_img: np.ndarray
    peak_amplitude: np.ndarray
    #: The three propagations as :class:`~yieldao._fourier.SandwichOperator` (folded:
    #: every grid is centred with an even size), built from ``a_fpm, b_fpm, a_img``.
    operators: tuple = dataclass_field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "operators", tuple(
            SandwichOperator(m) for m in (self.a_fpm, self.b_fpm, self.a_img)))

    @property
    def n_pixels(self) -> int:
        return self.pupil_transmission.shape[0]

    @property
    def n_wavelengths(self) -> int:
        return self.wavelengths_m.size

    @property
    def entrance(self) -> np.ndarray:
        """Pupil x apodizer amplitude (N, N)."""
        return self.pupil_transmission * self.apodizer

    # ------------------------------------------------------------------ propagation
    def lyot_plane(self, field: np.ndarray) -> np.ndarray:
        """Field just after the Lyot stop for fields just after the apodizer.

        field : (..., n_wl, N, N) complex -> (..., n_wl, N, N) complex128.
        """
        field = self._check_field(field)
        return from_batch_last(self.lyot_plane_batch_last(to_batch_last(field)),
                               field.shape[:-3])

    def lyot_plane_batch_last(self, field: np.ndarray) -> np.ndarray:
        """:meth:`lyot_plane` for batch-last planes (n_wl, N, N, n) -> (n_wl, N, N, n),
        in the precision of ``field`` (complex64 or complex128)."""
        to_mask, back, _ = self.operators
        real = np.float32 if field.dtype == np.complex64 else np.float64
        # Babinet: field after the opaque disk = incident - field through a hole of the
        # same size, so only the hole (a few lambda/D across) is sampled in the mask plane.
        # The first product returns the mask plane with its axes swapped, the second
        # swaps them back (SandwichOperator.swapped), hence the transposed hole.
        through_hole = to_mask.swapped(field)
        through_hole *= self.fpm_mask.T[:, :, None].astype(real)
        lyot_field = field - back.swapped(through_hole)
        lyot_field *= self.lyot[:, :, None].astype(real)
        return lyot_field

    def propagate_apodized(self, field: np.ndarray, normalise: bool = True) -> np.ndarray:
        """Propagate fields already multiplied by the apodizer to the science plane.

        Parameters
        ----------
        field : (..., n_wl, N, N) complex
            Field just after the apodizer, one plane per wavelength.
        normalise : bool
            Divide by :attr:`peak_amplitude` (normalised-intensity units).

        Returns
        -------
        (..., n_wl, M, M) complex128
        """
        field = self._check_field(field)
        lead = field.shape[:-3]
        image = self.operators[2].swapped(self.lyot_plane_batch_last(to_batch_last(field)))
        if normalise:
            image /= self.peak_amplitude[:, None, None, None]
        return from_batch_last(image, lead, swapped=True)

    def propagate_opd(self, opd_m: np.ndarray) -> np.ndarray:
        """Normalised science field for entrance-pupil OPD maps (exact, non-linear).

        Parameters
        ----------
        opd_m : (..., N, N) float
            OPD [m] in the entrance pupil (values outside the pupil are irrelevant).

        Returns
        -------
        (..., n_wl, M, M) complex128
        """
        opd = self._check_pupil_stack("opd_m", opd_m)
        k = 2.0 * np.pi / self.wavelengths_m
        phase = np.exp(1j * k[:, None, None] * opd[..., None, :, :])
        return self.propagate_apodized(self.entrance * phase)

    def unaberrated_field(self) -> np.ndarray:
        """E0: normalised science field of the perfect telescope, (n_wl, M, M)."""
        field = np.broadcast_to(self.entrance.astype(complex),
                                (self.n_wavelengths,) + self.entrance.shape)
        return self.propagate_apodized(np.array(field))

    def field_sensitivities(self, modes: np.ndarray, chunk: int = 10) -> np.ndarray:
        """dE_i = dE/da_i at a = 0 for OPD modes Z_i: the analytic first-order term.

        ``E(a) = L[P A exp(2 pi i a Z / lambda)] = E0 + a L[P A (2 pi i Z / lambda)] + O(a^2)``
        (L is the linear propagation), so dE_i is exact in the linear regime of the paper's
        appendix ``long_exp_contrast``; units: normalised field per metre of coefficient.

        Parameters
        ----------
        modes : (n_modes, N, N) float
            Dimensionless OPD modes (coefficients in metres).
        chunk : int
            Modes propagated at once (bounds memory to ~chunk x n_wl x N^2 x 16 bytes x 4).

        Returns
        -------
        (n_modes, n_wl, M, M) complex128
        """
        modes = self._check_pupil_stack("modes", modes)
        if modes.ndim != 3:
            raise InputError(f"modes must be (n_modes, N, N), got shape {modes.shape}")
        k = 2.0 * np.pi / self.wavelengths_m
        out = np.empty((modes.shape[0], self.n_wavelengths) + (self.image_lod.size,) * 2,
                       complex)
        for start in range(0, modes.shape[0], chunk):
            z = modes[start:start + chunk]
            field = (1j * k[:, None, None]) * (self.entrance * z)[:, None, :, :]
            out[start:start + chunk] = self.propagate_apodized(field)
        return out

    def _check_field(self, field) -> np.ndarray:
        """Fields (..., n_wl, N, N) as complex128 (the precision of every public method)."""
        field = np.asarray(field)
        if field.ndim < 3 or field.shape[-3:] != (self.n_wavelengths,) + self.apodizer.shape:
            raise InputError(f"field must end with (n_wl, N, N) = "
                             f"{(self.n_wavelengths,) + self.apodizer.shape}, got {field.shape}")
        return field.astype(complex, copy=False)

    def _check_pupil_stack(self, name, value) -> np.ndarray:
        arr = check_finite(name, value)
        if arr.ndim < 2 or arr.shape[-2:] != self.pupil_transmission.shape:
            raise InputError(f"{name} must end with the pupil shape "
                             f"{self.pupil_transmission.shape}, got shape {arr.shape}")
        return arr.astype(float, copy=False)


def make_aplc(pupil_transmission: np.ndarray, apodizer: np.ndarray | None = None,
              params: CoronagraphParams = CoronagraphParams(), *, diameter_m: float = LUVOIR_A_DIAMETER_M,
              wavelengths_m: np.ndarray | None = None,
              image_sampling_px_per_lod: float | None = None,
              image_half_width_lod: float | None = None) -> APLC:
    """Build the compact APLC model for a pupil and an apodizer.

    Parameters
    ----------
    pupil_transmission : (N, N) float
        Entrance-pupil amplitude transmission in [0, 1] (e.g. ``Pupil.transmission``).
    apodizer : (N, N) float, optional
        Apodizer transmission in [0, 1] on the same grid (resample one of another grid
        with :func:`~yieldao.coronagraph.apodizer.resample_area`); None = clear (a plain
        Lyot coronagraph).
    params : CoronagraphParams
        Band, mask, Lyot stop and sampling (paper section 2.3 and Table 2).
    diameter_m : float
        Width of the pupil array (the circumscribed diameter D) [m].
    wavelengths_m : array, optional
        Override the band sampling of ``params``.
    image_sampling_px_per_lod, image_half_width_lod : float, optional
        Override the science grid of ``params`` (in lambda0/D).
    """
    pupil = check_finite("pupil_transmission", pupil_transmission).astype(float)
    if pupil.ndim != 2 or pupil.shape[0] != pupil.shape[1]:
        raise InputError(f"pupil_transmission must be a square 2-D array, got {pupil.shape}")
    n = pupil.shape[0]
    check_integer("pupil size N", n, 8, MAX_PUPIL_NPIX)
    check_in_range("pupil_transmission", pupil, 0.0, 1.0)
    if apodizer is None:
        apod = np.ones_like(pupil)
    else:
        apod = check_finite("apodizer", apodizer).astype(float)
        if apod.shape != pupil.shape:
            raise InputError(f"apodizer shape {apod.shape} must equal the pupil shape "
                             f"{pupil.shape} (resample it with resample_area)")
        check_in_range("apodizer", apod, 0.0, 1.0)
    check_positive("diameter_m", diameter_m)
    if wavelengths_m is None:
        wl = band_wavelengths_m(params.band_center_m, params.bandwidth_fraction,
                                params.n_wavelengths)
    else:
        wl = check_finite("wavelengths_m", np.atleast_1d(wavelengths_m)).astype(float)
        check_positive("wavelengths_m", wl)
    q_img = params.image_sampling_px_per_lod if image_sampling_px_per_lod is None \
        else image_sampling_px_per_lod
    half = params.image_half_width_lod if image_half_width_lod is None \
        else image_half_width_lod
    check_positive("image_sampling_px_per_lod", q_img)
    check_positive("image_half_width_lod", half)
    check_positive("fpm_sampling_px_per_lod", params.fpm_sampling_px_per_lod)

    check_positive("lyot_reference_diameter_m", params.lyot_reference_diameter_m)
    lyot = lyot_stop(n, params.lyot_inner_fraction, params.lyot_outer_fraction,
                     min(params.lyot_reference_diameter_m / diameter_m, 1.0))
    x = centered_coords(n, 1.0 / n)                      # pupil, units of D
    r_fpm = fpm_radius_lod(params, diameter_m)
    q_fpm = params.fpm_sampling_px_per_lod
    m_fpm = 2 * int(np.ceil(r_fpm * q_fpm)) + 2
    w = centered_coords(m_fpm, 1.0 / q_fpm)              # mask plane, lambda0/D
    hole = disk_coverage(w, r_fpm, 1.0 / q_fpm)
    m_img = 2 * int(round(half * q_img))
    u = centered_coords(m_img, 1.0 / q_img)              # science plane, lambda0/D

    ratio = params.band_center_m / wl                    # lambda0 / lambda
    a_fpm = np.stack([fourier_matrix(w * r, x, 1.0 / n) for r in ratio])
    # inverse transform: integral over the mask plane in lambda/D units (pitch r / q_fpm)
    b_fpm = np.stack([fourier_matrix(w * r, x, 1.0).conj().T * (r / q_fpm) for r in ratio])
    a_img = np.stack([fourier_matrix(u * r, x, 1.0 / n) for r in ratio])
    # unocculted PSF peak: on-axis amplitude of the apodized, Lyot-stopped pupil
    peak = np.full(wl.size, np.sum(pupil * apod * lyot) / n ** 2)
    if not np.all(peak > 0):
        raise InputError("apodizer x pupil x Lyot stop transmits no light (unocculted peak 0)")
    return APLC(pupil, apod, lyot, wl, float(params.band_center_m), float(r_fpm), w, hole,
                u, a_fpm, b_fpm, a_img, peak)
