"""The fake ``quanser.hardware.enumerations``: the names the Aero 2 adapter uses."""

from enum import IntEnum


class BufferOverflowMode(IntEnum):
    """What a reader task does when its buffer is full."""

    ERROR_ON_OVERFLOW = 0
    OVERWRITE_ON_OVERFLOW = 1
    DISCARD_ON_OVERFLOW = 2
    WAIT_ON_OVERFLOW = 3
    SYNCHRONIZED = 4
