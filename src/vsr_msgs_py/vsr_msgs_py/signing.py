"""Signed traffic: only the nodes that hold the deployment key take part in a run.

The Fast DDS of the PyPI wheels has no DDS Security plugins, so SROS2 cannot be used.
Instead every message a node acts on ends in a `signature` field: an HMAC-SHA256 with
the deployment key (a file, like SLURM's munge key) over the message's type name and
the values of its other fields. An unkeyed publisher, a tampered message and a message
of a run with another key are dropped. The values are encoded here, not taken from the
CDR bytes, whose padding bytes Fast DDS leaves uninitialised (the same message gives
other bytes each time it is serialized).
"""
import array
import hashlib
import hmac
import os
import secrets
import struct
from pathlib import Path

import numpy as np

ENV = "VSR_KEY"              # the key file, when a node is not given --key
OWN_KEY = "key"              # a run's or campaign's own key file, in its folder, when none is given
SIZE = 32                    # bytes of key and of signature


def _encode(value, out: list) -> None:
    """The values of a message in a fixed order, each sequence and string after its length."""
    if hasattr(value, "get_fields_and_field_types"):
        for name in value.get_fields_and_field_types():
            if name != "signature":
                _encode(getattr(value, name), out)
    elif isinstance(value, (np.ndarray, array.array)):
        values = np.asarray(value)
        out += [struct.pack("<Q", values.size), values.dtype.str.encode(),
                np.ascontiguousarray(values, values.dtype.newbyteorder("<")).tobytes()]
    elif isinstance(value, (list, tuple)):
        out.append(struct.pack("<Q", len(value)))
        for item in value:
            _encode(item, out)
    elif isinstance(value, (str, bytes)):
        data = value.encode() if isinstance(value, str) else value
        out += [struct.pack("<Q", len(data)), data]
    elif isinstance(value, bool):
        out.append(b"\1" if value else b"\0")
    elif isinstance(value, int):
        out.append(value.to_bytes(9, "little", signed=True))
    elif isinstance(value, float):
        out.append(struct.pack("<d", value))
    else:
        raise TypeError(f"cannot sign a field of type {type(value).__name__}")


class Key:
    """A deployment key, read from a file of 64 hex digits."""

    def __init__(self, secret: bytes):
        if len(secret) != SIZE:
            raise ValueError(f"a deployment key has {SIZE} bytes, not {len(secret)}")
        self._secret = secret

    @classmethod
    def load(cls, path) -> "Key":
        """The key of a file; ValueError naming the file if it cannot be one."""
        try:
            text = Path(path).read_text().strip()
            return cls(bytes.fromhex(text))
        except (OSError, ValueError) as error:
            raise ValueError(f"cannot read a deployment key from {path}: {error}") from None

    def _mac(self, msg, request) -> bytes:
        out = [type(msg).__name__.encode(), b"\0", bytes(request.signature) if request is not None else b""]
        _encode(msg, out)
        return hmac.new(self._secret, b"".join(out), hashlib.sha256).digest()

    def sign(self, msg, request=None):
        """The message, signed (in place); an answer is signed with its signed `request`,
        so that it answers that request only (a recorded answer cannot be replayed)."""
        msg.signature = self._mac(msg, request)
        return msg

    def verify(self, msg, request=None) -> bool:
        """True if the message (the answer to `request`, if given) is signed with this key."""
        return hmac.compare_digest(self._mac(msg, request), bytes(msg.signature))


def new_key(path) -> Path:
    """A new random key in a new file that only its owner may read."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as file:
        file.write(secrets.token_hex(SIZE) + "\n")
    return path


def deployment_key(given: Path | None, folder: Path) -> tuple[Path, bool]:
    """The key file of a run or campaign that starts its nodes: the one given (--key),
    else the one $VSR_KEY names, else its own in its folder; and whether it is its own
    and does not exist yet (its starter makes it)."""
    path = Path(given or os.environ.get(ENV) or Path(folder) / OWN_KEY)
    return path, not given and not os.environ.get(ENV) and not path.exists()


def key_of(path=None) -> Key:
    """The key of `path`, else of the file $VSR_KEY names; ValueError saying how to get one."""
    path = path or os.environ.get(ENV)
    if not path:
        raise ValueError(f"no deployment key: give --key FILE or set {ENV}=FILE "
                         f"(make one with `vsr-key new FILE`, and copy it to every host of the run)")
    return Key.load(path)
