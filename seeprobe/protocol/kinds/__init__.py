"""Protocol kinds: one pydantic model per trial type, joined on the ``kind`` field."""

from seeprobe.protocol.kinds.arm import ArmProtocol
from seeprobe.protocol.kinds.diffdrive import DiffDriveProtocol
from seeprobe.protocol.kinds.five_axis import PROTOCOLS as FIVE_AXIS_PROTOCOLS

PROTOCOL_MODELS = (DiffDriveProtocol, ArmProtocol, *FIVE_AXIS_PROTOCOLS)

#: kind name -> model class
KINDS = {}
for _model in PROTOCOL_MODELS:
    for _kind in _model.model_fields["kind"].annotation.__args__:
        KINDS[_kind] = _model

__all__ = ["KINDS", "PROTOCOL_MODELS", "ArmProtocol", "DiffDriveProtocol"]
