"""Where the configs (``conf/``) and the model zoo (``zoo/``) are, in a source checkout and in an installed wheel.

The repository keeps both at its top level; a wheel carries them as package
data of ``hypermd._conf`` and ``hypermd._zoo`` (``pyproject.toml`` maps the
folders there). A checkout is recognised by ``pyproject.toml`` next to the
package, so a clone (editable install or ``PYTHONPATH``) always uses its own
folders; otherwise they are found through :mod:`importlib.resources`.
``HYPERMD_ZOO`` overrides the zoo folder (read by :mod:`hypermd.zoo`).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[1]


def _packaged(name: str, source: str, marker: str) -> Path:
    """The folder ``source`` of a checkout, else the data folder ``hypermd/<name>`` of an installed hypermd."""
    local = _CHECKOUT / source
    if (_CHECKOUT / "pyproject.toml").is_file() and (local / marker).is_file():
        return local
    # hypermd is a regular package, so its files are a real folder (wheels install unzipped)
    found = Path(str(importlib.resources.files("hypermd") / name))
    return found if (found / marker).is_file() else local  # neither: errors name the checkout path


def conf_dir() -> Path:
    """The Hydra config folder (``fit.yaml``, ``evaluate.yaml``, ``prepare.yaml`` and the groups)."""
    return _packaged("_conf", "conf", "fit.yaml")


def zoo_dir() -> Path:
    """The shipped model zoo folder (``index.json`` and the model files); ``HYPERMD_ZOO`` is applied by :mod:`hypermd.zoo`."""
    return _packaged("_zoo", "zoo", "index.json")
