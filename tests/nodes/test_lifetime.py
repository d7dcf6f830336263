"""A node process's life (nodes/lifetime.py): the short DDS lease it announces."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from ros_support import SKIP_REASON

pytestmark = pytest.mark.ros
if SKIP_REASON:
    pytest.skip(SKIP_REASON, allow_module_level=True)

from ros_difftransfer.nodes import lifetime  # noqa: E402


def test_the_short_lease_profile_is_written_unless_the_user_has_one(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.setattr(lifetime.tempfile, "gettempdir", lambda: str(tmp_path))
    lifetime.announce_short_lease()
    path = Path(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert path.parent == tmp_path and "<leaseDuration><sec>2</sec><nanosec>0</nanosec>" in path.read_text()
    assert "<leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec>" in path.read_text()
    own = tmp_path / "mine.xml"
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(own))
    lifetime.announce_short_lease()
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(own)
