"""The linear plant that ``design`` works on: matrices with their names, and the trim.

``design`` knows nothing of wings: a plant is A, B, Bw with state, input and disturbance
names, the trim point (input and state values the deviations are taken from), and the time
constant of a first-order lag on the inputs (an actuator; the FMU's command filter).  It is
read from the JSON of ``hoverfmu linearize --json`` (or built from any matrices).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .discrete import delay_split


class PlantError(ValueError):
    """A malformed plant description; the message names the file and the field."""


@dataclass
class Plant:
    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    disturbances: tuple[str, ...]
    trim_inputs: dict[str, float]
    trim_states: dict[str, float] = field(default_factory=dict)
    input_time_constant: float = 0.0     # [s] first-order lag between a command and the plant input

    def __post_init__(self):
        if not (np.isfinite(self.input_time_constant) and self.input_time_constant >= 0):
            raise PlantError(f"field 'input_time_constant': {self.input_time_constant} s must be >= 0")
        n, m, p = len(self.states), len(self.inputs), len(self.disturbances)
        for name, M, shape in (("A", self.A, (n, n)), ("B", self.B, (n, m)), ("Bw", self.Bw, (n, p))):
            if np.shape(M) != shape:
                raise PlantError(f"field '{name}': shape {np.shape(M)}, expected {shape} from the names")
            if not np.all(np.isfinite(M)):
                raise PlantError(f"field '{name}': non-finite entries")

    @classmethod
    def from_dict(cls, d: dict, origin: str = "plant") -> "Plant":
        try:
            trim = d["trim"]
            return cls(A=np.array(d["A"], float), B=np.array(d["B"], float), Bw=np.array(d["Bw"], float),
                       states=tuple(d["states"]), inputs=tuple(d["inputs"]), disturbances=tuple(d["disturbances"]),
                       trim_inputs=dict(trim["inputs"]), trim_states=dict(trim.get("states", {})),
                       input_time_constant=float(d.get("input_time_constant", 0.0)))
        except KeyError as exc:
            raise PlantError(f"{origin}: field {exc} missing") from None
        except (TypeError, ValueError) as exc:
            if isinstance(exc, PlantError):
                raise PlantError(f"{origin}: {exc}") from None
            raise PlantError(f"{origin}: {exc}") from None

    @classmethod
    def from_json(cls, path: str | Path) -> "Plant":
        path = Path(path)
        try:
            return cls.from_dict(json.loads(path.read_text()), origin=str(path))
        except json.JSONDecodeError as exc:
            raise PlantError(f"{path}: not JSON: {exc}") from None

    def index(self, names) -> list[int]:
        return [self.states.index(n) for n in names]

    def reduced(self, names) -> "Plant":
        """The plant restricted to the named states (e.g. without positions and heading)."""
        i = self.index(names)
        return Plant(A=self.A[np.ix_(i, i)], B=self.B[i, :], Bw=self.Bw[i, :], states=tuple(names),
                     inputs=self.inputs, disturbances=self.disturbances, trim_inputs=self.trim_inputs,
                     trim_states={k: v for k, v in self.trim_states.items() if k in names},
                     input_time_constant=self.input_time_constant)


@dataclass
class DiscretePlant:
    """A plant given directly as its map over one sample period (SI, deviations from the trim),
    for example the flapping FMU's one-wingbeat map (``pyfmu.sampled``):

        x+ = Phi x + Phi_lag f + Gamma_first a + Gamma_second b + Gamma_w d
        f+ = Lag f + Lag_first a + Lag_second b

    x the body states, f the states of the input lag (one per input), a the input in effect for
    the first ``split`` seconds of the period and b for the rest, d the disturbances held over
    the period.  With a controller's delay tau = l T - m (``design.discrete``), a = u[k-l] and
    b = u[k-l+1], split = T - m (l = 0: split = 0 and b = u[k]).  The designs take it where
    they take a ``Plant`` (``design.scaled.scaled_model``), at its own sample time and delay."""
    Phi: np.ndarray
    Phi_lag: np.ndarray
    Gamma_first: np.ndarray
    Gamma_second: np.ndarray
    Gamma_w: np.ndarray
    Lag: np.ndarray
    Lag_first: np.ndarray
    Lag_second: np.ndarray
    sample_time: float
    delay: float
    split: float
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    disturbances: tuple[str, ...]
    trim_inputs: dict[str, float]
    trim_states: dict[str, float] = field(default_factory=dict)
    input_time_constant: float = 0.0     # [s] informational: the lag that Lag describes
    source: str = ""

    whole_periods: int = field(init=False, default=0)    # l: a = u[k-l] (from delay and sample_time)

    MATRICES = ("Phi", "Phi_lag", "Gamma_first", "Gamma_second", "Gamma_w", "Lag", "Lag_first", "Lag_second")

    def __post_init__(self):
        n, m, p = len(self.states), len(self.inputs), len(self.disturbances)
        shapes = {"Phi": (n, n), "Phi_lag": (n, m), "Gamma_first": (n, m), "Gamma_second": (n, m),
                  "Gamma_w": (n, p), "Lag": (m, m), "Lag_first": (m, m), "Lag_second": (m, m)}
        for name, shape in shapes.items():
            M = np.asarray(getattr(self, name), float)
            setattr(self, name, M)
            if M.shape != shape:
                raise PlantError(f"field '{name}': shape {M.shape}, expected {shape} from the names")
            if not np.all(np.isfinite(M)):
                raise PlantError(f"field '{name}': non-finite entries")
        if not (np.isfinite(self.sample_time) and self.sample_time > 0):
            raise PlantError(f"field 'sample_time': {self.sample_time} s must be positive")
        if not (np.isfinite(self.delay) and self.delay >= 0):
            raise PlantError(f"field 'delay': {self.delay} s must be >= 0")
        l, m = delay_split(self.sample_time, self.delay)
        split = self.sample_time - m if l else 0.0
        if abs(self.split - split) > 1e-9 * self.sample_time:
            raise PlantError(f"field 'split': {self.split} s, but a delay of {self.delay} s at sample_time "
                             f"{self.sample_time} s holds the older command for {split} s of each period")
        self.whole_periods = l


    @classmethod
    def from_dict(cls, d: dict, origin: str = "discrete plant") -> "DiscretePlant":
        try:
            trim = d["trim"]
            return cls(**{k: np.array(d[k], float) for k in cls.MATRICES},
                       sample_time=float(d["sample_time"]), delay=float(d["delay"]), split=float(d["split"]),
                       states=tuple(d["states"]), inputs=tuple(d["inputs"]), disturbances=tuple(d["disturbances"]),
                       trim_inputs=dict(trim["inputs"]), trim_states=dict(trim.get("states", {})),
                       input_time_constant=float(d.get("input_time_constant", 0.0)), source=str(d.get("source", "")))
        except KeyError as exc:
            raise PlantError(f"{origin}: field {exc} missing") from None
        except (TypeError, ValueError) as exc:
            raise PlantError(f"{origin}: {exc}") from None
