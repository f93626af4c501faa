import pytest

from spot_gripper_ros.testing import isolated_domain


@pytest.fixture(autouse=True)
def _own_dds_domain(monkeypatch):
    """Give every test its own DDS domain on loopback."""
    for key, value in isolated_domain().items():
        monkeypatch.setenv(key, value)
