"""Turning what a caller has (an image file, encoded bytes, an RGB array) into a Frame message."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Union

from concepttree.v1 import common_pb2

#: An image for ``Client.predict``: a file path, PNG / JPEG bytes, or an RGB array of shape
#: (height, width, 3) and dtype uint8 (numpy or anything with ``shape``, ``dtype`` and
#: ``tobytes``).
ImageInput = Union[str, "os.PathLike[str]", bytes, bytearray, memoryview, Any]

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_MAGIC = b"\xff\xd8"


def _encoding_of(data: bytes) -> int:
    # Bytes that are neither go as PNG: the concept service decodes them and says what is wrong.
    return common_pb2.IMAGE_ENCODING_JPEG if data.startswith(_JPEG_MAGIC) else common_pb2.IMAGE_ENCODING_PNG


def _is_array(image: Any) -> bool:
    return hasattr(image, "shape") and hasattr(image, "dtype") and hasattr(image, "tobytes")


def frame_from_image(image: ImageInput, robot_id: str = "") -> common_pb2.Frame:
    """A Frame carrying ``image``: encoded bytes as PNG / JPEG (told apart by their first
    bytes), an array as RAW_RGB8 with its width and height.

    Any size is accepted; the concept service center-crops and resizes to 256 x 256 as it does
    for camera frames. Raises FileNotFoundError for a missing file, ValueError for an array
    that is not (height, width, 3) uint8, TypeError for anything else.
    """
    if isinstance(image, (str, os.PathLike)):
        path = Path(image)
        if not path.is_file():
            raise FileNotFoundError(f"image file '{path}' does not exist")
        data = path.read_bytes()
        return common_pb2.Frame(image=data, encoding=_encoding_of(data), robot_id=robot_id)
    if isinstance(image, (bytes, bytearray, memoryview)):
        data = bytes(image)
        return common_pb2.Frame(image=data, encoding=_encoding_of(data), robot_id=robot_id)
    if _is_array(image):
        shape = tuple(image.shape)
        if len(shape) != 3 or shape[2] != 3 or str(image.dtype) != "uint8":
            raise ValueError(f"an image array must be RGB of shape (height, width, 3) and dtype uint8, "
                             f"got shape {shape} and dtype {image.dtype}")
        height, width = int(shape[0]), int(shape[1])
        # tobytes() is C-ordered (row-major) whatever the array's own layout.
        return common_pb2.Frame(image=image.tobytes(), encoding=common_pb2.IMAGE_ENCODING_RAW_RGB8, width=width,
                                height=height, robot_id=robot_id)
    raise TypeError(f"image must be a file path, PNG/JPEG bytes or an RGB uint8 array, not {type(image).__name__}")
