"""Wire framing of messages (a JSON header followed by raw binary blobs) and image helpers.

A frame is::

    b"DRN1" | u8 schema_len | schema (ASCII) | u32 header_len (big-endian) | header: UTF-8 JSON | blob 0 | ...

The schema string (``drnav.RobotState/1``) sits in the envelope too, so a receiver picks the message type before
parsing anything, and messages without binary fields are parsed and validated in one pass by pydantic's Rust
core. The header is the message's JSON with the wire field names (``schema``, not ``schema_``). For a message
with ``bytes`` fields, each of them is ``null`` in the header and listed in the reserved top-level entry
``"$blobs"`` as ``[path, length]`` (``path`` the list of keys and indices leading to the field); the blobs
follow in that order. Binary data is never base64-encoded. The map stream's tile encoder and decoder live in
``transport.mapstream`` and are re-exported here (``codec.MapStreamEncoder``, ``codec.MapStreamDecoder``).

``decode`` raises ``DecodeError`` (a ``ValueError``) with a ``reason`` of ``oversized``, ``not_frame``,
``bad_json``, ``unknown_schema`` or ``invalid``; the bus counts those per reason and key.
"""

from __future__ import annotations

import json
import struct
from functools import cache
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

_LEN = struct.Struct(">I")
_MAX_HEADER_BYTES = 32 * 1024 * 1024

DecodeReason = Literal["oversized", "not_frame", "bad_json", "unknown_schema", "invalid"]


class DecodeError(ValueError):
    """A payload that is not a valid drnav message. ``reason`` says which check failed."""

    def __init__(self, reason: DecodeReason, message: str) -> None:
        super().__init__(message)
        self.reason: DecodeReason = reason


# ------------------------------------------------------------------ framing


@cache
def _has_blobs(cls: type[WireMessage]) -> bool:
    """Whether a message type can carry ``bytes`` anywhere (those take the slower, blob-aware path)."""
    return '"binary"' in json.dumps(cls.model_json_schema())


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


def pack_frame(schema: str, header: bytes, blobs: list[bytes] | tuple[bytes, ...] = ()) -> bytes:
    """Assemble a frame from its parts (``encode`` does this; tests use it to build bad frames)."""
    tag = schema.encode("ascii")
    if len(tag) > 255:
        raise ValueError("schema string longer than 255 bytes")
    return b"".join([MAGIC, bytes([len(tag)]), tag, _LEN.pack(len(header)), header, *blobs])


def encode(msg: WireMessage) -> bytes:
    """Serialise a message to one frame: JSON header, then its ``bytes`` fields as raw blobs."""
    cls = type(msg)
    if not isinstance(msg, WireMessage) or not cls.SCHEMA:
        raise TypeError(f"expected a drnav wire message, got {cls.__name__}")
    if not _has_blobs(cls):
        return pack_frame(cls.SCHEMA, msg.model_dump_json(by_alias=True).encode("utf-8"))
    blobs: list[tuple[list[str | int], bytes]] = []
    header = _strip_blobs(msg.model_dump(mode="python", by_alias=True), [], blobs)
    if blobs:
        header["$blobs"] = [[p, len(b)] for p, b in blobs]
    head = json.dumps(header, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    return pack_frame(cls.SCHEMA, head, [b for _, b in blobs])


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


def split_frame(payload: bytes, *, max_bytes: int = DEFAULT_MAX_BYTES) -> tuple[str, bytes, int]:
    """Check a frame's envelope; returns (schema, header JSON bytes, offset of the first blob)."""
    n = len(payload)
    if n > max_bytes:
        raise DecodeError("oversized", f"payload of {n} bytes exceeds the limit of {max_bytes}")
    if n < 9 or payload[:4] != MAGIC:
        raise DecodeError("not_frame", f"payload of {n} bytes does not start with a {MAGIC!r} envelope")
    tag_end = 5 + payload[4]
    if tag_end + 4 > n:
        raise DecodeError("not_frame", f"schema tag runs past the payload ({n} bytes)")
    try:
        schema = payload[5:tag_end].decode("ascii")
    except UnicodeDecodeError:
        raise DecodeError("not_frame", "schema tag is not ASCII") from None
    (head_len,) = _LEN.unpack_from(payload, tag_end)
    end = tag_end + 4 + head_len
    if head_len > _MAX_HEADER_BYTES or end > n:
        raise DecodeError("not_frame", f"header length {head_len} exceeds the payload ({n} bytes)")
    return schema, payload[tag_end + 4 : end], end


def parse_header(payload: bytes, *, max_bytes: int = DEFAULT_MAX_BYTES) -> dict[str, Any]:
    """The frame's JSON header as a dict (for tools and tests; ``decode`` validates it)."""
    _, head, _ = split_frame(payload, max_bytes=max_bytes)
    try:
        header = json.loads(head.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise DecodeError("bad_json", f"header is not valid JSON: {e}") from None
    if not isinstance(header, dict):
        raise DecodeError("bad_json", f"header is a JSON {type(header).__name__}, expected an object")
    return header


def _invalid(cls: type[WireMessage], e: ValidationError) -> DecodeError:
    first = e.errors()[0]
    if first.get("type") == "json_invalid":
        return DecodeError("bad_json", f"header is not valid JSON: {first.get('msg')}")
    if not first.get("loc") and first.get("type") in ("model_type", "model_attributes_type", "dict_type"):
        return DecodeError("bad_json", "header is not a JSON object")
    where = ".".join(str(p) for p in first.get("loc", ()))
    return DecodeError("invalid", f"{cls.__name__}: {where}: {first.get('msg')}")


def decode(payload: bytes | bytearray | memoryview, *, max_bytes: int = DEFAULT_MAX_BYTES) -> WireMessage:
    """Parse and validate one frame into its message; ``DecodeError`` for anything that is not one."""
    data = bytes(payload)
    schema, head, offset = split_frame(data, max_bytes=max_bytes)
    spec = REGISTRY.get(schema)
    if spec is None:
        raise DecodeError("unknown_schema", f"unknown message schema {schema!r}")
    cls = spec.cls
    if not _has_blobs(cls):
        if offset != len(data):
            raise DecodeError("invalid", f"{len(data) - offset} trailing bytes after the header")
        try:
            return cls.model_validate_json(head, strict=True)
        except ValidationError as e:
            raise _invalid(cls, e) from None
    header = parse_header(data, max_bytes=max_bytes)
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
        return cls.model_validate(header, strict=True)
    except ValidationError as e:
        raise _invalid(cls, e) from None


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
    "pack_frame",
    "parse_header",
    "split_frame",
    "to_display",
]
