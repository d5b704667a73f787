"""Scenes: declarative, validated descriptions of one experiment.

A scene is a small TOML file (the catalogue lives in ``models/`` at the
repository's top level) that says *what* to compute: the model and its
parameters, the loading protocol (the strain window and its direction) and,
optionally, numerical settings of the continuation. It says nothing about
*how*: :meth:`Scene.build_model` hands the model layer its parameters and
:meth:`Scene.settings` hands the continuation layer its settings.

Example::

    name = "truss"
    [model]
    kind = "truss"
    kappa_theta = 0.144
    [protocol]
    eps_max = 0.1
    [numerics]
    ds_max = 0.005

Every rule of the format is checked when the scene is read; a violation raises
:class:`SceneError` whose message names the dotted key path, the offending
value and what is allowed, e.g.
``model.slits[0].s = 1.2 is out of range: allowed 0.01 <= s < 1 (...)``.
The format is documented in ``docs/scenes.md``.
"""

from __future__ import annotations

import copy
import datetime
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar, Iterable, Mapping, Union

from . import registry
from .geometry import SIDES, SLIDING_S_MAX, SLIT_S, SLIT_S_MIN, SLIT_S_MIN_WHY, SLIT_Z, WIDTH
from .settings import ContinuationSettings, SettingsError

__all__ = [
    "SceneError",
    "TrussSpec",
    "SlitSpec",
    "ImperfectionSpec",
    "BeamSpec",
    "Protocol",
    "ClaimSpec",
    "TransitionExpect",
    "Scene",
    "load_scene",
    "PRESETS",
    "preset_values",
]


class SceneError(ValueError):
    """A scene is malformed: a key is missing, unknown, of the wrong type or out of range.

    The message names the dotted key path (``model.slits[1].s``), the offending
    value and the allowed range or choices.
    """


# ---------------------------------------------------------------------------
# Formatting and elementary checks
# ---------------------------------------------------------------------------

def _fmt(value: Any) -> str:
    """Render a value as it would be written in TOML (strings in double quotes)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_fmt(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (datetime.date, datetime.time)):
        return value.isoformat()
    return repr(value)


def _num(x: float) -> str:
    """A bound in an "allowed" clause: ``0``, ``0.5``, ``-0.5``."""
    return f"{x:g}"


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _choices_text(choices: Iterable[str]) -> str:
    return " | ".join(json.dumps(c) for c in choices)


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _real(value: Any, path: str, name: str, *, lo: float | None = None,
          hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
          hi_text: str | None = None, why: str | None = None) -> float:
    """Check that ``value`` is a finite real number in the given interval; return it as float.

    ``name`` is the key's own name, used in the allowed clause (``0 < s < 1``);
    ``hi_text`` replaces the rendering of the upper bound (``eps_max (0.1)``); ``why``, the
    reason for the range, follows it in parentheses.
    """
    lo_op = "<" if lo_open else "<="
    hi_op = "<" if hi_open else "<="
    hi_str = hi_text if hi_text is not None else (None if hi is None else _num(hi))
    if lo is not None and hi is not None:
        allowed = f"{_num(lo)} {lo_op} {name} {hi_op} {hi_str}"
    elif lo is not None:
        allowed = f"{name} {'>' if lo_open else '>='} {_num(lo)}"
    elif hi is not None:
        allowed = f"{name} {hi_op} {hi_str}"
    else:
        allowed = "a finite number"
    if why:
        allowed = f"{allowed} ({why})"
    if not _is_real(value):
        raise SceneError(f"{path} = {_fmt(value)} is not a number: allowed {allowed}")
    x = float(value)
    if not math.isfinite(x):
        raise SceneError(f"{path} = {_fmt(value)} is not a finite number: allowed {allowed}")
    ok = True
    if lo is not None:
        ok = ok and (x > lo if lo_open else x >= lo)
    if hi is not None:
        ok = ok and (x < hi if hi_open else x <= hi)
    if not ok:
        raise SceneError(f"{path} = {_fmt(value)} is out of range: allowed {allowed}")
    return x


def _integer(value: Any, path: str, name: str, *, lo: int, hi: int | None = None,
             why: str | None = None) -> int:
    allowed = f"an integer {name} >= {lo}" if hi is None else f"an integer {lo} <= {name} <= {hi}"
    if why:
        allowed = f"{allowed} ({why})"
    if not isinstance(value, int) or isinstance(value, bool):
        raise SceneError(f"{path} = {_fmt(value)} is not an integer: allowed {allowed}")
    if value < lo or (hi is not None and value > hi):
        raise SceneError(f"{path} = {_fmt(value)} is out of range: allowed {allowed}")
    return int(value)


def _boolean(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        raise SceneError(f"{path} = {_fmt(value)} is not a boolean: allowed true | false")
    return value


def _choice(value: Any, path: str, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise SceneError(f"{path} = {_fmt(value)} is not one of the choices: "
                         f"allowed {_choices_text(choices)}")
    return value


def _text(value: Any, path: str, *, non_empty: bool) -> str:
    allowed = "a non-empty string" if non_empty else "a string"
    if not isinstance(value, str):
        raise SceneError(f"{path} = {_fmt(value)} is not a string: allowed {allowed}")
    if non_empty and not value.strip():
        raise SceneError(f"{path} = {_fmt(value)} is empty: allowed {allowed}")
    return value


def _table(value: Any, path: str, keys: Iterable[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        where = path or "the scene"
        raise SceneError(f"{where} = {_fmt(value)} is not a table: "
                         f"allowed a table with keys {', '.join(keys)}")
    return value


def _reject_unknown(table: Mapping[str, Any], path: str, allowed: Iterable[str],
                    shown: Iterable[str] | None = None, hint: Mapping[str, str] | None = None) -> None:
    """Raise for the first key of ``table`` not in ``allowed`` (``shown`` is what the message lists)."""
    allowed = tuple(allowed)
    shown = tuple(allowed if shown is None else shown)
    for key in table:
        if key not in allowed:
            extra = f" ({hint[key]})" if hint and key in hint else ""
            raise SceneError(f"{_join(path, str(key))} is not a known key{extra}: "
                             f"allowed {', '.join(shown)}")


def _missing(path: str, allowed: str) -> SceneError:
    return SceneError(f"{path} is missing: allowed {allowed}")


_SIDES = SIDES


# ---------------------------------------------------------------------------
# Ranges (each stated once here; docs/scenes.md gives them with their reasons)
# ---------------------------------------------------------------------------

#: The end-shortening strain of a protocol: ``-1 < eps < 1``.
STRAIN = (-1.0, 1.0)
STRAIN_WHY = "at eps = 1 the clamps meet"
#: The truss's spring stiffness ``ks``. The engine's tolerances (``newton_tol``,
#: ``admissibility_tol``) are absolute, in units where ``ks l0^2 = 1``, and the truss's
#: equilibria depend on the stiffnesses only through ``kappa / ks``: keep ``ks`` near 1.
TRUSS_KS = (1e-3, 1e3)
TRUSS_KS_WHY = ("the solver's tolerances are absolute, in units where ks = 1; only kappa/ks "
                "matters, so rescale")
#: The truss's torsional stiffnesses ``kappa_alpha``, ``kappa_theta``: at most this times ``ks``.
#: The engine's tolerances on the slit angle follow its scale, moment / kappa_theta (the model's
#: coordinate scale), so a stiff hinge's small opening is resolved; at 1e9 ks the open branch's
#: inadmissible continuation folds within 1e-9 of the buckling point and is no longer traced.
#: The rigid limit is reached well before: eps_o does not depend on kappa_theta and the opening
#: falls as 1/kappa_theta (tests/test_limits.py).
TRUSS_KAPPA_RATIO = 1e8
TRUSS_KAPPA_WHY = ("stiffer, the open branch's inadmissible continuation folds within 1e-9 of the "
                   "buckling point; the hinge is rigid already (the opening falls as 1/kappa)")
#: The beam's number of segments ``N``. The discretisation is second order: ``eps_b`` is low by
#: about ``2.8 / N^2`` relative (measured at t = 0.125: 17 % at N = 4, 2.9 % at 10, 0.74 % at 20,
#: 0.05 % at 80). Above 1000 it is converged far below the model's own error and the symbolic
#: build alone becomes the run.
SEGMENTS = (4, 1000)
SEGMENTS_WHY = "eps_b is converged to 3e-6 at 1000; finer costs minutes and buys nothing"
#: Below this many segments a scene gets a warning (eps_b more than 0.7 % low).
SEGMENTS_ADVISED = 20
#: From this many segments the set-up time is announced: about SETUP_SECONDS_PER_SEGMENT * N
#: seconds to build and compile a one-slit beam (measured: 17 s at N = 1000 on one core).
SEGMENTS_SLOW = 400
SETUP_SECONDS_PER_SEGMENT = 0.017
#: Contact strips per slit of the fibre law. 32 strips are converged to 0.02 % in eps_o
#: (docs/beam.md); every strip is a unilateral coordinate and costs located events.
STRIPS = (1, 64)
STRIPS_WHY = "eps_o is converged to 0.02 % at 32 strips; each strip costs located events"
#: Below this many strips a fibre-law scene with slits gets a warning.
STRIPS_ADVISED = 4
#: ``protocol.eps_min`` at most this fraction of the straight state's buckling strain: the
#: continuation starts from the straight state, which must be stable there (the margin covers
#: the coarsest discretisation, 17 % below the continuum value).
START_FRACTION = 0.5


def _round_down(x: float) -> float:
    """``x`` rounded down to one significant digit (``1.6e-4 -> 1e-4``); 0 stays 0."""
    if x <= 0:
        return 0.0
    scale = 10.0 ** math.floor(math.log10(x))
    return float(f"{math.floor(x / scale + 1e-9) * scale:.1g}")


# ---------------------------------------------------------------------------
# Specs
# ---------------------------------------------------------------------------

def _values(obj) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def _set_all(obj, values: Mapping[str, Any]) -> None:
    for k, v in values.items():
        object.__setattr__(obj, k, v)


@dataclass(frozen=True)
class TrussSpec:
    """The slit-truss model of the paper's Fig. 3 (dimensionless, ``l0 = 1``).

    Attributes
    ----------
    ks
        Stiffness of the two linear springs, ``ks > 0``.
    lH
        Length of each rigid bar, ``0 < lH < 1``.
    kappa_alpha
        Torsional stiffness at the spring-bar joints R1, R2, ``>= 0``.
    kappa_theta
        Torsional stiffness of the slit hinge H, ``>= 0``; ``None`` (the
        default) means ``3 * kappa_alpha``, the paper's value.
    side
        The side of the slit, ``"right"`` or ``"left"``.

    Notes
    -----
    The defaults are the paper's parameters: ``ks = 1``, ``lH = 0.125``,
    ``kappa_alpha = 0.048``, ``kappa_theta = 3 kappa_alpha``. Numbers are stored
    as float; an invalid value raises :class:`SceneError`.
    """

    kind: ClassVar[str] = "truss"
    KEYS: ClassVar[tuple[str, ...]] = ("ks", "lH", "kappa_alpha", "kappa_theta", "side")

    ks: float = 1.0
    lH: float = 0.125
    kappa_alpha: float = 0.048
    kappa_theta: float | None = None
    side: str = "right"

    def __post_init__(self) -> None:
        _set_all(self, self._check(_values(self), "TrussSpec"))

    @classmethod
    def _check(cls, v: Mapping[str, Any], path: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        ks = out["ks"] = _real(v["ks"], _join(path, "ks"), "ks", lo=TRUSS_KS[0], hi=TRUSS_KS[1],
                               why=TRUSS_KS_WHY)
        out["lH"] = _real(v["lH"], _join(path, "lH"), "lH", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        kappa_max = TRUSS_KAPPA_RATIO * ks
        kappa_text = f"{_num(TRUSS_KAPPA_RATIO)} ks = {_num(kappa_max)}"
        out["kappa_alpha"] = _real(v["kappa_alpha"], _join(path, "kappa_alpha"), "kappa_alpha", lo=0.0,
                                   hi=kappa_max, hi_text=kappa_text, why=TRUSS_KAPPA_WHY)
        kt = v["kappa_theta"]
        if kt is None:  # the paper's 3 kappa_alpha, which must respect the bound too
            kt = 3.0 * out["kappa_alpha"]
            if kt > kappa_max:
                raise SceneError(f"{_join(path, 'kappa_theta')} = {_fmt(kt)} (the default, 3 kappa_alpha) "
                                 f"is out of range: allowed 0 <= kappa_theta <= {kappa_text} "
                                 f"({TRUSS_KAPPA_WHY}); set kappa_theta")
        out["kappa_theta"] = _real(kt, _join(path, "kappa_theta"), "kappa_theta", lo=0.0, hi=kappa_max,
                                   hi_text=kappa_text, why=TRUSS_KAPPA_WHY)
        out["side"] = _choice(v["side"], _join(path, "side"), _SIDES)
        return out

    @classmethod
    def _parse(cls, table: Mapping[str, Any], path: str) -> "TrussSpec":
        _reject_unknown(table, path, ("kind",) + cls.KEYS, shown=cls.KEYS)
        defaults = {f.name: f.default for f in fields(cls)}
        return cls(**cls._check({k: table.get(k, defaults[k]) for k in cls.KEYS}, path))

    def to_dict(self) -> dict[str, Any]:
        """The ``[model]`` table: ``kind`` and every parameter (defaults resolved)."""
        return {"kind": self.kind, **_values(self)}

    def buckling_strain(self) -> float | None:
        """Buckling strain of the closed, straight truss: ``(1 - sqrt(1 - 4 kappa_alpha/ks)) / 2``.

        ``None`` when ``kappa_alpha >= ks/4``: then the straight truss never buckles
        (:func:`slitcont.truss.truss_model`, Notes).
        """
        r = 4.0 * self.kappa_alpha / self.ks
        return None if r >= 1.0 else 0.5 * (1.0 - math.sqrt(1.0 - r))


@dataclass(frozen=True)
class SlitSpec:
    """One slit of a beam.

    Attributes
    ----------
    side
        The cut edge, ``"right"`` or ``"left"``.
    z
        Axial position of the slit, ``-0.5 < z < 0.5`` (``0`` the beam's middle; the clamps
        are at ``+-0.5``).
    s
        Depth of the cut as a fraction of the width, ``0.01 <= s < 1`` (:data:`~slitcont.geometry.SLIT_S_MIN`).
    """

    KEYS: ClassVar[tuple[str, ...]] = ("side", "z", "s")

    side: str
    z: float
    s: float

    def __post_init__(self) -> None:
        _set_all(self, self._check(_values(self), "SlitSpec"))

    @classmethod
    def _check(cls, v: Mapping[str, Any], path: str) -> dict[str, Any]:
        return {
            "side": _choice(v["side"], _join(path, "side"), _SIDES),
            "z": _real(v["z"], _join(path, "z"), "z", lo=SLIT_Z[0], hi=SLIT_Z[1], lo_open=True,
                       hi_open=True),
            "s": _real(v["s"], _join(path, "s"), "s", lo=SLIT_S_MIN, hi=SLIT_S[1], hi_open=True,
                       why=SLIT_S_MIN_WHY),
        }

    @classmethod
    def _parse(cls, raw: Any, path: str) -> "SlitSpec":
        table = _table(raw, path, cls.KEYS)
        _reject_unknown(table, path, cls.KEYS)
        allowed = {"side": _choices_text(_SIDES), "z": f"{_num(SLIT_Z[0])} < z < {_num(SLIT_Z[1])}",
                   "s": f"{_num(SLIT_S_MIN)} <= s < {_num(SLIT_S[1])} ({SLIT_S_MIN_WHY})"}
        for key in cls.KEYS:
            if key not in table:
                raise _missing(_join(path, key), allowed[key])
        return cls(**cls._check(table, path))

    def to_dict(self) -> dict[str, Any]:
        """The slit's table: ``side``, ``z``, ``s``."""
        return _values(self)


_IMPERFECTIONS = ("force", "offset", "indenter")


@dataclass(frozen=True)
class ImperfectionSpec:
    """An imperfection of a beam that selects its buckling direction.

    Attributes
    ----------
    kind
        ``"force"`` (a lateral force), ``"offset"`` (an initial lateral
        imperfection) or ``"indenter"`` (a lateral indenter).
    magnitude
        Its size, not zero (its sign selects the direction): a force in units of ``EA``, an
        offset amplitude in units of the length; for the indenter only its sign counts. A
        beam bounds it by its width (:class:`BeamSpec`).
    x_in
        The indenter's lateral position, required for ``"indenter"`` and on the side of
        ``magnitude``'s sign (``magnitude * x_in > 0``: the indenter pre-deflects the beam);
        ``None`` for the other kinds.
    """

    KEYS: ClassVar[tuple[str, ...]] = ("kind", "magnitude", "x_in")

    kind: str
    magnitude: float
    x_in: float | None = None

    def __post_init__(self) -> None:
        _set_all(self, self._check(_values(self), "ImperfectionSpec"))

    @classmethod
    def _check(cls, v: Mapping[str, Any], path: str) -> dict[str, Any]:
        kind = _choice(v["kind"], _join(path, "kind"), _IMPERFECTIONS)
        where = _join(path, "magnitude")
        magnitude = _real(v["magnitude"], where, "magnitude")
        if magnitude == 0.0:
            raise SceneError(f"{where} = {_fmt(v['magnitude'])} is out of range: allowed magnitude != 0 "
                             "(its sign selects the buckling direction; for no imperfection leave "
                             "the imperfection table out)")
        x_in = v["x_in"]
        if kind == "indenter":
            side = "x_in > 0" if magnitude > 0 else "x_in < 0"
            allowed = (f"{side} with magnitude {'>' if magnitude > 0 else '<'} 0 (the indenter must "
                       "pre-deflect the beam towards the side of magnitude's sign)")
            if x_in is None:
                raise _missing(_join(path, "x_in"), allowed)
            x_in = _real(x_in, _join(path, "x_in"), "x_in")
            if x_in * magnitude <= 0:
                raise SceneError(f"{_join(path, 'x_in')} = {_fmt(v['x_in'])} is out of range: "
                                 f"allowed {allowed}")
        elif x_in is not None:
            raise SceneError(f"{_join(path, 'x_in')} = {_fmt(x_in)} is not allowed with "
                             f"kind = {_fmt(kind)}: allowed only with kind = \"indenter\"")
        return {"kind": kind, "magnitude": magnitude, "x_in": x_in}

    @classmethod
    def _parse(cls, raw: Any, path: str) -> "ImperfectionSpec":
        table = _table(raw, path, cls.KEYS)
        _reject_unknown(table, path, cls.KEYS)
        if "kind" not in table:
            raise _missing(_join(path, "kind"), _choices_text(_IMPERFECTIONS))
        if "magnitude" not in table:
            raise _missing(_join(path, "magnitude"), "a finite number")
        return cls(**cls._check({k: table.get(k) for k in cls.KEYS}, path))

    def to_dict(self) -> dict[str, Any]:
        """The ``[model.imperfection]`` table (``x_in`` only for the indenter)."""
        d = _values(self)
        if d["x_in"] is None:
            del d["x_in"]
        return d


_SLIT_LAWS = ("fibre", "pivot", "continuum")
_ROD_MATERIALS = ("hookean", "neo-hookean")
#: Where the continuum slit law reads its table (``model.slit_force``).
_SLIT_FORCES = ("buckling", "closing")


@dataclass(frozen=True)
class BeamSpec:
    """A clamped-clamped multi-hinge beam with slits (``slitcont.beam``).

    Attributes
    ----------
    t
        Width of the beam (length 1), ``0 < t < 0.5``.
    segments
        Number of segments of the discretisation, an integer in :data:`SEGMENTS`
        (``4 .. 1000``); below :data:`SEGMENTS_ADVISED` (20) :meth:`Scene.warnings` says how
        far ``eps_b`` is off.
    shear
        Include shear flexibility (Timoshenko); ``None`` (the default) means
        ``t >= 0.05``.
    slit_law
        Opening law of a slit section: ``"fibre"`` (contact springs across the
        cut faces plus the elastic ligament, Tada's small-strain compliance), ``"continuum"``
        (the fibre law's strips with the stiffness of the open cut computed by the continuum
        tier's finite-strain cells, :func:`slitcont.beam.continuum_strip_factors`; needs every
        slit's ``s`` in the table's range and ``t`` in :func:`slitcont.beam.continuum_widths`) or
        ``"pivot"`` (a rigid pivot).
    strips
        Contact strips per slit of the fibre law, an integer in :data:`STRIPS` (``1 .. 64``;
        default 8: eps_o within 0.3-0.7 % of the converged value, docs/beam.md; more strips,
        more accuracy and time).
    material
        The section's material: ``"hookean"`` (linear, in the reference section) or
        ``"neo-hookean"`` (the continuum tier's rubber in the current section; its ``eps_b``
        and post-buckling agree with the continuum's, docs/accuracy.md).
    slit_sliding
        Let each slit's faces slide along the cut with the closed cut's shear compliance computed by
        the continuum tier (:func:`slitcont.beam.sliding_compliance`); default false (a closed slit
        is the intact section). Needs every slit's ``s <= 0.98``.
    slit_force
        With ``slit_law = "continuum"``, the compressive force each slit's law is read at:
        ``"buckling"`` (default: the beam's buckling force, one protocol analysis) or ``"closing"``
        (the force the rod's open cut carries where that slit closes on the way down, found by a
        fixed point of protocol analyses, :func:`slitcont.pipeline.closing_forces`: closer to the
        continuum's eps_c, at 2-3 protocol analyses in all on the measured beams; docs/beam.md).
    slits
        The slits; at most one per side and axial position ``z``.
    imperfection
        The imperfection selecting the buckling direction, or ``None``. It must stay small
        against the width: a force at most ``16 t^3`` (it deflects the unloaded beam by
        ``F L^3 / (192 EI) = F / (16 t^2)``, at most ``t``), an offset and an indenter's
        ``x_in`` at most ``t`` in size.
    """

    kind: ClassVar[str] = "beam"
    KEYS: ClassVar[tuple[str, ...]] = ("t", "segments", "shear", "slit_law", "strips", "material",
                                       "slit_sliding", "slit_force", "slits", "imperfection")

    t: float = 0.125
    segments: int = 80
    shear: bool | None = None
    slit_law: str = "fibre"
    strips: int = 8
    material: str = "hookean"
    slit_sliding: bool = False
    slit_force: str = "buckling"
    slits: tuple[SlitSpec, ...] = ()
    imperfection: ImperfectionSpec | None = None

    def __post_init__(self) -> None:
        _set_all(self, self._check(_values(self), "BeamSpec"))

    @classmethod
    def _check(cls, v: Mapping[str, Any], path: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        out["t"] = _real(v["t"], _join(path, "t"), "t", lo=WIDTH[0], hi=WIDTH[1], lo_open=True, hi_open=True)
        out["segments"] = _integer(v["segments"], _join(path, "segments"), "segments", lo=SEGMENTS[0],
                                   hi=SEGMENTS[1], why=SEGMENTS_WHY)
        out["shear"] = out["t"] >= 0.05 if v["shear"] is None else _boolean(v["shear"], _join(path, "shear"))
        out["slit_law"] = _choice(v["slit_law"], _join(path, "slit_law"), _SLIT_LAWS)
        out["strips"] = _integer(v["strips"], _join(path, "strips"), "strips", lo=STRIPS[0],
                                 hi=STRIPS[1], why=STRIPS_WHY)
        out["material"] = _choice(v["material"], _join(path, "material"), _ROD_MATERIALS)
        out["slit_sliding"] = _boolean(v["slit_sliding"], _join(path, "slit_sliding"))
        out["slit_force"] = _choice(v["slit_force"], _join(path, "slit_force"), _SLIT_FORCES)
        if out["slit_force"] != "buckling" and out["slit_law"] != "continuum":
            raise SceneError(f"{_join(path, 'slit_force')} = {_fmt(out['slit_force'])} is invalid with "
                             f"{_join(path, 'slit_law')} = {_fmt(out['slit_law'])}: allowed only with "
                             f"{_join(path, 'slit_law')} = \"continuum\" (the force its table is read at)")
        slits = v["slits"]
        if not isinstance(slits, (list, tuple)) or not all(isinstance(x, SlitSpec) for x in slits):
            raise SceneError(f"{_join(path, 'slits')} = {_fmt(slits)} is not a sequence of SlitSpec: "
                             "allowed a tuple of SlitSpec")
        seen: dict[tuple[str, float], int] = {}
        for j, slit in enumerate(slits):
            key = (slit.side, slit.z)
            if key in seen:
                here, there = f"{_join(path, 'slits')}[{j}]", f"{_join(path, 'slits')}[{seen[key]}]"
                raise SceneError(f"{here} = {_fmt(slit.to_dict())} duplicates {there}: "
                                 f"two slits on side {_fmt(slit.side)} at z = {_fmt(slit.z)}; "
                                 "allowed at most one slit per side and z")
            seen[key] = j
            other = seen.get(("left" if slit.side == "right" else "right", slit.z))
            if other is not None and slit.s + slits[other].s >= 1.0:
                # a right and a left cut at one height that meet sever the section
                here = f"{_join(path, 'slits')}[{j}].s"
                raise SceneError(f"{here} = {_fmt(slit.s)} is out of range: allowed s < "
                                 f"{_num(1.0 - slits[other].s)} (the {slit.side} cut at z = {_fmt(slit.z)} "
                                 f"meets {_join(path, 'slits')}[{other}], a {slits[other].side} cut of "
                                 f"depth {_fmt(slits[other].s)} at the same height: together they would "
                                 "sever the beam)")
        out["slits"] = tuple(slits)
        if out["slit_sliding"]:
            for j, slit in enumerate(slits):
                if slit.s > SLIDING_S_MAX:
                    raise SceneError(f"{_join(path, 'slits')}[{j}].s = {_fmt(slit.s)} is out of range with "
                                     f"{_join(path, 'slit_sliding')} = true: allowed s <= {_num(SLIDING_S_MAX)} "
                                     "(the end of the continuum cells' table of the cut's shear compliance)")
        if out["slit_law"] == "continuum" and slits:
            from .beam import CONTINUUM_SLIT_TABLE, continuum_widths

            t_lo, t_hi = continuum_widths(out["shear"], out["material"])
            if not t_lo <= out["t"] <= t_hi:
                raise SceneError(f"{_join(path, 't')} = {_fmt(out['t'])} is out of range with "
                                 f"{_join(path, 'slit_law')} = \"continuum\": allowed {t_lo:.4f} <= t <= {t_hi:.4f} "
                                 "(the beam's buckling force, the law's reference force, within the continuum "
                                 "cells' forces)")
            lo, hi = CONTINUUM_SLIT_TABLE[0][0], CONTINUUM_SLIT_TABLE[-1][0]
            for j, slit in enumerate(slits):
                if not lo <= slit.s <= hi:
                    raise SceneError(f"{_join(path, 'slits')}[{j}].s = {_fmt(slit.s)} is out of range with "
                                     f"{_join(path, 'slit_law')} = \"continuum\": allowed {_num(lo)} <= s <= "
                                     f"{_num(hi)} (the continuum cells' table of the open cut's stiffness)")
        imp = v["imperfection"]
        if imp is not None and not isinstance(imp, ImperfectionSpec):
            raise SceneError(f"{_join(path, 'imperfection')} = {_fmt(imp)} is not an ImperfectionSpec: "
                             "allowed an ImperfectionSpec or None")
        if imp is not None:
            _check_imperfection_size(imp, out["t"], _join(path, "imperfection"))
        out["imperfection"] = imp
        return out

    @classmethod
    def _parse(cls, table: Mapping[str, Any], path: str) -> "BeamSpec":
        _reject_unknown(table, path, ("kind",) + cls.KEYS, shown=cls.KEYS)
        defaults = {f.name: f.default for f in fields(cls)}
        v = {k: table.get(k, defaults[k]) for k in cls.KEYS}
        slits_path = _join(path, "slits")
        raw_slits = table.get("slits", [])
        if not isinstance(raw_slits, list):
            raise SceneError(f"{slits_path} = {_fmt(raw_slits)} is not an array of tables: "
                             f"allowed [[{slits_path}]] entries with keys side, z, s")
        v["slits"] = tuple(SlitSpec._parse(raw, f"{slits_path}[{i}]") for i, raw in enumerate(raw_slits))
        if "imperfection" in table:
            v["imperfection"] = ImperfectionSpec._parse(table["imperfection"], _join(path, "imperfection"))
        return cls(**cls._check(v, path))

    def buckling_strain(self) -> float:
        """Buckling strain of the straight beam: :func:`slitcont.beam.buckling_strain` of ``t``.

        The continuum value (with shear if the beam has it); a discretisation in ``N`` segments
        buckles about ``2.8 / N^2`` lower (relative). A closed slit is an intact section, so
        the slits do not change it. Imports the beam model (sympy) on first use.
        """
        from .beam import buckling_strain

        return buckling_strain(self.t, shear=self.shear, material=self.material)

    def to_dict(self) -> dict[str, Any]:
        """The ``[model]`` table: ``kind``, the parameters, ``slits`` and (if set) ``imperfection``."""
        d: dict[str, Any] = {"kind": self.kind, "t": self.t, "segments": self.segments,
                             "shear": self.shear, "slit_law": self.slit_law, "strips": self.strips,
                             "material": self.material, "slit_sliding": self.slit_sliding,
                             "slit_force": self.slit_force, "slits": [s.to_dict() for s in self.slits]}
        if self.imperfection is not None:
            d["imperfection"] = self.imperfection.to_dict()
        return d


ModelSpec = Union[TrussSpec, BeamSpec]


def _check_imperfection_size(imp: ImperfectionSpec, t: float, path: str) -> None:
    """An imperfection must stay small against the beam's width ``t`` (:class:`BeamSpec`)."""
    if imp.kind == "force":
        limit, text, why = 16.0 * t ** 3, f"16 t^3 = {_num(16.0 * t ** 3)}", (
            "the force deflects the unloaded beam by F L^3/(192 EI) = F/(16 t^2), at most t")
        key, value = "magnitude", imp.magnitude
    elif imp.kind == "offset":
        limit, text, why = t, f"t = {_num(t)}", "an imperfection is small against the width"
        key, value = "magnitude", imp.magnitude
    else:
        limit, text, why = t, f"t = {_num(t)}", "the indenter pre-deflects the beam by at most its width"
        key, value = "x_in", imp.x_in
    if abs(value) > limit:
        raise SceneError(f"{_join(path, key)} = {_fmt(value)} is out of range: allowed "
                         f"0 < |{key}| <= {text} ({why})")


def _spec_classes() -> dict[str, type]:
    """Registered model kinds -> their spec classes (imports only the light spec modules)."""
    return {k: registry.model_kind(k).spec_class() for k in registry.kinds()}
_DIRECTIONS = ("up", "down", "cycle")


_ANALYSES = ("full", "protocol")
_BRANCHES = ("both", "right", "left")


@dataclass(frozen=True)
class Protocol:
    """The loading protocol: the strain window and the direction it is walked.

    Attributes
    ----------
    eps_max
        Largest end-shortening strain, ``0 < eps_max < 1`` (at ``eps = 1`` the clamps meet).
    eps_min
        Smallest strain, ``-1 < eps_min < eps_max`` (default ``0``). A scene also needs it
        below half the model's buckling strain (:class:`Scene`).
    direction
        ``"up"`` (compress from ``eps_min`` to ``eps_max``), ``"down"``
        (decompress from ``eps_max`` to ``eps_min``) or ``"cycle"`` (up, then down).
    analysis
        ``"full"`` (every branch in the window: the bifurcation graph and the transition graph
        built from it) or ``"protocol"`` (only what a slow compression and decompression visits,
        much faster); the CLI's ``--analysis`` overrides it.
    branches
        Which buckling branch the protocol analysis follows at a symmetric pitchfork:
        ``"right"`` (``x_m > 0``), ``"left"`` or ``"both"`` (default; two walks).
    """

    KEYS: ClassVar[tuple[str, ...]] = ("eps_max", "eps_min", "direction", "analysis", "branches")

    eps_max: float
    eps_min: float = 0.0
    direction: str = "up"
    analysis: str = "full"
    branches: str = "both"

    def __post_init__(self) -> None:
        _set_all(self, self._check(_values(self), "Protocol"))

    @classmethod
    def _check(cls, v: Mapping[str, Any], path: str) -> dict[str, Any]:
        eps_max = _real(v["eps_max"], _join(path, "eps_max"), "eps_max", lo=0.0, hi=STRAIN[1],
                        lo_open=True, hi_open=True, why=STRAIN_WHY)
        eps_min = _real(v["eps_min"], _join(path, "eps_min"), "eps_min", lo=STRAIN[0], hi=eps_max,
                        lo_open=True, hi_open=True, hi_text=f"eps_max ({_num(eps_max)})")
        direction = _choice(v["direction"], _join(path, "direction"), _DIRECTIONS)
        analysis = _choice(v["analysis"], _join(path, "analysis"), _ANALYSES)
        branches = _choice(v["branches"], _join(path, "branches"), _BRANCHES)
        return {"eps_max": eps_max, "eps_min": eps_min, "direction": direction, "analysis": analysis,
                "branches": branches}

    @classmethod
    def _parse(cls, raw: Any, path: str) -> "Protocol":
        table = _table(raw, path, cls.KEYS)
        _reject_unknown(table, path, cls.KEYS)
        if "eps_max" not in table:
            raise _missing(_join(path, "eps_max"), "0 < eps_max < 1")
        return cls(**cls._check({"eps_max": table["eps_max"], "eps_min": table.get("eps_min", 0.0),
                                 "direction": table.get("direction", "up"),
                                 "analysis": table.get("analysis", "full"),
                                 "branches": table.get("branches", "both")}, path))

    def to_dict(self) -> dict[str, Any]:
        """The ``[protocol]`` table."""
        return _values(self)


# ---------------------------------------------------------------------------
# Numerics
# ---------------------------------------------------------------------------

_WINDOW = ("p_min", "p_max")


def _numerics_keys() -> tuple[str, ...]:
    return tuple(n for n in ContinuationSettings.field_names() if n not in _WINDOW)


def _settings_kwargs(values: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword arguments of ContinuationSettings; an unset ``ds`` is clamped into ``[ds_min, ds_max]``.

    This lets a scene set only ``ds_max = 0.005`` although the default ``ds`` is larger.
    """
    kw = dict(values)
    if "user_params" in kw:
        kw["user_params"] = tuple(kw["user_params"])
    return kw  # an unset ds is clamped into [ds_min, ds_max] by ContinuationSettings itself


def _check_numerics(raw: Any, protocol: Protocol, path: str) -> dict[str, Any]:
    """Validate the ``[numerics]`` table; return it with numbers normalised (floats, lists)."""
    keys = _numerics_keys()
    table = _table(raw, path, keys)
    hint = {w: "the parameter window is set by protocol.eps_min and protocol.eps_max" for w in _WINDOW}
    _reject_unknown(table, path, keys, hint=hint)
    defaults = {f.name: f.default for f in fields(ContinuationSettings)}
    out: dict[str, Any] = {}
    for key in keys:
        if key not in table:
            continue
        value, default, where = table[key], defaults[key], _join(path, key)
        if isinstance(default, bool):
            out[key] = _boolean(value, where)
        elif isinstance(default, int):
            if not isinstance(value, int) or isinstance(value, bool):
                raise SceneError(f"{where} = {_fmt(value)} is not an integer: allowed an integer")
            out[key] = int(value)
        elif isinstance(default, float) or key == "ds":
            out[key] = _real(value, where, key)
        elif isinstance(default, tuple):
            if not isinstance(value, (list, tuple)):
                raise SceneError(f"{where} = {_fmt(value)} is not an array: "
                                 "allowed an array of finite numbers")
            out[key] = [_real(x, f"{where}[{i}]", key) for i, x in enumerate(value)]
        else:
            out[key] = copy.deepcopy(value)
    lo, hi = out.get("ds_min", defaults["ds_min"]), out.get("ds_max", defaults["ds_max"])
    if lo > hi:
        key = "ds_min" if "ds_min" in out else "ds_max"
        raise SceneError(f"{_join(path, key)} = {_fmt(out[key])} is invalid: "
                         f"allowed ds_min ({_fmt(lo)}) <= ds_max ({_fmt(hi)})")
    try:
        ContinuationSettings(**_settings_kwargs(out), p_min=protocol.eps_min, p_max=protocol.eps_max)
    except SettingsError as err:
        msg = re.sub(r"^ContinuationSettings\.", f"{path}." if path else "", str(err))
        raise SceneError(msg) from None
    return out


# ---------------------------------------------------------------------------
# Expectations: what a source (the paper) states about the scene, machine-checkable
# ---------------------------------------------------------------------------

#: The paper's regime labels of a dual-slit beam's right-buckled branch (its Fig. 4).
REGIMES = ("S0", "S1r", "S2rr", "S2rl", "S2r,l", "S1l*", "S2l*,r", "S2ll")
#: Named strains a claim can state: where the branch leaves the straight state (``eps_b``),
#: where the first slit opens (``eps_o``) and where the last open slit closes (``eps_c``).
STRAIN_NAMES = ("eps_b", "eps_o", "eps_c")
#: Default absolute tolerance on the model's strains stated in a claim.
EXPECT_TOLERANCE = 1e-4
#: Default relative tolerance within which a paper's strain counts as reproduced (the 3 %
#: agreement target of the beam model).
PAPER_TOLERANCE = 0.03
_EXPECT_BRANCHES = ("right", "left")
_TARGET_DIRECTIONS = ("right", "left", "none")
_DRIVES = ("up", "down")


def _index_list(value: Any, path: str, n: int, what: str) -> tuple[int, ...]:
    """An array of distinct indices ``0 <= i < n`` (``what`` names the array they index)."""
    allowed = f"an array of distinct integers 0 <= i <= {n - 1} (indices into {what})" if n else \
        f"an empty array ({what} is empty)"
    if not isinstance(value, list):
        raise SceneError(f"{path} = {_fmt(value)} is not an array: allowed {allowed}")
    out = []
    for k, v in enumerate(value):
        if not isinstance(v, int) or isinstance(v, bool):
            raise SceneError(f"{path}[{k}] = {_fmt(v)} is not an integer: allowed {allowed}")
        if not 0 <= v < n:
            raise SceneError(f"{path}[{k}] = {_fmt(v)} is out of range: allowed {allowed}")
        if v in out:
            raise SceneError(f"{path}[{k}] = {_fmt(v)} repeats an index: allowed {allowed}")
        out.append(int(v))
    return tuple(out)


@dataclass(frozen=True)
class TransitionExpect:
    """One transition a claim expects on its branch (an entry of ``expect[i].transitions``).

    Attributes
    ----------
    drive
        ``"up"`` (under increasing strain) or ``"down"``.
    open, close
        The slits (indices into ``model.slits``) that open and that close in it.
    smooth
        True for a continuous transition (no jump: a slit opening or closing smoothly), False
        for a snap.
    to
        The buckling direction of the state it ends in (``"right"``, ``"left"``, ``"none"``),
        or None (not stated).
    eps
        The model's switching strain, or None (not stated); checked to the claim's tolerance.
    """

    KEYS: ClassVar[tuple[str, ...]] = ("drive", "open", "close", "smooth", "to", "eps")

    drive: str
    open: tuple[int, ...] = ()
    close: tuple[int, ...] = ()
    smooth: bool = False
    to: str | None = None
    eps: float | None = None

    @classmethod
    def _parse(cls, raw: Any, path: str, n_slits: int) -> "TransitionExpect":
        table = _table(raw, path, cls.KEYS)
        _reject_unknown(table, path, cls.KEYS)
        if "drive" not in table:
            raise _missing(_join(path, "drive"), _choices_text(_DRIVES))
        drive = _choice(table["drive"], _join(path, "drive"), _DRIVES)
        opened = _index_list(table.get("open", []), _join(path, "open"), n_slits, "model.slits")
        closed = _index_list(table.get("close", []), _join(path, "close"), n_slits, "model.slits")
        both = sorted(set(opened) & set(closed))
        if both:
            raise SceneError(f"{_join(path, 'close')} = {_fmt(list(closed))} repeats slit {both[0]} of "
                             f"{_join(path, 'open')}: allowed a slit either opens or closes in one transition")
        smooth = _boolean(table.get("smooth", False), _join(path, "smooth"))
        to = table.get("to")
        if to is not None:
            to = _choice(to, _join(path, "to"), _TARGET_DIRECTIONS)
        if not opened and not closed and to is None:
            raise SceneError(f"{path} = {_fmt(dict(table))} states no change: allowed at least one of "
                             "open, close (slits flipping) or to (a change of buckling direction)")
        eps = table.get("eps")
        if eps is not None:
            eps = _real(eps, _join(path, "eps"), "eps", lo=STRAIN[0], hi=STRAIN[1], lo_open=True, hi_open=True)
        return cls(drive=drive, open=opened, close=closed, smooth=smooth, to=to, eps=eps)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"drive": self.drive, "open": list(self.open), "close": list(self.close),
                             "smooth": self.smooth}
        if self.to is not None:
            d["to"] = self.to
        if self.eps is not None:
            d["eps"] = self.eps
        return d


@dataclass(frozen=True)
class ClaimSpec:
    """One claim about the scene (an entry of ``[[expect]]``) and how to check it.

    A claim states what a source (the paper) says about the beam and what the model gives,
    so a test can check the model against it: the checks (``transitions``, ``stable_at``,
    ``strains``, ``regime``) are the *model's* results; ``paper`` holds the source's numbers
    for the same strains where it gives them; ``reproduced`` says whether the model agrees
    with the claim, and ``note`` (required when it does not) says how it differs.

    Attributes
    ----------
    claim
        The source's statement, in words.
    reproduced
        Whether the model reproduces it.
    note
        What the model gives instead, or a caveat ("" if none; required if not reproduced).
    branch
        The buckling branch the walk-based checks read (``"right"`` or ``"left"``): the
        protocol (up to ``eps_max``, down to ``eps_min``) with that choice at the pitchfork.
    regime
        The paper's regime label of that branch (:data:`REGIMES`), or None.
    transitions
        The walk's transitions that flip a slit or change the buckling direction between
        right and left, in order (:class:`TransitionExpect`); None: not checked.
    stable_at
        ``((eps, count), ...)``: the number of stable states visited by the scene's protocol
        (all its branches) at strain ``eps``.
    strains
        Named strains of the walk (:data:`STRAIN_NAMES`) -> the model's value.
    paper
        The same names -> the source's value.
    tolerance
        Absolute tolerance of the model's strains (``strains``, transitions' ``eps``).
    paper_tolerance
        Relative tolerance within which ``paper``'s strains count as reproduced.
    set
        Overrides (``"key=value"``, as ``--set``) that make the variant the claim is about
        (e.g. ``"protocol.eps_max=0.08"``); applied before ``without_slits``.
    without_slits
        Slits removed (indices into ``model.slits``) for the variant the claim is about; the
        checks' slit indices then count the remaining slits.
    """

    KEYS: ClassVar[tuple[str, ...]] = ("claim", "reproduced", "note", "branch", "regime", "transitions",
                                       "stable_at", "strains", "paper", "tolerance", "paper_tolerance", "set",
                                       "without_slits")
    CHECKS: ClassVar[tuple[str, ...]] = ("regime", "transitions", "stable_at", "strains")

    claim: str
    reproduced: bool
    note: str = ""
    branch: str = "right"
    regime: str | None = None
    transitions: tuple[TransitionExpect, ...] | None = None
    stable_at: tuple[tuple[float, int], ...] = ()
    strains: tuple[tuple[str, float], ...] = ()
    paper: tuple[tuple[str, float], ...] = ()
    tolerance: float = EXPECT_TOLERANCE
    paper_tolerance: float = PAPER_TOLERANCE
    set: tuple[str, ...] = ()
    without_slits: tuple[int, ...] = ()

    @classmethod
    def _parse(cls, raw: Any, path: str, n_slits: int) -> "ClaimSpec":
        table = _table(raw, path, cls.KEYS)
        _reject_unknown(table, path, cls.KEYS)
        if "claim" not in table:
            raise _missing(_join(path, "claim"), "a non-empty string (the source's statement)")
        claim = _text(table["claim"], _join(path, "claim"), non_empty=True)
        if "reproduced" not in table:
            raise _missing(_join(path, "reproduced"), "true | false (whether the model reproduces the claim)")
        reproduced = _boolean(table["reproduced"], _join(path, "reproduced"))
        note = _text(table.get("note", ""), _join(path, "note"), non_empty=False)
        if not reproduced and not note.strip():
            raise _missing(_join(path, "note"), "a non-empty string saying what the model gives instead "
                                                "(required when reproduced = false)")
        branch = _choice(table.get("branch", "right"), _join(path, "branch"), _EXPECT_BRANCHES)
        regime = table.get("regime")
        if regime is not None:
            regime = _choice(regime, _join(path, "regime"), REGIMES)
        without = _index_list(table.get("without_slits", []), _join(path, "without_slits"), n_slits,
                              "model.slits")
        n_left = n_slits - len(without)   # the slits the checks index
        transitions = None
        if "transitions" in table:
            tr = table["transitions"]
            tpath = _join(path, "transitions")
            if not isinstance(tr, list):
                raise SceneError(f"{tpath} = {_fmt(tr)} is not an array: allowed an array of tables with "
                                 f"keys {', '.join(TransitionExpect.KEYS)} ([] for none)")
            transitions = tuple(TransitionExpect._parse(x, f"{tpath}[{k}]", n_left) for k, x in enumerate(tr))
        stable_at = []
        sa = table.get("stable_at", [])
        spath = _join(path, "stable_at")
        if not isinstance(sa, list):
            raise SceneError(f"{spath} = {_fmt(sa)} is not an array: allowed an array of tables "
                             "{eps = <strain>, count = <integer >= 0>}")
        for k, x in enumerate(sa):
            here = f"{spath}[{k}]"
            t_ = _table(x, here, ("eps", "count"))
            _reject_unknown(t_, here, ("eps", "count"))
            for key in ("eps", "count"):
                if key not in t_:
                    raise _missing(_join(here, key), "a strain -1 < eps < 1" if key == "eps" else
                                   "an integer count >= 0")
            e = _real(t_["eps"], _join(here, "eps"), "eps", lo=STRAIN[0], hi=STRAIN[1], lo_open=True,
                      hi_open=True)
            stable_at.append((e, _integer(t_["count"], _join(here, "count"), "count", lo=0)))
        strains = cls._strains(table.get("strains", {}), _join(path, "strains"))
        paper = cls._strains(table.get("paper", {}), _join(path, "paper"))
        tol = _real(table.get("tolerance", EXPECT_TOLERANCE), _join(path, "tolerance"), "tolerance", lo=0.0,
                    hi=0.1, lo_open=True)
        ptol = _real(table.get("paper_tolerance", PAPER_TOLERANCE), _join(path, "paper_tolerance"),
                     "paper_tolerance", lo=0.0, hi=1.0, lo_open=True)
        missing = sorted(set(dict(paper)) - set(dict(strains)))
        if missing:
            raise SceneError(f"{_join(path, 'paper')}.{missing[0]} has no model value: allowed only strains "
                             f"also given in {_join(path, 'strains')} (the two are compared)")
        if paper:
            model = dict(strains)
            off = [(k, v) for k, v in paper if abs(model[k] - v) > ptol * abs(v)]
            if reproduced and off:
                k, v = off[0]
                raise SceneError(f"{_join(path, 'reproduced')} = true contradicts {_join(path, 'paper')}.{k} = "
                                 f"{_fmt(v)}: the model's {k} = {_fmt(model[k])} differs by "
                                 f"{100 * abs(model[k] - v) / abs(v):.3g} % > paper_tolerance "
                                 f"{100 * ptol:.3g} %; allowed reproduced = false (with a note)")
            if not reproduced and not off and transitions is None and regime is None and not stable_at:
                raise SceneError(f"{_join(path, 'reproduced')} = false contradicts {_join(path, 'paper')}: "
                                 f"every strain agrees within paper_tolerance {100 * ptol:.3g} %; allowed "
                                 "reproduced = true")
        if regime is None and transitions is None and not stable_at and not strains:
            raise SceneError(f"{path} checks nothing: allowed at least one of {', '.join(cls.CHECKS)}")
        overrides = table.get("set", [])
        opath = _join(path, "set")
        if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
            raise SceneError(f"{opath} = {_fmt(overrides)} is not an array of strings: allowed "
                             "[\"key=value\", ...] as for --set (e.g. \"protocol.eps_max=0.08\")")
        for k, o in enumerate(overrides):
            if o.split("=", 1)[0].strip().split(".")[0] == "expect":
                raise SceneError(f"{opath}[{k}] = {_fmt(o)} overrides the expectations: allowed keys of "
                                 "model, protocol and numerics")
        return cls(claim=claim, reproduced=reproduced, note=note, branch=branch, regime=regime,
                   transitions=transitions, stable_at=tuple(stable_at), strains=strains, paper=paper,
                   tolerance=tol, paper_tolerance=ptol, set=tuple(overrides), without_slits=without)

    @staticmethod
    def _strains(raw: Any, path: str) -> tuple[tuple[str, float], ...]:
        table = _table(raw, path, STRAIN_NAMES)
        _reject_unknown(table, path, STRAIN_NAMES)
        return tuple((k, _real(table[k], _join(path, k), k, lo=STRAIN[0], hi=STRAIN[1], lo_open=True,
                               hi_open=True)) for k in STRAIN_NAMES if k in table)

    def to_dict(self) -> dict[str, Any]:
        """The ``[[expect]]`` entry (defaults resolved; unset checks left out)."""
        d: dict[str, Any] = {"claim": self.claim, "reproduced": self.reproduced, "note": self.note,
                             "branch": self.branch}
        if self.regime is not None:
            d["regime"] = self.regime
        if self.transitions is not None:
            d["transitions"] = [t.to_dict() for t in self.transitions]
        if self.stable_at:
            d["stable_at"] = [{"eps": e, "count": c} for e, c in self.stable_at]
        if self.strains:
            d["strains"] = dict(self.strains)
        if self.paper:
            d["paper"] = dict(self.paper)
        d["tolerance"] = self.tolerance
        d["paper_tolerance"] = self.paper_tolerance
        if self.set:
            d["set"] = list(self.set)
        if self.without_slits:
            d["without_slits"] = list(self.without_slits)
        return d

    def paper_agrees(self) -> bool | None:
        """Whether every strain the source gives (``paper``) lies within ``paper_tolerance``
        (relative) of the model's value stated in ``strains``; None if the claim gives none."""
        if not self.paper:
            return None
        model = dict(self.strains)
        return all(abs(model[k] - v) <= self.paper_tolerance * abs(v) for k, v in self.paper)


def _parse_expect(raw: Any, n_slits: int) -> tuple[ClaimSpec, ...]:
    if isinstance(raw, Mapping):   # a single [expect] table
        raw = [raw]
    if not isinstance(raw, list):
        raise SceneError(f"expect = {_fmt(raw)} is not an array of tables: allowed [[expect]] entries with "
                         f"keys {', '.join(ClaimSpec.KEYS)}")
    return tuple(ClaimSpec._parse(c, f"expect[{i}]", n_slits) for i, c in enumerate(raw))


# ---------------------------------------------------------------------------
# Overrides
# ---------------------------------------------------------------------------

def _parse_override_value(text: str) -> Any:
    """A TOML value (``0.03``, ``"left"``, ``true``, ``[1, 2]``); anything else is a bare string."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    if set(parsed) != {"v"}:
        return text
    return parsed["v"]


def _apply_override(data: dict[str, Any], override: Any) -> None:
    if not isinstance(override, str) or "=" not in override:
        raise SceneError(f"override {_fmt(override)} is malformed: allowed \"key=value\", "
                         "e.g. \"model.kappa_theta=0.03\"")
    key, _, text = override.partition("=")
    key, text = key.strip(), text.strip()
    if not text:
        raise SceneError(f"override {_fmt(override)} has no value: allowed \"key=value\", "
                         "the value a TOML value or a bare string")
    parts = re.sub(r"\[(\d+)\]", r".\1", key).split(".")
    if not key or any(not p.strip() for p in parts):
        raise SceneError(f"override {_fmt(override)} has a malformed key {_fmt(key)}: "
                         "allowed a dotted path such as model.slits.0.s")
    parts = [p.strip() for p in parts]
    value = _parse_override_value(text)
    node: Any = data
    here = ""  # the path walked so far, as error messages spell it (model.slits[0])
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = here or "the scene"
        if isinstance(node, dict):
            if not last and part not in node:
                node[part] = {}
            step = _join(here, part)
        elif isinstance(node, list):
            if not part.isdigit():
                raise SceneError(f"override {_fmt(override)}: {where} is an array and {_fmt(part)} "
                                 f"is not an index: allowed 0 .. {len(node) - 1}")
            idx = int(part)
            if idx >= len(node):
                allowed = f"0 .. {len(node) - 1}" if node else "none (the array is empty)"
                raise SceneError(f"override {_fmt(override)}: index {idx} is out of range for "
                                 f"{where} ({len(node)} entries): allowed {allowed}")
            part, step = idx, f"{here}[{idx}]"
        else:
            raise SceneError(f"override {_fmt(override)}: {where} = {_fmt(node)} is not a table "
                             f"or an array, so it has no key {_fmt(part)}")
        if last:
            node[part] = value
        else:
            node, here = node[part], step


def _apply_overrides(data: Mapping[str, Any], overrides: Iterable[str] | str) -> dict[str, Any]:
    out = copy.deepcopy(dict(data))
    if isinstance(overrides, str):
        overrides = (overrides,)
    for override in overrides:
        _apply_override(out, override)
    return out


# ---------------------------------------------------------------------------
# Scene
# ---------------------------------------------------------------------------

_TOP_KEYS = ("name", "description", "model", "protocol", "numerics", "expect", "preset")

#: Named speed/accuracy settings of a beam (the scene's top-level ``preset``): the keys each sets
#: unless the scene sets them itself. Measured on the paper's beam (t = 0.125, right slit z = 0,
#: s = 0.6 and 0.95) against N = 640, 32 strips by ``benchmarks/bench_accuracy.py``; the errors
#: and times are in docs/accuracy.md. The tolerances are the defaults in all three: looser ones
#: (1e-8/1e-7) saved under 0.2 s and lost an event of the full analysis at N = 20 (a slit opening
#: not located, 9 half-branches traced instead of 17). ``fast`` has 6 strips, not 4: with at most
#: 4 unilateral coordinates the full analysis switches deflation on (minutes).
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "fast": {"model": {"segments": 20, "strips": 6},
             "numerics": {"newton_tol": 1e-10, "location_tol": 1e-10}},
    "balanced": {"model": {"segments": 80, "strips": 8},
                 "numerics": {"newton_tol": 1e-10, "location_tol": 1e-10}},
    "accurate": {"model": {"segments": 160, "strips": 32},
                 "numerics": {"newton_tol": 1e-10, "location_tol": 1e-10}},
}
#: The model kinds a preset applies to (its errors were measured on the beam only).
PRESET_KINDS = ("beam",)
PRESET_WHY = "a preset sets a beam's segments, strips and tolerances; its errors are measured on the beam"


def preset_values(name: str) -> dict[str, dict[str, Any]]:
    """The keys preset ``name`` sets: ``{"model": {...}, "numerics": {...}}`` (a copy).

    Raises
    ------
    SceneError
        If ``name`` is not a preset.
    """
    return copy.deepcopy(PRESETS[_choice(name, "preset", tuple(PRESETS))])


def _check_preset(preset: Any, kind: str) -> str | None:
    """``preset`` validated against the presets and the model kind (None: no preset)."""
    if preset is None:
        return None
    name = _choice(preset, "preset", tuple(PRESETS))
    if kind not in PRESET_KINDS:
        raise SceneError(f"preset = {_fmt(name)} is not allowed with model.kind = {_fmt(kind)}: allowed only "
                         f"with model.kind = {_choices_text(PRESET_KINDS)} ({PRESET_WHY}); leave preset out")
    return name


@dataclass(frozen=True)
class Scene:
    """One experiment: a model, a loading protocol and numerical settings.

    Attributes
    ----------
    name
        Short non-empty name (``"truss"``).
    description
        Free text (default empty).
    model
        The model: a :class:`TrussSpec` or a :class:`BeamSpec`.
    protocol
        The loading protocol.
    numerics
        Fields of :class:`~slitcont.settings.ContinuationSettings` other than
        ``p_min``/``p_max`` (only those the scene sets; numbers normalised,
        ``user_params`` a list). Not part of the hash.
    expect
        The claims about the scene (:class:`ClaimSpec`, the ``[[expect]]`` entries) a test
        checks the model against; ``()`` for none. Not part of the hash.
    preset
        The speed/accuracy preset the scene was read with (``"fast"``, ``"balanced"``,
        ``"accurate"``, :data:`PRESETS`; beams only) or ``None``. :meth:`from_dict` applies it:
        it fills ``model.segments``, ``model.strips``, ``numerics.newton_tol`` and
        ``numerics.location_tol`` where the scene does not set them, so ``model`` and
        ``numerics`` already hold its values; a directly constructed scene only records it.

    Notes
    -----
    Construct scenes with :func:`load_scene` or :meth:`Scene.from_dict`; direct
    construction is validated too. ``Scene.from_dict(s.to_dict()) == s``.

    Besides each field's own range, a scene needs ``protocol.eps_min`` at most half the
    model's buckling strain (the model spec's ``buckling_strain()``, if it has one): the
    continuation starts from the straight state at ``eps_min``, which must be stable there.
    What is valid but coarse is reported by :meth:`warnings`.
    """

    name: str
    description: str
    model: ModelSpec
    protocol: Protocol
    numerics: dict[str, Any] = field(default_factory=dict, hash=False)
    expect: tuple[ClaimSpec, ...] = field(default=(), hash=False)
    preset: str | None = None

    def __post_init__(self) -> None:
        _text(self.name, "name", non_empty=True)
        _text(self.description, "description", non_empty=False)
        specs = _spec_classes()
        if not isinstance(self.model, tuple(specs.values())):
            raise SceneError(f"model = {_fmt(self.model)} is not a model spec: allowed one of "
                             f"{', '.join(c.__name__ for c in specs.values())}")
        _check_preset(self.preset, self.model.kind)
        if not isinstance(self.protocol, Protocol):
            raise SceneError(f"protocol = {_fmt(self.protocol)} is not a Protocol: allowed a Protocol")
        object.__setattr__(self, "numerics", _check_numerics(self.numerics, self.protocol, "numerics"))
        _check_start(self.model, self.protocol)
        if not isinstance(self.expect, tuple) or not all(isinstance(c, ClaimSpec) for c in self.expect):
            raise SceneError(f"expect = {_fmt(self.expect)} is not a tuple of ClaimSpec: allowed a tuple of "
                             "ClaimSpec")
        n_slits = len(getattr(self.model, "slits", ()))
        for i, c in enumerate(self.expect):
            if any(k >= n_slits for k in c.without_slits):
                raise SceneError(f"expect[{i}].without_slits = {_fmt(list(c.without_slits))} is out of range: "
                                 f"allowed indices into model.slits ({n_slits} entries)")
            self.claim_scene(i)   # the variant a claim is about must itself be a valid scene

    # -- construction -------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], overrides: Iterable[str] = ()) -> "Scene":
        """Validate a raw scene (as read from TOML) and build it.

        Parameters
        ----------
        data
            The scene as nested dicts and lists (the output of ``tomllib`` or
            of :meth:`to_dict`). It is not modified.
        overrides
            ``"key=value"`` strings applied to ``data`` before validation (see
            :func:`load_scene`).

        Returns
        -------
        Scene

        Raises
        ------
        SceneError
            If an override is malformed or the scene breaks a rule of the format.
        """
        _table(data, "", _TOP_KEYS)
        raw = _apply_overrides(data, overrides)
        _reject_unknown(raw, "", _TOP_KEYS)
        if "name" not in raw:
            raise _missing("name", "a non-empty string")
        name = _text(raw["name"], "name", non_empty=True)
        description = _text(raw.get("description", ""), "description", non_empty=False)

        kinds = registry.kinds()
        if "model" not in raw:
            raise _missing("model", f"a table with kind = {_choices_text(kinds)}")
        mtable = _table(raw["model"], "model", ("kind",))
        if "kind" not in mtable:
            raise _missing("model.kind", _choices_text(kinds))
        kind = _choice(mtable["kind"], "model.kind", kinds)
        preset = _check_preset(raw.get("preset"), kind)
        numerics_raw = raw.get("numerics", {})
        if preset is not None:   # the preset fills what the scene does not set: explicit keys win
            values = PRESETS[preset]
            mtable = {**values["model"], **mtable}
            if isinstance(numerics_raw, Mapping):
                numerics_raw = {**values["numerics"], **numerics_raw}
        model = registry.model_kind(kind).spec_class()._parse(mtable, "model")

        if "protocol" not in raw:
            raise _missing("protocol", "a table with 0 < eps_max < 1")
        protocol = Protocol._parse(raw["protocol"], "protocol")
        numerics = _check_numerics(numerics_raw, protocol, "numerics")
        expect = _parse_expect(raw["expect"], len(getattr(model, "slits", ()))) if "expect" in raw else ()
        return cls(name=name, description=description, model=model, protocol=protocol,
                   numerics=numerics, expect=expect, preset=preset)

    # -- output ---------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The scene as plain, JSON-able dicts and lists (also valid TOML content).

        Defaults are resolved (``kappa_theta``, ``shear`` ...), so the result
        describes the scene completely; ``Scene.from_dict(s.to_dict()) == s``. ``expect`` is
        present only when the scene has claims, ``preset`` only when it has one (the preset's
        values are in ``model`` and ``numerics``, explicit there).
        """
        d = {"name": self.name, "description": self.description,
             "model": self.model.to_dict(), "protocol": self.protocol.to_dict(),
             "numerics": copy.deepcopy(self.numerics)}
        if self.expect:
            d["expect"] = [c.to_dict() for c in self.expect]
        if self.preset is not None:
            d["preset"] = self.preset
        return d

    def claim_scene(self, index: int) -> "Scene":
        """The scene claim ``expect[index]`` is about: its ``set`` overrides applied, then its
        ``without_slits`` removed; without claims of its own.

        Raises
        ------
        SceneError
            If the variant is not a valid scene; the message names ``expect[index]``.
        IndexError
            If there is no such claim.
        """
        claim = self.expect[index]
        data = self.to_dict()
        data.pop("expect", None)
        if not claim.set and not claim.without_slits:
            return Scene.from_dict(data)
        try:
            data = _apply_overrides(data, claim.set)
            if claim.without_slits:
                slits = data.get("model", {}).get("slits", [])
                data["model"]["slits"] = [sl for k, sl in enumerate(slits) if k not in claim.without_slits]
            return Scene.from_dict(data)
        except SceneError as err:
            raise SceneError(f"expect[{index}] (set = {_fmt(list(claim.set))}, without_slits = "
                             f"{_fmt(list(claim.without_slits))}) makes an invalid scene: {err}") from None

    def settings(self, **extra: Any) -> ContinuationSettings:
        """The continuation settings of this scene.

        Parameters
        ----------
        **extra
            Further :class:`~slitcont.settings.ContinuationSettings` fields; they
            take precedence over the scene's (``p_min``/``p_max`` included).

        Returns
        -------
        ContinuationSettings
            The scene's numerics, ``p_min = protocol.eps_min`` and
            ``p_max = protocol.eps_max``, then ``extra``. If ``ds`` is set
            nowhere, its default is clamped into ``[ds_min, ds_max]``.

        Raises
        ------
        SettingsError
            If ``extra`` names an unknown field or makes the settings invalid.
        """
        names = ContinuationSettings.field_names()
        unknown = sorted(set(extra) - set(names))
        if unknown:
            raise SettingsError(f"unknown ContinuationSettings field(s): {unknown}; allowed: {names}")
        merged = {**self.numerics, "p_min": self.protocol.eps_min, "p_max": self.protocol.eps_max,
                  **extra}
        return ContinuationSettings(**_settings_kwargs(merged))

    def warnings(self) -> tuple[str, ...]:
        """What is valid in this scene but too coarse or empty for a trustworthy answer.

        Returns
        -------
        tuple of str
            One message per finding, naming the key: ``model.segments`` below
            :data:`SEGMENTS_ADVISED` (with the expected error in ``eps_b``),
            ``model.strips`` below :data:`STRIPS_ADVISED` for a fibre-law beam with slits,
            ``model.segments`` from :data:`SEGMENTS_SLOW` (with an estimate of the set-up time),
            ``protocol.eps_max`` below the buckling strain (the window holds only the
            straight state). Empty when there is nothing to say. The CLI prints them before
            it computes.
        """
        out = []
        m = self.model
        if isinstance(m, BeamSpec):
            if m.segments < SEGMENTS_ADVISED:
                out.append(f"model.segments = {m.segments} is coarse: eps_b comes out about "
                           f"{100 * 2.78 / m.segments ** 2:.2g} % low (the error falls as 2.8/N^2: "
                           f"0.7 % at N = {SEGMENTS_ADVISED}, 0.05 % at 80); use segments >= "
                           f"{SEGMENTS_ADVISED}")
            if m.segments >= SEGMENTS_SLOW:
                out.append(f"model.segments = {m.segments} is fine but slow to set up: building and compiling "
                           f"the model takes about {SETUP_SECONDS_PER_SEGMENT * m.segments:.0f} s of one core "
                           "(measured 17 s at N = 1000 with one slit; once per structure, cached after), the "
                           "continuation a few seconds more; N = 80 is converged to 0.05 % in eps_b")
            if m.slit_law in ("fibre", "continuum") and m.slits and m.strips < STRIPS_ADVISED:
                out.append(f"model.strips = {m.strips} is coarse: with 2 strips the fibre law's eps_o "
                           "is 4-5 % high (1-2 % with 4, 0.3-0.7 % with the default 8; docs/beam.md); "
                           f"use strips >= {STRIPS_ADVISED}")
        eps_b = _buckling_strain(m)
        if eps_b is not None and self.protocol.eps_max < eps_b:
            out.append(f"protocol.eps_max = {_fmt(self.protocol.eps_max)} is below the buckling strain "
                       f"of the straight {m.kind} ({eps_b:.3g}): the window holds only the straight "
                       "state")
        return tuple(out)

    def build_model(self):
        """Build the scene's mechanical model through the model registry.

        Returns
        -------
        slitcont.model.Model
            For ``kind = "truss"``, ``slitcont.truss.truss_model(ks, lH,
            kappa_alpha, kappa_theta, side)``; for ``kind = "beam"``, a
            :class:`slitcont.beam.BeamModel`; for another registered kind, what
            its builder returns.

        Raises
        ------
        SceneError
            If the model rejects the scene's values (e.g. an indenter that does not
            pre-deflect the beam); the message names the key path.
        """
        return registry.model_kind(self.model.kind).builder()(self.model)


def _buckling_strain(model) -> float | None:
    """The model spec's ``buckling_strain()``, or None if it has none or never buckles."""
    fn = getattr(model, "buckling_strain", None)
    return fn() if callable(fn) else None


def _check_start(model, protocol: Protocol) -> None:
    """``protocol.eps_min`` must leave the straight start stable (:data:`START_FRACTION`)."""
    eps_b = _buckling_strain(model)
    if eps_b is None:
        return
    limit = START_FRACTION * eps_b
    if eps_b <= 0.0 and isinstance(model, TrussSpec):
        raise SceneError(
            f"model.kappa_alpha = {_fmt(model.kappa_alpha)} is out of range for a protocol: allowed "
            "kappa_alpha > 0 (without it the straight truss buckles at eps_b = 0, the rest state "
            "itself, a branch point no continuation can start from; e.g. kappa_alpha = 1e-4 ks "
            "buckles at eps_b = 1e-4)")
    if protocol.eps_min > limit:
        what = f"t = {_num(model.t)}" if isinstance(model, BeamSpec) else \
            f"kappa_alpha/ks = {_num(model.kappa_alpha / model.ks)}"
        raise SceneError(
            f"protocol.eps_min = {_fmt(protocol.eps_min)} is out of range: allowed eps_min <= "
            f"{limit:.3g} (half the buckling strain {eps_b:.3g} of the straight {model.kind} with "
            f"{what}: the continuation starts from the straight state, which is unstable beyond "
            f"it); use protocol.eps_min = {_fmt(_round_down(limit))}")


def load_scene(path: str | Path, overrides: Iterable[str] = ()) -> Scene:
    """Read and validate a scene file.

    Parameters
    ----------
    path
        A TOML scene file (see ``docs/scenes.md``).
    overrides
        ``"key=value"`` strings, as the CLI's ``--set`` gives them, applied to
        the file's content before validation. The key is a dotted path
        (``model.kappa_theta``, ``model.slits.0.s`` or ``model.slits[0].s``,
        ``numerics.ds_max``); missing tables on the way are created, array
        entries must exist. The value is parsed as a TOML value (``0.03`` a
        float, ``true`` a bool, ``"left"`` a string); a value that is not
        valid TOML is taken as a bare string (``left``).

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        If the file is missing or unreadable, is not valid TOML, an override is
        malformed, or the scene breaks a rule of the format. The message starts
        with the file's path.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError(f"{p}: scene file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise SceneError(f"{p}: cannot read the scene file: {err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{p}: invalid TOML: {err}") from None
    try:
        return Scene.from_dict(data, overrides)
    except SceneError as err:
        raise SceneError(f"{p}: {err}") from None
