"""The ``ContrastSensitivity`` product: E0, dE_i and the off-axis throughput of the APLC.

Paper section 2.3 (``subsec:Modal_Contrast``, Fig. 3, Table 1 third column) and appendix
``long_exp_contrast``: the long-exposure normalised intensity for zero-mean, mutually
uncorrelated modal coefficients of variances <a_i^2> is

    I = |E0|^2 + sum_i <a_i^2> |dE_i|^2                  (eq. 20 (``MeanContrast_calculation``))

at each wavelength; band-averaged maps are the equal-weight mean over the wavelengths
(flat stellar spectrum across the band).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._fitsmeta import config_hdu, fits_text, stamp_header
from .._io import atomic_path
from .._raster import annulus_means
from ..defaults import LUVOIR_A_DIAMETER_M, SERIES_NAMES, TABLE1
from ..errors import InputError, check_choice, check_finite, check_shape
from ..products import CoronagraphPhotometry

__all__ = ["ContrastSensitivity", "from_table1", "table1_scales"]

FITS_FORMAT = "yieldao.ContrastSensitivity/1"


@dataclass(frozen=True)
class ContrastSensitivity:
    """Field of the coronagraph without aberration and its derivative per mode.

    Attributes
    ----------
    wavelengths_m : (n_wl,) float64
    image_lod : (M,) float64
        Science-plane pixel-centre coordinates in lambda0/D at band centre (both axes).
    e0 : (n_wl, M, M) complex128
        Unaberrated field normalised to the peak of the unocculted PSF at each wavelength.
    de_per_m : (n_modes, n_wl, M, M) complex128
        dE_i/da_i: field change per metre RMS of modal coefficient (linearised).
    dark_hole : (M, M) bool
        Dark-hole pixels (3.5-12 lambda0/D by default).
    separation_lod : (n_sep,) float64
        Separations of the throughput curve [lambda0/D].
    core_throughput : (n_sep,) float64
        Energy of an off-axis point source inside the photometric core at the detector,
        relative to the energy entering the telescope pupil (band average). See
        :func:`yieldao.coronagraph.throughput.core_throughput` for the core definition.
    core_area_lod2 : (n_sep,) float64
        Solid angle of the photometric core [(lambda0/D)^2].
    band_center_m : float
    diameter_m : float
        D, the diameter lambda/D refers to [m].
    label : str
    metadata : dict
        Free-form provenance (apodizer, design figures, source of tabulated values, ...).
    sky_throughput : (n_sep,) float64 or None
        Extended-source throughput (apodizer x mask transmission x Lyot stop) at each
        separation, :func:`yieldao.coronagraph.throughput.offaxis_photometry`.
    peak_per_lod2 : float or None
        Unocculted coronagraphic PSF peak per (lambda0/D)^2 over the entering energy
        (the normalisation of every contrast of this product,
        :func:`yieldao.coronagraph.throughput.unocculted_peak_per_lod2`).
    bandwidth_fraction : float or None
        Fractional width of the band the wavelengths sample.
    collecting_area_m2 : float or None
        Collecting area of the entrance pupil the model propagated [m^2].
    pupil_id : str
        Identity of that pupil (label and content hash).
    pupil_npix, static_pupil_npix : int
        Pixels across the pupil of the model of dE_i and the photometry, and of the model
        of E0 (issue 25: the static field needs a finer grid); 0 when unknown.
    """

    wavelengths_m: np.ndarray
    image_lod: np.ndarray
    e0: np.ndarray
    de_per_m: np.ndarray
    dark_hole: np.ndarray
    separation_lod: np.ndarray
    core_throughput: np.ndarray
    core_area_lod2: np.ndarray
    band_center_m: float = 550e-9
    diameter_m: float = LUVOIR_A_DIAMETER_M
    label: str = ""
    metadata: dict = field(default_factory=dict)
    sky_throughput: np.ndarray | None = None
    peak_per_lod2: float | None = None
    bandwidth_fraction: float | None = None
    collecting_area_m2: float | None = None
    pupil_id: str = ""
    pupil_npix: int = 0
    static_pupil_npix: int = 0

    def __post_init__(self):
        wl = check_shape("wavelengths_m", check_finite("wavelengths_m", self.wavelengths_m),
                         ndim=1)
        if wl.size < 1 or np.any(wl <= 0):
            raise InputError("wavelengths_m must be a non-empty array of positive values")
        u = check_shape("image_lod", check_finite("image_lod", self.image_lod), ndim=1)
        if u.size < 2 or np.any(np.diff(u) <= 0):
            raise InputError("image_lod must be strictly increasing with >= 2 samples")
        m = u.size
        e0 = check_shape("e0", check_finite("e0", self.e0), shape=(wl.size, m, m))
        de = check_finite("de_per_m", self.de_per_m)
        if de.ndim != 4 or de.shape[1:] != (wl.size, m, m):
            raise InputError(f"de_per_m must have shape (n_modes, {wl.size}, {m}, {m}), "
                             f"got {de.shape}")
        dh = check_shape("dark_hole", self.dark_hole, shape=(m, m))
        if dh.dtype != bool:
            dh = dh.astype(bool)
        if not dh.any():
            raise InputError("dark_hole selects no pixel")
        sep = check_shape("separation_lod", check_finite("separation_lod",
                                                         self.separation_lod), ndim=1)
        for name in ("core_throughput", "core_area_lod2"):
            check_shape(name, check_finite(name, getattr(self, name)), shape=(sep.size,))
        if self.sky_throughput is not None:
            sky = check_shape("sky_throughput", check_finite("sky_throughput",
                                                             self.sky_throughput),
                              shape=(sep.size,))
            object.__setattr__(self, "sky_throughput", np.asarray(sky, dtype=float))
        object.__setattr__(self, "e0", e0.astype(complex, copy=False))
        object.__setattr__(self, "de_per_m", de.astype(complex, copy=False))
        object.__setattr__(self, "dark_hole", dh)

    # ------------------------------------------------------------------ properties
    @property
    def photometry(self) -> CoronagraphPhotometry:
        """The off-axis photometry of this coronagraph (:class:`~yieldao.products.CoronagraphPhotometry`
        on the throughput curve's separations), what the contrast map carries."""
        return CoronagraphPhotometry.of(self)

    @property
    def n_modes(self) -> int:
        return self.de_per_m.shape[0]

    @property
    def n_wavelengths(self) -> int:
        return self.wavelengths_m.size

    @property
    def central_index(self) -> int:
        """Index of the wavelength nearest the band centre."""
        return int(np.argmin(np.abs(self.wavelengths_m - self.band_center_m)))

    def separation_map_lod(self) -> np.ndarray:
        """Distance of each science pixel from the star [lambda0/D], (M, M)."""
        return np.hypot(self.image_lod[None, :], self.image_lod[:, None])

    def de2_band(self) -> np.ndarray:
        """Band-averaged |dE_i|^2 maps per m^2 of coefficient variance, (n_modes, M, M)."""
        return np.mean(np.abs(self.de_per_m) ** 2, axis=1)

    def static_intensity(self) -> np.ndarray:
        """Band-averaged |E0|^2, (M, M)."""
        return np.mean(np.abs(self.e0) ** 2, axis=0)

    # ------------------------------------------------------------------ long exposure
    def intensity(self, variances_m2, wavelength_index: int | None = None) -> np.ndarray:
        """Long-exposure normalised intensity maps (eq. 20 (``MeanContrast_calculation``)).

        Parameters
        ----------
        variances_m2 : (..., n_modes) array
            Temporal variances <a_i^2> of the modal coefficients [m^2]; any leading
            shape (e.g. magnitudes x scenarios) gives a stack of maps. A shorter last axis
            uses the first modes only.
        wavelength_index : int, optional
            One wavelength instead of the band average.

        Returns
        -------
        (..., M, M) float64
        """
        var = check_finite("variances_m2", variances_m2).astype(float)
        if var.ndim == 0:
            raise InputError("variances_m2 must have a last axis of modes")
        n = var.shape[-1]
        if n > self.n_modes:
            raise InputError(f"variances_m2 has {n} modes, the product holds {self.n_modes}")
        if np.any(var < 0):
            raise InputError("variances_m2 must be >= 0")
        if wavelength_index is None:
            static, de2 = self.static_intensity(), self.de2_band()[:n]
        else:
            k = int(wavelength_index)
            if not 0 <= k < self.n_wavelengths:
                raise InputError(f"wavelength_index = {k} outside [0, {self.n_wavelengths - 1}]")
            static = np.abs(self.e0[k]) ** 2
            de2 = np.abs(self.de_per_m[:n, k]) ** 2
        flat = var.reshape(-1, n) @ de2.reshape(n, -1)
        return static + flat.reshape(var.shape[:-1] + static.shape)

    def dark_hole_mean(self, maps: np.ndarray) -> np.ndarray:
        """Mean of (..., M, M) maps over the dark-hole pixels -> (...)."""
        maps = np.asarray(maps)
        if maps.shape[-2:] != self.dark_hole.shape:
            raise InputError(f"maps must end with {self.dark_hole.shape}, got {maps.shape}")
        return maps[..., self.dark_hole].mean(axis=-1)

    def mean_contrast(self, variances_m2) -> np.ndarray:
        """Dark-hole mean of the long-exposure intensity for each variance vector."""
        return self.dark_hole_mean(self.intensity(variances_m2))

    def static_contrast(self) -> float:
        """Dark-hole mean of the band-averaged |E0|^2."""
        return float(self.dark_hole_mean(self.static_intensity()))

    def azimuthal_profile(self, maps: np.ndarray, bin_width_lod: float | None = None):
        """Azimuthal mean of (..., M, M) maps in annuli of ``bin_width_lod``.

        Returns (separation_lod (n_bins,), profile (..., n_bins)); bins without pixels are
        NaN-free by construction (only bins holding pixels are returned). Default width:
        one pixel.
        """
        maps = np.asarray(maps, float)
        if maps.shape[-2:] != self.dark_hole.shape:
            raise InputError(f"maps must end with {self.dark_hole.shape}, got {maps.shape}")
        width = self.image_lod[1] - self.image_lod[0] if bin_width_lod is None \
            else float(bin_width_lod)
        if not width > 0:
            raise InputError(f"bin_width_lod = {bin_width_lod!r} must be > 0")
        return annulus_means(self.separation_map_lod(), maps, width)

    def mode_table(self, rms_m: float = 10e-12) -> dict:
        """Per-mode dark-hole statistics of |dE_i|^2 for ``rms_m`` RMS (Table 1, column 3).

        At the central wavelength. Table 1 quotes the "RMS |dE|^2" of the dark hole; both
        the mean and the root-mean-square over the dark-hole pixels are returned.

        Returns
        -------
        dict of (n_modes,) arrays: ``mode`` (1-based), ``mean_de2``, ``rms_de2``,
        ``mean_de2_band`` (band average).
        """
        k = self.central_index
        de2 = np.abs(self.de_per_m[:, k][:, self.dark_hole]) ** 2 * rms_m ** 2
        band = self.de2_band()[:, self.dark_hole] * rms_m ** 2
        return {"mode": np.arange(1, self.n_modes + 1), "mean_de2": de2.mean(axis=1),
                "rms_de2": np.sqrt(np.mean(de2 ** 2, axis=1)),
                "mean_de2_band": band.mean(axis=1)}

    def truncate(self, n_modes: int) -> "ContrastSensitivity":
        """The first ``n_modes`` modes."""
        from dataclasses import replace
        return replace(self, de_per_m=self.de_per_m[:n_modes])

    # ------------------------------------------------------------------ FITS
    def to_fits(self, path, *, config=None, provenance: dict | None = None) -> Path:
        """Write the product to a FITS file atomically (layout in :meth:`from_fits`).

        The primary header also carries DATE, ORIGIN, YAOVERS and the ``provenance``
        cards (e.g. ``MODSHA``: SHA-256 of the modes file); ``config`` (a
        :class:`~yieldao.defaults.Config` or TOML text) is recorded in a ``CONFIG``
        extension (:func:`yieldao._fitsmeta.read_fits_config`).
        """
        from astropy.io import fits

        prim = fits.PrimaryHDU()
        h = prim.header
        h["FORMAT"] = FITS_FORMAT
        h["LAMBDA0"] = (self.band_center_m, "band centre [m]")
        h["DIAM"] = (self.diameter_m, "diameter D for lambda/D [m]")
        h["LABEL"] = fits_text(self.label)
        for key, unit in (("peak_per_lod2", "PEAKNORM"), ("bandwidth_fraction", "BANDFRAC"),
                          ("collecting_area_m2", "COLLAREA")):
            if getattr(self, key) is not None:
                h[unit] = float(getattr(self, key))
        h["PUPILID"] = fits_text(self.pupil_id)
        h["PUPNPIX"] = (int(self.pupil_npix), "pupil px of the dE_i / photometry model")
        h["SPUPNPIX"] = (int(self.static_pupil_npix), "pupil px of the E0 model")
        for key, value in sorted(self.metadata.items()):
            if isinstance(value, (int, float, str, bool)):   # other types are not kept
                h["HIERARCH META " + str(key)] = value
        hdus = [prim,
                fits.ImageHDU(self.wavelengths_m, name="WAVELEN"),
                fits.ImageHDU(self.image_lod, name="IMAGELOD"),
                fits.ImageHDU(self.e0.real, name="E0_RE"),
                fits.ImageHDU(self.e0.imag, name="E0_IM"),
                fits.ImageHDU(self.de_per_m.real, name="DE_RE"),
                fits.ImageHDU(self.de_per_m.imag, name="DE_IM"),
                fits.ImageHDU(self.dark_hole.astype(np.uint8), name="DARKHOLE"),
                fits.BinTableHDU.from_columns([
                    fits.Column("separation_lod", "D", array=self.separation_lod),
                    fits.Column("core_throughput", "D", array=self.core_throughput),
                    fits.Column("core_area_lod2", "D", array=self.core_area_lod2)]
                    + ([fits.Column("sky_throughput", "D", array=self.sky_throughput)]
                       if self.sky_throughput is not None else []),
                    name="THROUGHPUT")]
        hdus[1].header["BUNIT"] = ("m", "wavelengths")
        # lambda0/D has no FITS unit string: a dimensionless angle ratio
        hdus[2].header["BUNIT"] = ("", "[lambda0/D] pixel-centre coordinates")
        for h3 in hdus[3:5]:
            h3.header["BUNIT"] = ("", "field normalised to the unocculted peak")
        for h5 in hdus[5:7]:
            h5.header["BUNIT"] = ("m-1", "per metre RMS of modal coefficient")
            h5.header["COMMENT"] = "normalised field per metre RMS of modal coefficient"
        hdus[-1].header["TTYPE1"] = ("separation_lod", "[lambda0/D] angular separation")
        hdus[-1].header["TTYPE3"] = ("core_area_lod2", "[(lambda0/D)^2] aperture area")
        stamp_header(h, provenance)
        if config is not None:
            hdus.append(config_hdu(config))
        path = Path(path)
        with atomic_path(path) as tmp:
            fits.HDUList(hdus).writeto(tmp, overwrite=True)
        return path

    @classmethod
    def from_fits(cls, path) -> "ContrastSensitivity":
        """Read a product written by :meth:`to_fits` or by an external tool.

        Layout (extension names): WAVELEN (n_wl,) [m]; IMAGELOD (M,) [lambda0/D];
        E0_RE, E0_IM (n_wl, M, M); DE_RE, DE_IM (n_modes, n_wl, M, M) [1/m]; DARKHOLE
        (M, M) 0/1 (optional: 3.5-12 lambda0/D if absent); THROUGHPUT table (optional);
        CONFIG table (optional, the configuration TOML; not needed to read).
        Primary header: LAMBDA0 [m], DIAM [m] (optional). FALCO or PROPER users can write
        their E0 and dE cubes in this layout.
        """
        from astropy.io import fits
        path = Path(path)
        if not path.is_file():
            raise InputError(f"sensitivity file {str(path)!r} does not exist")
        try:
            with fits.open(path) as hdul:
                names = {h.name for h in hdul}
                for need in ("WAVELEN", "IMAGELOD", "E0_RE", "E0_IM", "DE_RE", "DE_IM"):
                    if need not in names:
                        raise InputError(f"{path}: missing FITS extension {need!r}")
                h = hdul[0].header
                wl = np.array(hdul["WAVELEN"].data, float)
                u = np.array(hdul["IMAGELOD"].data, float)
                e0 = hdul["E0_RE"].data + 1j * hdul["E0_IM"].data
                de = hdul["DE_RE"].data + 1j * hdul["DE_IM"].data
                if "DARKHOLE" in names:
                    dh = np.array(hdul["DARKHOLE"].data).astype(bool)
                else:
                    r = np.hypot(u[None, :], u[:, None])
                    dh = (r >= 3.5) & (r <= 12.0)
                if "THROUGHPUT" in names:
                    t = hdul["THROUGHPUT"].data
                    sep = np.array(t["separation_lod"], float)
                    thr = np.array(t["core_throughput"], float)
                    area = np.array(t["core_area_lod2"], float)
                    sky = (np.array(t["sky_throughput"], float)
                           if "sky_throughput" in t.columns.names else None)
                else:
                    sep = thr = area = np.zeros(0)
                    sky = None
                extra = {key: float(h[card]) for key, card in (
                    ("peak_per_lod2", "PEAKNORM"), ("bandwidth_fraction", "BANDFRAC"),
                    ("collecting_area_m2", "COLLAREA")) if card in h}
                extra["pupil_id"] = str(h.get("PUPILID", ""))
                extra.update(pupil_npix=int(h.get("PUPNPIX", 0)),
                             static_pupil_npix=int(h.get("SPUPNPIX", 0)))
                meta = {k[5:]: v for k, v in h.items() if k.startswith("META ")}
                lam0 = float(h.get("LAMBDA0", wl[len(wl) // 2]))
                diam = float(h.get("DIAM", 15.0))
                label = str(h.get("LABEL", path.stem))
        except InputError:
            raise
        except Exception as exc:  # astropy/IO errors -> named input error
            raise InputError(f"cannot read sensitivity FITS {str(path)!r}: {exc}") from None
        return cls(wl, u, e0, de, dh, sep, thr, area, lam0, diam, label, meta,
                   sky_throughput=sky, **extra)


def table1_scales(series: str, template: ContrastSensitivity) -> np.ndarray:
    """(10,) factors on the first ten modes' dE_i of ``template`` that make each mode's
    dark-hole mean |dE_i|^2 at the central wavelength, for 10 pm RMS, equal Table 1's
    third column (x 1e-10); 0 where Table 1 gives 0.0."""
    check_choice("series", series, [s for s in SERIES_NAMES if s != "random"])
    if template.n_modes < 10:
        raise InputError(f"the template has {template.n_modes} modes; Table 1 needs 10")
    rows = [r for r in TABLE1 if r[0] == series]
    want = np.array([r[4] for r in rows]) * 1e-10
    have = template.mode_table(10e-12)["mean_de2"][:10]
    if np.any(have <= 0):
        raise InputError("a template mode has no light in the dark hole; cannot rescale it")
    return np.sqrt(want / have)


def from_table1(series: str, template: ContrastSensitivity) -> ContrastSensitivity:
    """Paper-calibrated sensitivities: each mode's own map rescaled to Table 1's third column.

    Mode i's dE_i of ``template`` (its spatial profile and wavelength dependence) is scaled
    so that its dark-hole mean |dE_i|^2 at the central wavelength for 10 pm RMS equals
    Table 1's value (x 1e-10, read as the dark-hole mean, as :meth:`mode_table` reports
    it; :func:`table1_scales`). E0, the grid and the throughput curve are those of
    ``template``. Issue 25: the former flat maps (Table 1's value uniform over the dark
    hole) lost the profile -- the dynamic contrast peaks at 4.5-5 lambda/D at ~3x its
    mean, where the exoEarths are -- and were optimistic by up to 1.7x in relative yield.
    """
    scale = table1_scales(series, template)
    de = template.de_per_m[:10] * scale[:, None, None, None]
    meta = dict(template.metadata)
    meta["sensitivity_source"] = (f"paper Table 1 series {series} (Potier et al. 2022): the "
                                  "model's maps rescaled to its dark-hole means")
    from dataclasses import replace
    return replace(template, de_per_m=de, label=f"table1-{series}", metadata=meta)
