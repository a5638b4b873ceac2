"""Controller objects and their JSON files.

State feedback on the virtual controls, with internal states w that the controller
propagates from its own commands (the actuator lag and the delayed commands) and, for
integral action, from the measured state (the integrals of the position deviations):
    v[k] = -K_x (x[k] - x_trim) - K_w w[k],   w[k+1] = F w[k] + G v[k] + H (x[k] - x_trim),
    u = u_trim + mixer v
In FMU input names, u = u_trim - K (x - x_trim) - mixer K_w w with K = mixer K_x.

Dynamic output feedback (``OutputFeedback``), from the measured outputs y (a subset of the
body states) to the virtual controls:
    w[k+1] = Ac w[k] + Bc (y[k] - y_trim),   v[k] = Cc w[k] + Dc (y[k] - y_trim),   u = u_trim + mixer v

Both have ``command(deviation, w) -> (v, w_next)`` and ``linear_form() -> (A, B, C, D)``, the
controller as one discrete linear system from the deviation of its ``states`` to v.
``load_controller`` reads either file, by its field "type".

The file is self-contained (docs/controller_file.md, schema docs/controller.schema.json): the
reference the deviations are taken from (``trim_states``, the file's "reference": the body
state at the sampling instant on the design's orbit, all twelve body states), the wingbeat
phase of the samples ("sampling_phase"), the delay, the internal states and the limits of the
virtual controls and of the FMU inputs are all in it, and a loop that follows the documented
law with them flies the controller as ``design.verify`` does.  Loading validates against the
schema (the message names the field), refuses NaN and infinities, and checks the redundant
fields (K = mixer K_virtual; Cc_inputs, Dc_inputs = mixer Cc, mixer Dc).
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pyfmu.simulate import BODY_STATES

from .mixer import limits_of

# relative tolerance of the redundant fields against the ones they are made from
CONSISTENCY_RTOL = 1e-9


class ControllerError(ValueError):
    """A malformed controller description; the message names the file and the field."""


class _ControllerFile:
    """Saving and loading of a controller class with to_dict / from_dict."""

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(dumps(self.to_dict()))
        return path

    def _common_post_init(self):
        self.sampling_phase = float(self.sampling_phase)
        if not 0.0 <= self.sampling_phase < 1.0:
            raise ControllerError(f"sampling_phase {self.sampling_phase} must be in [0, 1) (a fraction of the wingbeat)")
        if self.input_limits is None:
            self.input_limits = {n: limits_of(n) for n in self.inputs}
        self.input_limits = {n: (float(lo), float(hi)) for n, (lo, hi) in self.input_limits.items()}

    def _common_dict(self) -> dict:
        """The fields both kinds share, in the file's form."""
        return {"design": self.design, "species": self.species, "states": list(self.states),
                "inputs": list(self.inputs), "virtual_inputs": list(self.virtual), "mixer": self.mixer.tolist(),
                "sample_time": self.sample_time, "delay": self.delay, "sampling_phase": self.sampling_phase,
                "reference": {s: float(self.trim_states.get(s, 0.0)) for s in BODY_STATES},
                "trim": {"inputs": dict(self.trim_inputs)},
                "input_limits": {n: [_json_limit(lo), _json_limit(hi)] for n, (lo, hi) in self.input_limits.items()}}

    @classmethod
    def load(cls, path: str | Path):
        return cls.from_dict(_read_json(path), origin=str(path))


@dataclass
class StateFeedback(_ControllerFile):
    design: str
    states: tuple[str, ...]
    virtual: tuple[str, ...]
    inputs: tuple[str, ...]
    mixer: np.ndarray               # len(inputs) x len(virtual)
    K: np.ndarray                   # len(virtual) x (len(states) + len(w))
    F_internal: np.ndarray          # len(w) x len(w)
    G_internal: np.ndarray          # len(w) x len(virtual)
    sample_time: float | None       # [s]; None = continuous
    delay: float                    # [s]
    trim_inputs: dict[str, float]
    trim_states: dict[str, float]
    certificate: dict = field(default_factory=dict)
    H_internal: np.ndarray | None = None    # len(w) x len(states); None: zeros (w from v alone)
    # |v_i| <= virtual_limits[i] at run time (the control ranges an LMI design was made to keep);
    # None: no limit of the controller's own (the FMU inputs are clipped to the kinematic limits)
    virtual_limits: np.ndarray | None = None
    species: str = ""
    sampling_phase: float = 0.0             # wingbeat phase of the samples, fraction of the wingbeat
    # {FMU input: (low, high)} every command is clipped to; None: the FMU's kinematic limits
    input_limits: dict | None = None
    # len(w) x len(inputs): w[k+1] += anti_windup (u_applied - u_commanded), the commands as
    # clipped to input_limits minus as asked for (``design.antiwindup``); None: none
    anti_windup: np.ndarray | None = None

    def __post_init__(self):
        self._common_post_init()
        if self.H_internal is None:
            self.H_internal = np.zeros((self.F_internal.shape[0], len(self.states)))
        if self.anti_windup is not None:
            self.anti_windup = np.asarray(self.anti_windup, float)
            if self.anti_windup.shape != (self.n_internal, len(self.inputs)):
                raise ControllerError(f"anti_windup has shape {self.anti_windup.shape}, expected "
                                      f"{(self.n_internal, len(self.inputs))}")
        if self.virtual_limits is not None:
            self.virtual_limits = np.asarray(self.virtual_limits, float)
            if self.virtual_limits.shape != (len(self.virtual),) or not np.all(self.virtual_limits > 0):
                raise ControllerError(f"virtual_limits must be {len(self.virtual)} positive numbers, "
                                      f"got {self.virtual_limits.tolist()}")

    @property
    def n_internal(self) -> int:
        return self.F_internal.shape[0]

    def command(self, x_dev: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v[k], w[k+1]) from the state deviation x[k] - x_trim (SI) and the internal state w[k]."""
        z = np.concatenate([x_dev, w])
        v = -self.K @ z
        if self.virtual_limits is not None:
            v = np.clip(v, -self.virtual_limits, self.virtual_limits)
        if not self.n_internal:
            return v, w
        return v, self.F_internal @ w + self.G_internal @ v + self.H_internal @ x_dev

    def conditioned(self, w_next: np.ndarray, u_commanded, u_applied) -> np.ndarray:
        """w[k+1] after the commands were clipped: w_next + anti_windup (u_applied - u_commanded);
        without anti_windup unchanged (the internal states follow v as the controller computed
        it)."""
        if self.anti_windup is None:
            return w_next
        return w_next + self.anti_windup @ (np.asarray(u_applied) - np.asarray(u_commanded))

    def linear_form(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D): w[k+1] = A w + B x_dev, v = C w + D x_dev (the law with v substituted)."""
        n = len(self.states)
        Kx, Kw = self.K[:, :n], self.K[:, n:]
        return (self.F_internal - self.G_internal @ Kw, self.H_internal - self.G_internal @ Kx, -Kw, -Kx)

    def to_dict(self) -> dict:
        n = len(self.states)
        return {"type": "state_feedback", **self._common_dict(),
                "K_virtual": self.K[:, :n].tolist(), "K_internal": self.K[:, n:].tolist(),
                "F_internal": self.F_internal.tolist(), "G_internal": self.G_internal.tolist(),
                "H_internal": self.H_internal.tolist(),
                "K": (self.mixer @ self.K[:, :n]).tolist(),
                "virtual_limits": None if self.virtual_limits is None else self.virtual_limits.tolist(),
                **({} if self.anti_windup is None else {"anti_windup": self.anti_windup.tolist()}),
                "certificate": self.certificate}

    @classmethod
    def from_dict(cls, d: dict, origin: str = "controller") -> "StateFeedback":
        common = _common_fields(d, "state_feedback", origin)
        states, virtual = common["states"], common["virtual"]
        n, m = len(states), len(virtual)
        nw = len(_field(d, "F_internal", list, origin))
        Kv = _matrix(d, "K_virtual", (m, n), origin)
        Kw = _matrix(d, "K_internal", (m, nw), origin)
        Fw = _matrix(d, "F_internal", (nw, nw), origin)
        Gw = _matrix(d, "G_internal", (nw, m), origin)
        Hw = _matrix(d, "H_internal", (nw, n), origin)
        K_inputs = _matrix(d, "K", (len(common["inputs"]), n), origin)
        _consistent("K", K_inputs, "mixer K_virtual", common["mixer"] @ Kv, origin)
        limits = d.get("virtual_limits")
        if limits is not None:
            limits = np.array(limits, float)
            if limits.shape != (m,):
                raise ControllerError(f"{origin}: field 'virtual_limits' must be {m} positive numbers [rad], "
                                      "one per virtual input, or null")
        aw = _matrix(d, "anti_windup", (nw, len(common["inputs"])), origin) if "anti_windup" in d else None
        return cls(K=np.hstack([Kv, Kw]), F_internal=Fw, G_internal=Gw, H_internal=Hw, virtual_limits=limits,
                   anti_windup=aw, **common)


def _json_limit(x: float):
    """A limit for JSON, which has no infinity: None stands for no limit on that side."""
    return None if math.isinf(x) else float(x)


def dumps(d: dict) -> str:
    """The file's text (NaN and infinities refused: JSON has none)."""
    try:
        return json.dumps(d, indent=2, allow_nan=False)
    except ValueError as exc:
        raise ControllerError(f"controller: cannot be written as JSON: {exc} (a NaN or infinity in it)") from None


class _NonFinite(str):
    """A NaN or Infinity token of the file, kept as text so that the schema names its field."""


def _read_json(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ControllerError(f"{path}: controller file not found")
    try:
        d = json.loads(path.read_text(), parse_constant=_NonFinite)
    except json.JSONDecodeError as exc:
        raise ControllerError(f"{path}: not JSON: {exc}") from None
    if not isinstance(d, dict):
        raise ControllerError(f"{path}: expected a JSON object")
    return d


@functools.lru_cache(maxsize=1)
def schema() -> dict:
    """The JSON Schema of the controller file (docs/controller.schema.json)."""
    from pyfmu.paths import project_root
    return json.loads((project_root() / "docs" / "controller.schema.json").read_text())


def validate(d: dict, kind: str, origin: str) -> None:
    """Check d against the schema's definition of ``kind``; the error names the field."""
    import jsonschema
    sch = schema()
    validator = jsonschema.Draft202012Validator({**sch["$defs"][kind], "$defs": sch["$defs"]})
    errors = sorted(validator.iter_errors(d), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if not errors:
        return
    e = jsonschema.exceptions.best_match(errors) if len(errors) > 1 else errors[0]
    path = list(e.absolute_path)
    if isinstance(e.instance, _NonFinite):
        what = f"must be a finite number, got {e.instance}"
    elif e.validator == "additionalProperties":
        extra = sorted(set(e.instance) - set(e.schema.get("properties", {})))
        path += extra[:1]
        what = "is not a field of this file (docs/controller_file.md)"
    elif e.validator == "required":
        path += [k for k in e.validator_value if k not in e.instance][:1]
        what = "missing"
    else:
        what = e.message
    where = ".".join(str(p) for p in path if not isinstance(p, int)) or kind
    entry = [p for p in path if isinstance(p, int)]
    raise ControllerError(f"{origin}: field '{where}' " + (f"(entry {entry}) " if entry else "") + what)


def _marked(x):
    """x with every non-finite float replaced by its _NonFinite text (the schema then names it)."""
    if isinstance(x, dict):
        return {k: _marked(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_marked(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return _NonFinite(repr(x))
    return x


def _common_fields(d: dict, kind: str, origin: str) -> dict:
    """Validate d (schema, names, shapes, finiteness) and return the constructor's shared arguments."""
    if d.get("type") != kind:
        raise ControllerError(f"{origin}: field 'type' must be {kind!r}, got {d.get('type')!r}")
    validate(_marked(d), kind, origin)
    states, inputs, virtual = _names(d, "states", origin), _names(d, "inputs", origin), _names(d, "virtual_inputs", origin)
    unknown = [s for s in states if s not in BODY_STATES]
    if unknown:
        raise ControllerError(f"{origin}: field 'states' names {', '.join(unknown)}, not body states "
                              f"({', '.join(BODY_STATES)})")
    mixer = _matrix(d, "mixer", (len(inputs), len(virtual)), origin)
    trim_inputs = d["trim"]["inputs"]
    missing = [i for i in (*inputs, "frequency") if i not in trim_inputs]
    if missing:
        raise ControllerError(f"{origin}: field 'trim.inputs' has no value for {', '.join(missing)}")
    if not trim_inputs["frequency"] > 0:
        raise ControllerError(f"{origin}: field 'trim.inputs.frequency' must be positive [Hz]")
    limits = {}
    for name, (lo, hi) in d["input_limits"].items():
        lo, hi = (-math.inf if lo is None else lo), (math.inf if hi is None else hi)
        if name not in inputs:
            raise ControllerError(f"{origin}: field 'input_limits.{name}' is not one of the inputs")
        if not lo <= trim_inputs[name] <= hi:
            raise ControllerError(f"{origin}: field 'input_limits.{name}' [{lo}, {hi}] does not hold the trim "
                                  f"value {trim_inputs[name]}")
        limits[name] = (lo, hi)
    absent = [n for n in inputs if n not in limits]
    if absent:
        raise ControllerError(f"{origin}: field 'input_limits' has no limits for {', '.join(absent)}")
    return {"design": d["design"], "species": d.get("species", ""), "states": states, "virtual": virtual,
            "inputs": inputs, "mixer": mixer, "sample_time": d["sample_time"], "delay": float(d["delay"]),
            "sampling_phase": float(d["sampling_phase"]), "trim_inputs": dict(trim_inputs),
            "trim_states": dict(d["reference"]), "input_limits": limits, "certificate": dict(d["certificate"])}


def _consistent(name: str, given: np.ndarray, made: str, expected: np.ndarray, origin: str) -> None:
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    if not np.allclose(given, expected, rtol=0.0, atol=CONSISTENCY_RTOL * scale):
        i = np.unravel_index(np.argmax(np.abs(given - expected)), given.shape)
        raise ControllerError(f"{origin}: field '{name}' disagrees with {made} (entry {list(map(int, i))}: "
                              f"{given[i]:.6g} against {expected[i]:.6g})")


def _field(d: dict, key: str, kind, origin: str):
    """d[key], which must be present and of the given type; the error names the field."""
    if key not in d:
        raise ControllerError(f"{origin}: field '{key}' missing")
    if not isinstance(d[key], kind) or isinstance(d[key], bool):
        what = kind.__name__ if isinstance(kind, type) else "a number"
        raise ControllerError(f"{origin}: field '{key}' must be {'a list' if kind is list else what}")
    return d[key]


def _matrix(d: dict, key: str, shape: tuple[int, int], origin: str) -> np.ndarray:
    """The numeric, finite matrix d[key] of the given shape ([] for a zero-size one)."""
    try:
        mat = np.array(_field(d, key, list, origin), float)
    except (ValueError, TypeError) as exc:
        raise ControllerError(f"{origin}: field '{key}' is not a numeric matrix: {exc}") from None
    if mat.size == 0 and 0 in shape:
        mat = mat.reshape(shape)
    if mat.shape != shape:
        raise ControllerError(f"{origin}: field '{key}' has shape {mat.shape}, expected {shape}")
    if not np.all(np.isfinite(mat)):
        raise ControllerError(f"{origin}: field '{key}' has non-finite entries")
    return mat


def _names(d: dict, key: str, origin: str) -> tuple[str, ...]:
    names = _field(d, key, list, origin)
    if not all(isinstance(x, str) for x in names):
        raise ControllerError(f"{origin}: field '{key}' must be a list of names")
    return tuple(names)


@dataclass
class OutputFeedback(_ControllerFile):
    """A discrete dynamic output-feedback controller on the virtual controls, run once per
    sample_time [s], its command reaching the wings after delay [s]:

        w[k+1] = Ac w[k] + Bc y_dev[k],   v[k] = Cc w[k] + Dc y_dev[k],   u = u_trim + mixer v,

    y_dev = measured outputs (``states``: a subset of the body states, SI) minus the trim, v the
    virtual controls [rad], u the FMU inputs.  w is in the controller's own (scaled) units."""
    design: str
    states: tuple[str, ...]          # measured outputs, the controller's inputs
    virtual: tuple[str, ...]
    inputs: tuple[str, ...]          # FMU inputs
    mixer: np.ndarray                # len(inputs) x len(virtual)
    Ac: np.ndarray                   # nc x nc
    Bc: np.ndarray                   # nc x len(states)       [1 / SI of each output]
    Cc: np.ndarray                   # len(virtual) x nc      [rad]
    Dc: np.ndarray                   # len(virtual) x len(states)  [rad / SI of each output]
    sample_time: float               # [s]
    delay: float                     # [s]
    trim_inputs: dict[str, float]
    trim_states: dict[str, float]    # the reference (file: "reference"), all body states
    certificate: dict = field(default_factory=dict)
    species: str = ""
    sampling_phase: float = 0.0
    input_limits: dict | None = None
    # nc x len(inputs): w[k+1] += anti_windup (u_applied - u_commanded), the commands as clipped
    # to input_limits minus as asked for; None: none
    anti_windup: np.ndarray | None = None

    def __post_init__(self):
        self._common_post_init()
        if self.anti_windup is not None:
            self.anti_windup = np.asarray(self.anti_windup, float)
            if self.anti_windup.shape != (self.n_internal, len(self.inputs)):
                raise ControllerError(f"anti_windup has shape {self.anti_windup.shape}, expected "
                                      f"{(self.n_internal, len(self.inputs))}")

    def conditioned(self, w_next: np.ndarray, u_commanded: np.ndarray, u_applied: np.ndarray) -> np.ndarray:
        """w[k+1] after the commands were clipped: w_next + anti_windup (u_applied - u_commanded)."""
        if self.anti_windup is None:
            return w_next
        return w_next + self.anti_windup @ (np.asarray(u_applied) - np.asarray(u_commanded))

    @property
    def n_internal(self) -> int:
        return self.Ac.shape[0]

    def command(self, y_dev: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v[k], w[k+1]) from the measured deviation y[k] - y_trim (SI) and the controller state w[k]."""
        return self.Cc @ w + self.Dc @ y_dev, self.Ac @ w + self.Bc @ y_dev

    def linear_form(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.Ac, self.Bc, self.Cc, self.Dc

    def to_dict(self) -> dict:
        return {"type": "output_feedback", **self._common_dict(),
                "Ac": self.Ac.tolist(), "Bc": self.Bc.tolist(), "Cc": self.Cc.tolist(), "Dc": self.Dc.tolist(),
                "Cc_inputs": (self.mixer @ self.Cc).tolist(), "Dc_inputs": (self.mixer @ self.Dc).tolist(),
                **({} if self.anti_windup is None else {"anti_windup": self.anti_windup.tolist()}),
                "certificate": self.certificate}

    @classmethod
    def from_dict(cls, d: dict, origin: str = "controller") -> "OutputFeedback":
        common = _common_fields(d, "output_feedback", origin)
        p, m, nu = len(common["states"]), len(common["virtual"]), len(common["inputs"])
        nc = len(_field(d, "Ac", list, origin))       # the controller's order: rows of Ac
        Ac = _matrix(d, "Ac", (nc, nc), origin)
        Bc = _matrix(d, "Bc", (nc, p), origin)
        Cc = _matrix(d, "Cc", (m, nc), origin)
        Dc = _matrix(d, "Dc", (m, p), origin)
        _consistent("Cc_inputs", _matrix(d, "Cc_inputs", (nu, nc), origin), "mixer Cc", common["mixer"] @ Cc, origin)
        _consistent("Dc_inputs", _matrix(d, "Dc_inputs", (nu, p), origin), "mixer Dc", common["mixer"] @ Dc, origin)
        aw = _matrix(d, "anti_windup", (nc, nu), origin) if "anti_windup" in d else None
        return cls(Ac=Ac, Bc=Bc, Cc=Cc, Dc=Dc, anti_windup=aw, **common)


CONTROLLER_TYPES = {"state_feedback": StateFeedback, "output_feedback": OutputFeedback}


def load_controller(path: str | Path) -> StateFeedback | OutputFeedback:
    """The controller in a JSON file, of the class its field "type" names."""
    d = _read_json(path)
    kind = CONTROLLER_TYPES.get(d.get("type"))
    if kind is None:
        raise ControllerError(f"{path}: field 'type' must be one of {', '.join(map(repr, CONTROLLER_TYPES))}, "
                              f"got {d.get('type')!r}")
    return kind.from_dict(d, origin=str(path))
