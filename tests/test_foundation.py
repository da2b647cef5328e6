"""Foundation: configuration defaults equal the paper's Table 2; overrides; errors; caches."""
import numpy as np
import pytest

from yieldao import Config, InputError
from yieldao._io import atomic_write_bytes, content_key
from yieldao.pipeline.store import ProductStore
from yieldao.cli import main
from yieldao.config import apply_overrides, config_to_toml, load_config


def test_defaults_equal_paper_table2():
    cfg = Config()
    assert cfg.telescope.photometric_diameter_m == 14.0
    assert cfg.telescope.throughput_to_wfs == 0.3
    assert cfg.wfs.central_wavelength_m == pytest.approx(545e-9)
    assert cfg.wfs.bandwidth_fraction == 0.2
    assert cfg.wfs.read_noise_e == 1.0
    assert cfg.wfs.vega_photon_flux_ph_m2_s_nm == 1e8


def test_toml_round_trip(tmp_path):
    cfg = apply_overrides(Config(), ["loop.rates_hz=[50, 500]", "wfs.read_noise_e=0.3"])
    path = tmp_path / "c.toml"
    path.write_text(config_to_toml(cfg))
    assert load_config(path) == cfg
    assert cfg.loop.rates_hz == (50.0, 500.0)


def test_unknown_key_is_an_error(tmp_path):
    with pytest.raises(InputError, match="wfs.read_nois"):
        apply_overrides(Config(), ["wfs.read_nois=2"])
    path = tmp_path / "bad.toml"
    path.write_text("[nosuch]\nx = 1\n")
    with pytest.raises(InputError, match="nosuch"):
        load_config(path)


def test_cli_config_prints_toml(capsys):
    assert main(["config", "--set", "wfs.read_noise_e=2"]) == 0
    out = capsys.readouterr().out
    assert "read_noise_e = 2.0" in out


def test_cli_reports_bad_override(capsys):
    assert main(["config", "--set", "wfs.nope=1"]) == 2
    assert "wfs.nope" in capsys.readouterr().err


def test_cache_is_keyed_by_content_and_rejects_corrupt_files(tmp_path):
    cache = ProductStore(tmp_path)
    a = np.arange(4.0)
    k1 = content_key(a, {"x": 1})
    assert k1 != content_key(a + 1, {"x": 1})
    assert k1 != content_key(a, {"x": 2})
    assert k1 != content_key(a, {"x": 1}, version="other")
    assert cache.get("thing", k1) is None
    assert not cache.has("thing", k1)
    path = cache.put("thing", k1, {"a": a})
    np.testing.assert_array_equal(cache.get("thing", k1)["a"], a)
    assert cache.has("thing", k1)
    assert not cache.has("thing", k1[:20] + "0" * 44)    # same file name, another key
    atomic_write_bytes(path, b"not an npz")
    assert cache.get("thing", k1) is None
    assert not cache.has("thing", k1)


def test_a_key_of_strings_is_their_content_not_their_addresses():
    """An object array's bytes are pointers to its items: two arrays of the same strings
    (a star catalogue's names) had different keys, and a key could even be reused by
    other strings at the same addresses. The key now hashes what the items say."""
    names = np.array(["HIP 1", "HIP 2"], dtype=object)
    again = np.array(["HIP " + str(i) for i in (1, 2)], dtype=object)   # new objects
    assert content_key(names) == content_key(again)
    assert content_key(names) != content_key(np.array(["HIP 1", "HIP 3"], dtype=object))
    assert content_key(names) != content_key(np.array(["HIP 1", "HIP 2"]))   # dtype kept
