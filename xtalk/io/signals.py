"""The signal names a measurement of one case may use: its model's outputs (with units) and inputs.

A measurement names each channel ``(output, input)`` after the linear model's signals, so a
measurement and a case line up by name. The paper's two-axis table has the names of
:data:`OUTPUTS` and :data:`INPUTS` (:data:`PAPER`); any other case has its own, taken from its
linear model by :meth:`Signals.of`. Readers and writers of measurements take a :class:`Signals`
(default :data:`PAPER`, for backward compatibility) and refuse channel names it does not hold,
naming the valid ones.

UFF node and direction numbers (records 6 of data-set 58) are written for other software and
ignored on reading: for the paper's table they are xtalk's historical numbering (response node
1 + index in :data:`OUTPUTS`, reference node 101 + index in :data:`INPUTS`, direction +1 for the
horizontal ``_h`` signals and +3 for the others); for any other case the response node is 1 +
the output's index in the model's outputs, the reference node 101 + the input's index in its
inputs, and the direction the UFF code (+-1, +-2, +-3 for x, y, z) of the machine part the
signal belongs to (a sensor's direction, a film's normal, a driver's line of action), 0 (scalar)
where there is none.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..machine.model import INPUTS as _MODEL_INPUTS

__all__ = ["INPUTS", "OUTPUTS", "OUTPUT_UNITS", "PAPER", "Signals", "frf_unit"]

#: Output names of the paper table's linear model (kept in sync with ``linearize(...).outputs`` by a test).
OUTPUTS: tuple[str, ...] = (
    "a_h_center",
    "a_v_edge",
    "i_h",
    "i_v",
    "f_h",
    "f_v",
    "d_side_upper",
    "d_side_lower",
    "d_base_left",
    "d_base_right",
)

#: Input names of the paper table's linear model [V].
INPUTS: tuple[str, ...] = tuple(_MODEL_INPUTS)

#: Output unit of the paper table's outputs by the first letter of the name (the channel kind).
OUTPUT_UNITS: dict[str, str] = {"a": "m/s^2", "i": "A", "f": "N", "d": "m"}

#: Paper outputs along x (UFF direction +1); the others are along z (+3) or electrical.
_HORIZONTAL = frozenset({"a_h_center", "i_h", "f_h", "d_side_upper", "d_side_lower"})


def frf_unit(unit: str) -> str:
    """The FRF unit of an output of unit ``unit`` per input volt, e.g. ``(m/s^2)/V`` for ``m/s^2``.

    Parameters
    ----------
    unit : str
        SI unit of the output signal.

    """
    return f"({unit})/V" if "/" in unit else f"{unit}/V"


def _direction(vector: Any) -> int:
    """UFF direction code of a 2-D (x, z) or 3-D (x, y, z) unit vector: +-1, +-2, +-3, or 0."""
    v = np.asarray(vector, dtype=float).ravel()
    if v.size == 2:  # planar machines work in the x-z plane
        v = np.array([v[0], 0.0, v[1]])
    if v.size != 3 or not np.any(v):
        return 0
    k = int(np.argmax(np.abs(v)))
    return int(np.sign(v[k])) * (k + 1)


@dataclass(frozen=True)
class Signals:
    """The signals a measurement of one model may name.

    Attributes
    ----------
    outputs : tuple of str
        Output names, in the model's order.
    units : tuple of str
        SI unit of each output (``m/s^2``, ``A``, ``N``, ``m``, ...).
    inputs : tuple of str
        Input names [V].
    sensors : tuple of str
        The sensor outputs (the default channels of a synthetic measurement).
    name : str
        What the names belong to, for error messages (``case three_axis``).
    directions : dict
        Signal name -> UFF direction code (+-1, +-2, +-3 for x, y, z; 0 scalar); empty for the
        paper's table, whose numbering is fixed (module docstring).

    """

    outputs: tuple[str, ...]
    units: tuple[str, ...]
    inputs: tuple[str, ...]
    sensors: tuple[str, ...] = ()
    name: str = "the paper's two-axis table"
    directions: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def of(cls, lin: Any, name: str = "the model", machine: Any = None) -> Signals:
        """The signals of a linear model (``xtalk.machine.linear.Linear``).

        Parameters
        ----------
        lin : Linear
            The linear model (``outputs``, ``output_units``, ``inputs``, ``sensors``).
        name : str
            What to call it in error messages, e.g. ``case three_axis``.
        machine : Machine, optional
            The machine description (``Plant.machine``): the UFF direction of each signal.

        Returns
        -------
        Signals
            Its outputs with their units, its inputs and sensors.

        """
        sensors = tuple(getattr(lin, "sensors", ()) or ())
        directions: dict[str, int] = {}
        if machine is not None:
            for s in machine.sensors:
                directions[s.output] = _direction(s.direction)
            for f in machine.films:
                directions[f"d_{f.name}"] = _direction(f.normal)
            for d in machine.drivers:
                code = _direction(d.direction)
                directions[d.input] = code
                directions[f"i_{d.input[2:]}"] = directions[f"f_{d.input[2:]}"] = code
        return cls(tuple(lin.outputs), tuple(lin.output_units), tuple(lin.inputs), sensors, name, directions)

    @property
    def is_paper(self) -> bool:
        """True for the paper table's names (its fixed UFF numbering and default channels apply)."""
        return set(self.outputs) <= set(OUTPUTS) and self.inputs == INPUTS

    def unit(self, output: str) -> str:
        """SI unit of an output signal, e.g. ``m/s^2``.

        Parameters
        ----------
        output : str
            Output name.

        """
        return self.units[self.outputs.index(output)]

    def frf_unit(self, output: str) -> str:
        """FRF unit of an output per input volt, e.g. ``(m/s^2)/V``.

        Parameters
        ----------
        output : str
            Output name.

        """
        return frf_unit(self.unit(output))

    def default_channels(self) -> tuple[tuple[str, str], ...]:
        """Channels of a measurement when none are named.

        The paper's table: both sensors under the horizontal drive (what the paper measured);
        any other model: every sensor under every input.
        """
        if self.is_paper:
            return (("a_h_center", "e_h"), ("a_v_edge", "e_h"))
        sensors = self.sensors or tuple(o for o, u in zip(self.outputs, self.units, strict=True) if u == "m/s^2")
        return tuple((o, i) for i in self.inputs for o in sensors)

    def uff_numbers(self, output: str, input: str) -> tuple[int, int, int, int]:
        """Response node, response direction, reference node and reference direction of a channel.

        Parameters
        ----------
        output, input : str
            The channel's signals.

        Returns
        -------
        tuple of int
            ``(rsp_node, rsp_dir, ref_node, ref_dir)`` (numbering in the module docstring).

        """
        if self.is_paper:
            return (
                1 + OUTPUTS.index(output),
                1 if output in _HORIZONTAL else 3,
                101 + INPUTS.index(input),
                1 if input == "e_h" else 3,
            )
        return (
            1 + self.outputs.index(output),
            self.directions.get(output, 0),
            101 + self.inputs.index(input),
            self.directions.get(input, 0),
        )


#: The paper table's signals (the default of every reader and writer).
PAPER = Signals(OUTPUTS, tuple(OUTPUT_UNITS[o[0]] for o in OUTPUTS), INPUTS, OUTPUTS[:2])
