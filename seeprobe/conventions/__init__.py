"""What every package shares: angles, units from key names, pose <-> column mapping, JSON
cleaning, the ``FILE:LINE`` error of a YAML file, the bad-input error, and the record of a
run's provenance.

This package imports nothing of seeprobe; every other package may import it.
"""

import importlib
from typing import Any

#: name -> submodule; imported on first use, so that importing one convention (the CLI's
#: errors, at start-up) does not load scipy for the pose helpers (PEP 562).
_LAZY = {"circular_mean_deg": "angles", "unwrap_about_deg": "angles", "wrap_deg": "angles",
         "DeviceFault": "errors", "InputError": "errors", "RuntimeFault": "errors",
         "at_path": "jsonclean", "jsonable": "jsonclean", "Devices": "provenance", "Provenance": "provenance",
         "POSE_COLUMNS": "pose", "ROTATION_COLUMNS": "pose", "TRANSLATION_COLUMNS": "pose",
         "pose_from_values": "pose", "pose_values": "pose",
         "UNITS": "units", "is_angle": "units", "unit_of": "units",
         "load_yaml_text": "yamlerr", "yaml_line": "yamlerr"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"seeprobe.conventions.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'seeprobe.conventions' has no attribute {name!r}")


__all__ = sorted(_LAZY)  # the names above, written once
