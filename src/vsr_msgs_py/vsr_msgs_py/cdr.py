"""The leading fields of a serialized run message, read from its CDR bytes without decoding
the rest (a result carries every sample): what the recorder and the bag readers sort by."""
import struct


def leading_fields(data: bytes, numbers: int = 0) -> tuple:
    """The run id of a serialized run message and its next `numbers` uint32 fields. `run`
    is the first field: after the 4-byte encapsulation header, a uint32 length with the
    NUL, then the bytes; the uint32s are aligned to 4 from the end of the header.
    ValueError if the bytes cannot be such a message."""
    try:
        order = "<" if data[1] & 1 else ">"          # the odd encapsulation kinds are little-endian
        (length,) = struct.unpack_from(order + "I", data, 4)
        after = 4 + -(-(4 + length) // 4) * 4
        return (data[8:8 + length - 1].decode(), *struct.unpack_from(order + "I" * numbers, data, after))
    except (IndexError, struct.error, UnicodeDecodeError) as error:
        raise ValueError(f"not a serialized message that starts with a run id ({error})") from None
