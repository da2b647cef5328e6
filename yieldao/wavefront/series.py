"""OPD series I/O: FITS cubes (astropy) and ``.npy``/``.npz`` loaders, a FITS writer, and a
zero-phase high-pass filter.

FITS convention written by :func:`write_opd_fits` (and read back exactly):
primary HDU = float32 cube (n_frames, N, N) [BUNIT = 'm'], header ``RATE_HZ`` (frames per
second), ``TAXIS = 'first'``; image extension ``MASK`` (uint8, 1 inside the pupil).
Other FITS cubes are accepted with the time axis first or last (``time_axis``), the rate
from the ``sample_rate_hz`` argument or from the header (``RATE_HZ``, ``SAMPRATE``,
``FPS``, or ``DT``/``CDELT3`` in seconds), units from ``BUNIT`` (m, um, nm, pm).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from .._fitsmeta import config_hdu, fits_text, header_float, stamp_header
from .._io import atomic_path
from ..defaults import TIME_AXES
from ..errors import InputError, check_choice, check_in_range, check_integer, check_positive
from .products import OPDSeries

__all__ = ["load_opd_series", "write_opd_fits", "highpass_opd", "highpass_response"]

_UNIT_TO_M = {"m": 1.0, "meter": 1.0, "meters": 1.0, "um": 1e-6, "micron": 1e-6,
              "nm": 1e-9, "pm": 1e-12}


def highpass_response(freq_hz, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Power response |H(f)|^2 = (f/fc)^(2n) / (1 + (f/fc)^(2n)) of a Butterworth high-pass.

    ``cutoff_hz = 0`` means no filter (response 1). Used both by the synthetic generator
    (on its spectra) and by :func:`highpass_opd` (on data).
    """
    f = np.asarray(freq_hz, dtype=float)
    check_in_range("highpass cutoff_hz", cutoff_hz, 0.0, None)
    check_integer("highpass order", order, 1, 16)
    if cutoff_hz == 0:
        return np.ones_like(f)
    x = (np.abs(f) / cutoff_hz) ** (2 * order)
    return x / (1.0 + x)


def highpass_opd(opd_m: np.ndarray, sample_interval_s: float, cutoff_hz: float,
                 order: int = 2, chunk_pixels: int = 2048) -> np.ndarray:
    """Zero-phase high-pass filter of an OPD cube along time (Fourier domain).

    The paper ignores dynamics below ~1 Hz (left to telescope control, section 2.1); this
    applies the amplitude response sqrt(|H|^2) of :func:`highpass_response` frequency by
    frequency, so the filtered series' PSD is the input PSD times |H|^2. The DC term is
    removed. Pixels are processed in chunks to bound memory.
    """
    check_positive("sample_interval_s", sample_interval_s)
    nyquist = 0.5 / sample_interval_s
    if cutoff_hz >= nyquist:
        raise InputError(f"highpass cut-off {cutoff_hz:g} Hz must be below the Nyquist "
                         f"frequency {nyquist:g} Hz of the series")
    n = opd_m.shape[0]
    flat = opd_m.reshape(n, -1)
    gain = np.sqrt(highpass_response(np.fft.rfftfreq(n, sample_interval_s), cutoff_hz,
                                     order))[:, None]
    out = np.empty_like(flat, dtype=np.float32)
    for j in range(0, flat.shape[1], chunk_pixels):
        block = np.fft.rfft(flat[:, j:j + chunk_pixels].astype(np.float64), axis=0)
        out[:, j:j + chunk_pixels] = np.fft.irfft(block * gain, n, axis=0)
    return out.reshape(opd_m.shape)


def _read_fits_cube(path: Path):
    """(data, header of the HDU holding it, MASK extension or None) of a FITS cube.

    The cube is the primary HDU's data, or -- when the primary HDU is empty, as in many
    archives -- the first image extension holding a 3-D array. Unreadable, truncated or
    non-FITS files raise InputError.
    """
    import warnings

    from astropy.io import fits
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with fits.open(path, memmap=False) as hdul:
                hdus = [h for h in hdul if isinstance(h, (fits.PrimaryHDU, fits.ImageHDU,
                                                           fits.CompImageHDU))]
                cube_hdu = next((h for h in hdus if h.name != "MASK" and h.data is not None
                                 and np.ndim(h.data) == 3), None)
                if cube_hdu is None:
                    shapes = [f"{h.name or 'PRIMARY'}: "
                              f"{'empty' if h.data is None else np.shape(h.data)}"
                              for h in hdul]
                    raise InputError(f"{path.name}: no 3-D image (n_frames, N, N) in any HDU "
                                     f"({'; '.join(shapes)})")
                data = np.array(cube_hdu.data)
                header = cube_hdu.header.copy()
                mask = (np.asarray(hdul["MASK"].data).astype(bool)
                        if "MASK" in hdul and hdul["MASK"].data is not None else None)
    except InputError:
        raise
    except Exception as exc:  # astropy raises OSError, TypeError, ValueError, ... here
        size = path.stat().st_size
        raise InputError(f"{path.name}: not a readable FITS file (empty, truncated or "
                         f"corrupt? {size} bytes; "
                         f"{type(exc).__name__}: {exc})") from None
    return data, header, mask


def _rate_from_header(header, name: str) -> tuple[float, str] | tuple[None, None]:
    """(frame rate [Hz], the card it came from) of a FITS header, or (None, None): the
    first of ``RATE_HZ``, ``SAMPRATE``, ``FPS`` [Hz] or ``DT``, ``CDELT3`` [s] (a zero
    interval skipped); a card that is not a positive number is an error naming it
    (:func:`yieldao._fitsmeta.header_float`)."""
    for key in ("RATE_HZ", "SAMPRATE", "FPS"):
        rate = header_float(header, key, name, 0.0, 1e12, "Hz", low_inclusive=False)
        if rate is not None:
            return rate, f"header {key}"
    for key in ("DT", "CDELT3"):
        dt = header_float(header, key, name, 0.0, 1e12, "s")
        if dt:
            return 1.0 / dt, f"header {key} = {dt:g} s"
    return None, None


def _orient(cube: np.ndarray, time_axis: str) -> np.ndarray:
    if cube.ndim != 3:
        raise InputError(f"an OPD series must be a 3-D cube, got {cube.ndim}-D with shape "
                         f"{cube.shape}")
    check_choice("time_axis", time_axis, TIME_AXES)
    if time_axis == "auto":
        if cube.shape[1] == cube.shape[2]:
            time_axis = "first"
        elif cube.shape[0] == cube.shape[1]:
            time_axis = "last"
        else:
            raise InputError(f"cannot tell the time axis of a cube of shape {cube.shape}: "
                             "give it: --time-axis first|last on the command line, config "
                             "series.file_time_axis, or time_axis= in Python")
    return cube if time_axis == "first" else np.moveaxis(cube, -1, 0)


def load_opd_series(path, *, sample_rate_hz: float | None = None, time_axis: str = "auto",
                    mask=None, units: str | None = None, highpass_hz: float = 0.0,
                    highpass_order: int = 2, name: str | None = None,
                    override_file_rate: bool = False) -> OPDSeries:
    """Load an OPD time series from a FITS cube, ``.npy`` or ``.npz`` file.

    Parameters
    ----------
    path : str or Path
    sample_rate_hz : float, optional
        Frame rate; required unless the file carries it (FITS header ``RATE_HZ``,
        ``SAMPRATE``, ``FPS``, ``DT`` or ``CDELT3``, or an npz key ``sample_rate_hz`` /
        ``sample_interval_s``). One that differs from the file's own rate (relative
        difference > 1e-9) is an error unless ``override_file_rate``.
    time_axis : {"auto", "first", "last"}
        Position of the time axis; "auto" takes the axis that is not one of two equal ones.
    mask : (N, N) bool array, optional
        Pupil mask; default: the file's ``MASK`` extension / ``mask`` key, else the pixels
        that are non-zero in any frame.
    units : str, optional
        Units of the stored values (m, um, nm, pm); default from BUNIT, else metres.
    highpass_hz : float
        High-pass cut-off applied after loading (0 = none, the default: the data are
        returned as stored). The paper ignores dynamics below ~1 Hz; pass 1.0 to follow it.
    highpass_order : int
    name : str, optional
    override_file_rate : bool
        Let ``sample_rate_hz`` replace a rate the file states (a header known to be
        wrong); default False: a conflict is an :class:`~yieldao.errors.InputError`.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"OPD series file {str(path)!r} does not exist")
    header_rate, rate_source = None, None
    file_mask = None
    suffix = "".join(path.suffixes[-2:]).lower() if path.suffix == ".gz" else path.suffix.lower()
    if suffix in (".fits", ".fit", ".fts", ".fits.gz"):
        cube, header, file_mask = _read_fits_cube(path)
        header_rate, rate_source = _rate_from_header(header, path.name)
        if units is None and "BUNIT" in header:
            units = str(header["BUNIT"]).strip().lower()
        if str(header.get("TAXIS", "")).lower() in ("first", "last") and time_axis == "auto":
            time_axis = str(header["TAXIS"]).lower()
    elif suffix == ".npy":
        try:
            cube = np.load(path, allow_pickle=False)
        except ValueError as exc:
            why = ("it holds Python objects, which are never unpickled" if "pickle" in
                   str(exc) else f"not a valid .npy file ({exc})")
            raise InputError(f"{path.name}: cannot read as an OPD cube: {why}") from None
        except (OSError, EOFError) as exc:
            raise InputError(f"{path.name}: not a readable .npy file ({exc})") from None
    elif suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                keys = list(data.files)
                key = "opd" if "opd" in keys else next((k for k in keys if data[k].ndim == 3),
                                                        None)
                if key is None:
                    raise InputError(f"{path.name}: no 3-D array (expected key 'opd')")
                cube = data[key]
                if "mask" in keys:
                    file_mask = data["mask"].astype(bool)
                if "sample_rate_hz" in keys:
                    header_rate, rate_source = float(data["sample_rate_hz"]), "key sample_rate_hz"
                elif "sample_interval_s" in keys:
                    header_rate = 1.0 / float(data["sample_interval_s"])
                    rate_source = "key sample_interval_s"
                if units is None and "units" in keys:
                    units = str(data["units"])
        except InputError:
            raise
        except (ValueError, OSError, EOFError, KeyError, TypeError) as exc:
            why = ("it holds Python objects, which are never unpickled" if "pickle" in
                   str(exc) else f"not a valid .npz file ({exc})")
            raise InputError(f"{path.name}: cannot read as an OPD cube: {why}") from None
    else:
        raise InputError(f"unsupported OPD file type {path.suffix!r}: use .fits, .npy or .npz")
    cube = np.asarray(cube)
    if cube.dtype.kind == "c":
        raise InputError(f"{path.name}: the cube is complex ({cube.dtype}); an OPD is real "
                         "-- store its real part (or the phase in m) explicitly")
    if cube.dtype.kind not in "biuf":
        raise InputError(f"{path.name}: the cube must hold numbers, got dtype {cube.dtype}")
    if cube.dtype.kind != "f":
        # integers or booleans read as metres would be a silent wrong answer (an int16
        # cube of nm counts gave "total RMS 9.9e14 pm")
        raise InputError(f"{path.name}: OPD cubes must be floating point, got dtype "
                         f"{cube.dtype}; convert it (e.g. cube.astype(np.float32)) and give "
                         "its units (FITS BUNIT or npz key 'units': m, um, nm, pm)")
    cube = _orient(np.asarray(cube), time_axis)
    if header_rate is not None and not (np.isfinite(header_rate) and header_rate > 0):
        raise InputError(f"{path.name}: its frame rate ({rate_source}) = {header_rate!r} Hz "
                         "must be finite and > 0")
    if (sample_rate_hz is not None and header_rate is not None and not override_file_rate
            and not np.isclose(sample_rate_hz, header_rate, rtol=1e-9, atol=0)):
        raise InputError(f"{path.name} states its frame rate, {header_rate:g} Hz "
                         f"({rate_source}), and {sample_rate_hz:g} Hz was given (--frame-rate "
                         "or series.file_frame_rate_hz): drop the given rate to use the "
                         "file's, or add --override-frame-rate (config "
                         "series.file_frame_rate_override = true) to use it instead")
    rate = sample_rate_hz if sample_rate_hz is not None else header_rate
    if rate is None:
        raise InputError(f"{path.name}: the frame rate is not in the file; give it: "
                         "--frame-rate HZ on the command line, config "
                         "series.file_frame_rate_hz, or sample_rate_hz= in Python")
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(f"sample_rate_hz = {rate!r} must be finite and > 0")
    units = (units or "m").lower()
    if units not in _UNIT_TO_M:
        raise InputError(f"units {units!r} not one of {sorted(_UNIT_TO_M)}")
    if mask is None:
        mask = file_mask
    finite = np.isfinite(cube) if cube.dtype.kind == "f" else None
    if mask is None:
        # the pupil: pixels non-zero and finite in some frame -- NaN (or 0) outside the
        # pupil is the usual way to store a cube; NaN inside stays an error below
        with np.errstate(invalid="ignore"):
            nonzero = cube != 0
            mask = np.any(nonzero & finite if finite is not None else nonzero, axis=0)
    mask = np.asarray(mask)
    if mask.shape != cube.shape[1:]:
        raise InputError(f"mask shape {mask.shape} does not match the frame shape "
                         f"{cube.shape[1:]}")
    mask = mask.astype(bool)
    if not mask.any():
        hint = ("; float16 cannot hold OPDs in metres (it underflows below 6e-8): store "
                "float32" if cube.dtype == np.float16 else "")
        raise InputError(f"{path.name}: the pupil is empty (every pixel is 0 or NaN in "
                         f"every frame; dtype {cube.dtype}){hint}")
    if finite is not None:
        bad = ~finite & mask[None]
        if bad.any():
            t, y, x = (int(i) for i in np.argwhere(bad)[0])
            raise InputError(f"{path.name}: {int(bad.sum())} non-finite value(s) (NaN or inf) "
                             f"inside the pupil; first at frame {t}, pixel ({y}, {x})")
        if not finite.all():
            cube = np.where(mask[None], cube, 0)
    opd = cube.astype(np.float32) * np.float32(_UNIT_TO_M[units])
    if highpass_hz:
        opd = highpass_opd(np.where(mask, opd, 0), 1.0 / rate, highpass_hz, highpass_order)
    return OPDSeries(opd_m=opd, mask=mask.astype(bool), sample_interval_s=1.0 / rate,
                     name=name or path.stem,
                     metadata={"source": str(path), "highpass_hz": float(highpass_hz)})


def write_opd_fits(series: OPDSeries, path, overwrite: bool = True, *, config=None,
                   provenance: dict | None = None) -> Path:
    """Write a series as a FITS cube that :func:`load_opd_series` reads back exactly.

    The primary header also carries DATE, ORIGIN, YAOVERS and the ``provenance`` cards;
    ``config`` (a :class:`~yieldao.defaults.Config` or TOML text) goes to a ``CONFIG``
    extension (:func:`yieldao._fitsmeta.read_fits_config`).
    """
    from astropy.io import fits


    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(f"{str(path)!r} exists (overwrite=False)")
    hdr = fits.Header()
    hdr["BUNIT"] = ("m", "optical path difference")
    hdr["RATE_HZ"] = (float(series.sample_rate_hz), "frames per second")
    hdr["DT"] = (float(series.sample_interval_s), "[s] time between frames")
    hdr["TAXIS"] = ("first", "time axis position in the cube")
    hdr["SERIES"] = fits_text(series.name)
    hdr["CREATOR"] = f"yieldao {__version__}"
    for k, v in list(series.metadata.items())[:40]:
        if isinstance(v, (int, float, str, bool)) and len(str(k)) <= 60:
            hdr[f"HIERARCH YIELDAO {str(k).upper()}"] = v
    stamp_header(hdr, provenance)
    primary = fits.PrimaryHDU(np.asarray(series.opd_m, dtype=np.float32), header=hdr)
    mask_hdu = fits.ImageHDU(series.mask.astype(np.uint8), name="MASK")
    extra = [config_hdu(config)] if config is not None else []
    with atomic_path(path) as tmp:
        fits.HDUList([primary, mask_hdu] + extra).writeto(tmp, overwrite=True)
    return path
