"""Session-wide fixtures: one content-keyed cache folder shared by the end-to-end tests
(series PCA and coronagraph sensitivities are keyed by content, so sharing is safe and
only saves time)."""
import pytest


@pytest.fixture(scope="session")
def shared_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("yieldao-cache")
