"""Where a task's files are: the source tree's assets/ and bags/, and the installed Franka Kitchen model."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets"
BAGS_DIR = Path(__file__).resolve().parents[2] / "bags"
#: Franka Kitchen's model, read from the installed gymnasium-robotics package (never copied here).
PACKAGE = "gymnasium_robotics"
MODEL = Path("envs", "assets", "kitchen_franka", "kitchen_assets", "kitchen_env_model.xml")


def kitchen_model_path() -> Path:
    """The installed benchmark's `kitchen_env_model.xml` (found without importing gymnasium)."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(
            f"Franka Kitchen's assets need the {PACKAGE} package: pip install gymnasium-robotics==1.4.2"
        )
    path = Path(next(iter(spec.submodule_search_locations))) / MODEL
    if not path.is_file():
        raise FileNotFoundError(f"{PACKAGE} is installed but has no {MODEL}")
    return path
