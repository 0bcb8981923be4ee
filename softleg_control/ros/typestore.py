"""rclpy's serializer behind rosbags' typestore interface: the nodes' reference for the codec.

:class:`softleg_control.bags.codec.MessageEncoder` and ``JointStateDecoder`` check their
``struct`` layouts against, and fall back to, a typestore: ``types[name](**fields)``,
``serialize_cdr(msg, name)``, ``deserialize_cdr(data, name)``. Here that is the middleware's
own serializer (``rclpy.serialization``) on rclpy's message classes, so that the nodes need
neither rosbags nor mcap.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

__all__ = ['RclpyTypestore']


def _message_class(name: str) -> type:
    """The rclpy class of ``package/msg/Type``."""
    package, kind, type_name = name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), type_name)


def _plain(value: Any) -> Any:
    """A field value as rclpy's setters take it: arrays as lists of floats."""
    return value.tolist() if isinstance(value, np.ndarray) else value


class _Types:
    """``types[name]``: a constructor of rclpy's class taking fields by position or keyword."""

    def __getitem__(self, name: str) -> Callable[..., Any]:
        cls = _message_class(name)
        field_names = tuple(cls.get_fields_and_field_types())

        def build(*args: Any, **kwargs: Any) -> Any:
            kwargs.update(zip(field_names[:len(args)], args, strict=True))
            return cls(**{key: _plain(value) for key, value in kwargs.items()})
        return build


class RclpyTypestore:
    """The subset of rosbags' ``Typestore`` the codec uses, on rclpy's serializer."""

    def __init__(self) -> None:
        self.types = _Types()

    def serialize_cdr(self, msg: Any, name: str) -> bytes:
        """CDR bytes of ``msg`` (an rclpy message of type ``name``)."""
        return serialize_message(msg)

    def deserialize_cdr(self, data: bytes, name: str) -> Any:
        """The rclpy message of type ``name`` that ``data`` encodes."""
        return deserialize_message(bytes(data), _message_class(name))
