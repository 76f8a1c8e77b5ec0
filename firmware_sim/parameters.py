"""The vehicle's MAVLink parameters: one table, fixed at boot, indexed as clients expect.

Every value is sent as MAV_PARAM_TYPE_REAL32, integers included: the bytewise (PX4) and
C-cast (ArduPilot) encodings of integer parameters differ between clients, and every
integer we carry (an enum index, a count) is exact in a float. Names follow PX4 where PX4
has the parameter (COM_OF_LOSS_T, COM_DL_LOSS_T, NAV_DLL_ACT, MIS_TAKEOFF_ALT); the
controllers' runtime parameters are `<PREFIX>_<NAME>`, one block per controller.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

NAME_MAX = 16  # PARAM_VALUE.param_id is char[16]


class ParameterError(ValueError):
    """A PARAM_SET the vehicle refuses; the message goes out as STATUSTEXT."""


def real32(x: float) -> float:
    """x rounded to IEEE single precision, as PARAM_SET's param_value carries it."""
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:  # beyond float32's range: no REAL32 carries it
        return x


@dataclass
class Parameter:
    name: str
    value: float
    minimum: float = -math.inf
    maximum: float = math.inf
    integer: bool = False
    # Called with the new value before it is stored; raises ParameterError to refuse.
    check: Callable[[float], None] | None = None


class ParameterTable:
    def __init__(self, params: list[Parameter]):
        for p in params:
            if len(p.name) > NAME_MAX:
                raise ValueError(f"parameter name {p.name!r} is longer than {NAME_MAX}")
        self._params = {p.name: p for p in params}
        if len(self._params) != len(params):
            raise ValueError("duplicate parameter names")
        self.names = list(self._params)

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, name: str) -> float:
        return self._params[name].value

    def values(self) -> dict[str, float]:
        return {n: p.value for n, p in self._params.items()}

    def lookup(self, name: str, index: int) -> Parameter | None:
        """By name, or by index when the name is empty (PARAM_REQUEST_READ semantics)."""
        if name:
            return self._params.get(name)
        return self._params[self.names[index]] if 0 <= index < len(self.names) else None

    def index(self, name: str) -> int:
        return self.names.index(name)

    def set(self, name: str, value: float) -> Parameter:
        """Validate and store; on ParameterError nothing changes."""
        p = self._params.get(name)
        if p is None:
            raise ParameterError(f"no parameter {name}")
        if not math.isfinite(value):
            raise ParameterError(f"{name}: {value} is not finite")
        if p.integer:
            if value != round(value):
                raise ParameterError(f"{name} takes whole numbers, got {value}")
            value = float(round(value))
        for bound in (p.minimum, p.maximum):  # a REAL32 carries a bound only as float32:
            if real32(value) == real32(bound):  # 0.01 arrives as 0.00999999978, below it
                value = bound
        if not p.minimum <= value <= p.maximum:
            raise ParameterError(f"{name}: {value:.9g} outside [{p.minimum:.9g}, "
                                 f"{p.maximum:.9g}]")
        if p.check is not None:
            p.check(value)
        p.value = value
        return p
