"""Message classes by type name, of the interface packages the system uses only: a type name
that comes from the network or a file (a bag's topics) is imported only if it is one of theirs."""
import importlib

INTERFACES = ("vsr_msgs", "std_msgs", "builtin_interfaces", "action_msgs", "unique_identifier_msgs",
              "rcl_interfaces", "rosgraph_msgs", "geometry_msgs", "sensor_msgs", "diagnostic_msgs")


def message_type(type_name: str):
    """The Python class of an installed message type 'pkg/msg/Type' of INTERFACES."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[0] not in INTERFACES or parts[1] != "msg" or not parts[2].isidentifier():
        raise ValueError(f"{type_name[:80]!r} is not a message type of {', '.join(INTERFACES)}")
    package, kind, name = parts
    try:
        kind = getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type {type_name} is not installed") from None
    if not hasattr(kind, "get_fields_and_field_types"):
        raise ValueError(f"{type_name} is not a message type")
    return kind
