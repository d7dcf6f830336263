"""Shared test settings: DDS stays on this machine, in a domain of this run's own; the user's
library of solved transfers is off (a run starts from the source unless a test names a library)."""

import os
from collections.abc import Iterator

import pytest

os.environ["DIFFTRANSFER_LIBRARY"] = "off"

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))


@pytest.fixture
def registered_tasks() -> Iterator[dict]:
    """The task registry, restored in place after the test (a test may register task files)."""
    from ros_difftransfer.tasks import TASKS

    saved = dict(TASKS)
    yield TASKS
    TASKS.clear()
    TASKS.update(saved)
