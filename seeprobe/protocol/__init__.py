"""Protocols: YAML loading with line numbers, the pydantic schema, plan expansion."""

from seeprobe.protocol.loader import LoadedProtocol, load_protocol, load_protocol_text
from seeprobe.protocol.plan import Step, expand, step_seed
from seeprobe.protocol.yamlsrc import ProtocolError

__all__ = ["LoadedProtocol", "ProtocolError", "Step", "expand", "load_protocol",
           "load_protocol_text", "step_seed"]
