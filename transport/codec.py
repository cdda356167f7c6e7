"""Wire framing of messages (a JSON header followed by raw binary blobs) and image helpers.

A frame is::

    b"DRN1" | u32 header_len (big-endian) | header: UTF-8 JSON object | blob 0 | blob 1 | ...

The header is the message's JSON (``schema`` first-class, aliases as on the wire) in which every ``bytes``
field is replaced by ``null`` and listed in the reserved top-level entry ``"$blobs"`` as ``[path, length]``
(``path`` the list of keys and indices leading to the field). Blobs follow in that order. Binary data is never
base64-encoded. The map stream's tile encoder and decoder live in ``transport.mapstream`` and are re-exported
here (``codec.MapStreamEncoder``, ``codec.MapStreamDecoder``).

``decode`` raises ``DecodeError`` (a ``ValueError``) with a ``reason`` of ``oversized``, ``not_frame``,
``bad_json``, ``unknown_schema`` or ``invalid``; the bus counts those per reason and key.
"""

from __future__ import annotations

import json
import struct
from typing import Any, Literal

import cv2
import numpy as np
from pydantic import ValidationError

from transport.mapstream import MapApplyResult, MapStreamDecoder, MapStreamEncoder, decode_tile, encode_tile
from transport.messages import REGISTRY, WireMessage

MAGIC = b"DRN1"
"""First four bytes of every drnav frame (format version 1)."""

DEFAULT_MAX_BYTES = 64 * 1024 * 1024
"""Largest frame ``decode`` accepts by default, bytes."""

_HDR = struct.Struct(">4sI")
_MAX_HEADER_BYTES = 32 * 1024 * 1024

DecodeReason = Literal["oversized", "not_frame", "bad_json", "unknown_schema", "invalid"]


class DecodeError(ValueError):
    """A payload that is not a valid drnav message. ``reason`` says which check failed."""

    def __init__(self, reason: DecodeReason, message: str) -> None:
        super().__init__(message)
        self.reason: DecodeReason = reason


# ------------------------------------------------------------------ framing


def _strip_blobs(obj: Any, path: list[str | int], blobs: list[tuple[list[str | int], bytes]]) -> Any:
    if isinstance(obj, bytes | bytearray | memoryview):
        blobs.append((list(path), bytes(obj)))
        return None
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            path.append(k)
            out[k] = _strip_blobs(v, path, blobs)
            path.pop()
        return out
    if isinstance(obj, list | tuple):
        out_list = []
        for i, v in enumerate(obj):
            path.append(i)
            out_list.append(_strip_blobs(v, path, blobs))
            path.pop()
        return out_list
    return obj


def encode(msg: WireMessage) -> bytes:
    """Serialise a message to one frame: JSON header, then its ``bytes`` fields as raw blobs."""
    if not isinstance(msg, WireMessage) or not type(msg).SCHEMA:
        raise TypeError(f"expected a drnav wire message, got {type(msg).__name__}")
    blobs: list[tuple[list[str | int], bytes]] = []
    header = _strip_blobs(msg.model_dump(mode="python", by_alias=True), [], blobs)
    if blobs:
        header["$blobs"] = [[p, len(b)] for p, b in blobs]
    head = json.dumps(header, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    return b"".join([_HDR.pack(MAGIC, len(head)), head, *(b for _, b in blobs)])


def _set_path(obj: Any, path: list[Any], value: bytes) -> None:
    if not isinstance(path, list) or not path:
        raise DecodeError("invalid", "blob path must be a non-empty list")
    node = obj
    for step in path[:-1]:
        node = _child(node, step)
    last = path[-1]
    if isinstance(node, dict) and isinstance(last, str) and node.get(last, 0) is None:
        node[last] = value
    elif isinstance(node, list) and type(last) is int and 0 <= last < len(node) and node[last] is None:
        node[last] = value
    else:
        raise DecodeError("invalid", f"blob path {path!r} does not point at a null field")


def _child(node: Any, step: Any) -> Any:
    if isinstance(node, dict) and isinstance(step, str) and step in node:
        return node[step]
    if isinstance(node, list) and type(step) is int and 0 <= step < len(node):
        return node[step]
    raise DecodeError("invalid", f"blob path step {step!r} not found")


def split_frame(payload: bytes, *, max_bytes: int = DEFAULT_MAX_BYTES) -> tuple[dict[str, Any], int]:
    """Check a frame's envelope and parse its JSON header; returns (header, offset of the first blob)."""
    if len(payload) > max_bytes:
        raise DecodeError("oversized", f"payload of {len(payload)} bytes exceeds the limit of {max_bytes}")
    if len(payload) < _HDR.size:
        raise DecodeError("not_frame", f"payload of {len(payload)} bytes is too short for a drnav frame")
    magic, head_len = _HDR.unpack_from(payload, 0)
    if magic != MAGIC:
        raise DecodeError("not_frame", f"payload does not start with {MAGIC!r} (got {bytes(magic)!r})")
    end = _HDR.size + head_len
    if head_len > _MAX_HEADER_BYTES or end > len(payload):
        raise DecodeError("not_frame", f"header length {head_len} exceeds the payload ({len(payload)} bytes)")
    try:
        header = json.loads(bytes(payload[_HDR.size : end]).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise DecodeError("bad_json", f"header is not valid JSON: {e}") from None
    if not isinstance(header, dict):
        raise DecodeError("bad_json", f"header is a JSON {type(header).__name__}, expected an object")
    return header, end


def decode(payload: bytes | bytearray | memoryview, *, max_bytes: int = DEFAULT_MAX_BYTES) -> WireMessage:
    """Parse and validate one frame into its message; ``DecodeError`` for anything that is not one."""
    data = bytes(payload)
    header, offset = split_frame(data, max_bytes=max_bytes)
    schema = header.get("schema")
    spec = REGISTRY.get(schema) if isinstance(schema, str) else None
    if spec is None:
        raise DecodeError("unknown_schema", f"unknown message schema {schema!r}")
    table = header.pop("$blobs", [])
    if not isinstance(table, list):
        raise DecodeError("invalid", "'$blobs' must be a list")
    for entry in table:
        if not (isinstance(entry, list) and len(entry) == 2 and type(entry[1]) is int and entry[1] >= 0):
            raise DecodeError("invalid", f"bad '$blobs' entry {entry!r}")
        size = entry[1]
        if offset + size > len(data):
            raise DecodeError("invalid", "blob table runs past the end of the payload")
        _set_path(header, entry[0], data[offset : offset + size])
        offset += size
    if offset != len(data):
        raise DecodeError("invalid", f"{len(data) - offset} trailing bytes after the last blob")
    try:
        return spec.cls.model_validate(header, strict=True)
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ()))
        raise DecodeError("invalid", f"{spec.cls.__name__}: {where}: {first.get('msg')}") from None


def to_display(msg: WireMessage) -> dict[str, Any]:
    """The message as a JSON-able dict with every ``bytes`` field shown as ``"<N bytes>"`` (for bus-echo)."""

    def walk(obj: Any) -> Any:
        if isinstance(obj, bytes | bytearray):
            return f"<{len(obj)} bytes>"
        if isinstance(obj, dict):
            return {k: walk(v) for k, v in obj.items()}
        if isinstance(obj, list | tuple):
            return [walk(v) for v in obj]
        return obj

    return walk(msg.model_dump(mode="python", by_alias=True))


# ------------------------------------------------------------------ images


def encode_jpeg(rgb: np.ndarray, quality: int = 85) -> bytes:
    """JPEG-encode an RGB uint8 (H, W, 3) image; quality 1–100."""
    if not (isinstance(rgb, np.ndarray) and rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3):
        shape = getattr(rgb, "shape", None)
        raise ValueError(f"image should be a uint8 array of shape (H, W, 3), got {shape}")
    if not 1 <= quality <= 100:
        raise ValueError(f"JPEG quality should be in 1..100, got {quality}")
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("OpenCV could not JPEG-encode the image")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """Decode JPEG bytes to an RGB uint8 (H, W, 3) image; ValueError if they are not a colour JPEG."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if img is None:
        raise ValueError(f"{len(data)} bytes are not a decodable JPEG image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


__all__ = [
    "DEFAULT_MAX_BYTES",
    "MAGIC",
    "DecodeError",
    "MapApplyResult",
    "MapStreamDecoder",
    "MapStreamEncoder",
    "decode",
    "decode_jpeg",
    "decode_tile",
    "encode",
    "encode_jpeg",
    "encode_tile",
    "split_frame",
    "to_display",
]
