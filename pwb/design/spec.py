"""Sweep specs: which rig fields a search varies, how, and against what objective.

Stage: design, inputs. A spec is a TOML file (see ``docs/design.md``)::

    base = "../scenes/rigs/reference.toml"   # relative to the spec
    method = "tpe"                            # grid, random or tpe
    trials = 60
    seed = 13
    batch = 4                                 # trials run together

    [evaluate]                                # the object set and poses of every trial
    objects = ["cone", "cylinder"]
    poses = 3
    seed = 2002
    samples = 5000
    coverage_height = 0.30

    [objective]
    minimise = "floor_mean_pct"

    [constraints]
    lights_max = 7
    coverage_min_pct = "base"                 # a number, or the base rig's own coverage

    [space]                                   # range {min, max[, step]}, list, or fixed value
    lights = 7
    "ring2.count" = { min = 0, max = 4 }
    "ceiling_lights.radius" = { min = 0.8, max = 1.8 }

    [confirm]                                 # the best layouts, rendered, on unseen poses
    top = 2
    poses = 2
    seed = 4242
    render = true

Every unknown key, empty range or impossible constraint is refused with
:class:`~pwb.errors.ConfigError` naming the field.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from pwb.design.objects import DEFAULT_OBJECTS, check_names
from pwb.errors import ConfigError

METHODS = ("grid", "random", "tpe")
OBJECTIVES = ("floor_mean_pct", "floor_rms_pct", "floor_max_pct", "floor_mean_pct_diag",
              "cap_mm")
TOP_KEYS = {"name", "base", "method", "trials", "seed", "batch", "evaluate", "objective",
            "constraints", "space", "confirm"}
EVALUATE_KEYS = {"objects", "poses", "seed", "samples", "coverage_height", "coverage_radius"}
CONSTRAINT_KEYS = {"lights_max", "lights_min", "coverage_min_pct", "reconstructed_min_pct",
                   "pointing_min_pct"}
CONFIRM_KEYS = {"top", "poses", "seed", "render", "samples"}
#: Space fields: ring 1 (the base rig's ring), ring 2 (added lights), lamps overhead, the
#: total, single lights, the cameras.
SPACE_PATTERNS = (
    r"lights", r"ceiling_lights\.(count|radius|height|start_angle)",
    r"ring2\.(count|radius|height|start_angle)", r"overhead(\.height)?",
    r"light\.\d+\.(x|y|z)", r"under_camera\.resolution",
    r"side_camera\.(position|target)(\.(x|y|z))?", r"side_camera\.fov_x",
)
INT_FIELDS = re.compile(r"^(lights|ceiling_lights\.count|ring2\.count|overhead)$")
#: Lights must hang above the hull's slab (``Reconstruction.max_height_m``) with room.
MIN_LIGHT_HEIGHT_M = 1.05


@dataclass(frozen=True)
class Dim:
    """One searched field: a range (``lo``, ``hi``, optional ``step``) or ``choices``."""

    name: str
    lo: float | None = None
    hi: float | None = None
    step: float | None = None
    steps: int | None = None
    choices: tuple | None = None
    integer: bool = False

    @property
    def fixed(self) -> bool:
        return self.choices is not None and len(self.choices) == 1

    def grid(self) -> list:
        if self.choices is not None:
            return list(self.choices)
        if self.step:
            n = int(math.floor((self.hi - self.lo) / self.step + 1e-9)) + 1
            vals = [self.lo + i * self.step for i in range(n)]
        else:
            n = self.steps or 3
            vals = [self.lo + (self.hi - self.lo) * i / max(n - 1, 1) for i in range(n)]
        return [int(round(v)) for v in vals] if self.integer else [float(v) for v in vals]

    def value_range(self) -> tuple[float, float]:
        """Smallest and largest numeric value (for the light-count bounds)."""
        if self.choices is not None:
            return min(self.choices), max(self.choices)
        return self.lo, self.hi


@dataclass(frozen=True)
class SweepSpec:
    path: Path
    name: str
    base: Path
    method: str
    trials: int
    seed: int
    batch: int
    objects: tuple[str, ...]
    poses: int
    eval_seed: int
    samples: int
    coverage_height: float
    coverage_radius: float
    objective: str
    constraints: dict
    dims: tuple[Dim, ...]
    confirm: dict = field(default_factory=dict)

    def dim(self, name: str) -> Dim | None:
        return next((d for d in self.dims if d.name == name), None)


def _err(path, where, problem, fix):
    return ConfigError(path, where, problem, fix)


def _check_keys(path, table: dict, known: set, where: str) -> None:
    for k in table:
        if k not in known:
            raise _err(path, f"{where}{k}" if where else k, "is not a known field",
                       "use one of: " + ", ".join(sorted(known)))


def _num(path, where, v, *, integer=False, lo=None, hi=None):
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _err(path, where, f"must be a number, got {v!r}", "write a plain number")
    if integer and v != int(v):
        raise _err(path, where, f"must be a whole number, got {v}", "write e.g. 7")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise _err(path, where, f"must lie in [{lo}, {hi}], got {v}",
                   f"choose a value between {lo} and {hi}")
    return int(v) if integer else float(v)


def _dim(path, name: str, v) -> Dim:
    where = f"space.{name}"
    if not any(re.fullmatch(p, name) for p in SPACE_PATTERNS):
        raise _err(path, where, "is not a field a sweep can vary",
                   "use lights, ceiling_lights.{count,radius,height,start_angle}, "
                   "ring2.{count,radius,height,start_angle}, overhead, overhead.height, "
                   "light.K.{x,y,z}, under_camera.resolution, side_camera.position[.x|.y|.z], "
                   "side_camera.target[.x|.y|.z], side_camera.fov_x")
    integer = bool(INT_FIELDS.match(name))
    if isinstance(v, dict):
        _check_keys(path, v, {"min", "max", "step", "steps"}, f"{where}.")
        if "min" not in v or "max" not in v:
            raise _err(path, where, "a range needs min and max", "write { min = 1, max = 2 }")
        lo = _num(path, f"{where}.min", v["min"], integer=integer)
        hi = _num(path, f"{where}.max", v["max"], integer=integer)
        if hi < lo:
            raise _err(path, where, f"is an empty range (min {lo} > max {hi})",
                       "give min <= max")
        step = _num(path, f"{where}.step", v["step"], lo=1e-9) if "step" in v else None
        steps = _num(path, f"{where}.steps", v["steps"], integer=True, lo=1) \
            if "steps" in v else None
        if hi == lo:
            return Dim(name, choices=(lo,), integer=integer)
        return Dim(name, lo, hi, step, steps, integer=integer)
    if isinstance(v, list):
        if not v:
            raise _err(path, where, "is an empty list of choices", "list at least one value")
        return Dim(name, choices=tuple(tuple(x) if isinstance(x, list) else x for x in v),
                   integer=integer)
    return Dim(name, choices=(v,), integer=integer)


def light_count_bounds(dims: tuple[Dim, ...], base_count: int) -> tuple[int, int]:
    """The fewest and most lights the space can produce."""
    by = {d.name: d for d in dims}

    def rng(name, default):
        d = by.get(name)
        return (default, default) if d is None else tuple(int(x) for x in d.value_range())

    if "lights" in by:
        return rng("lights", base_count)
    c1 = rng("ceiling_lights.count", base_count)
    c2 = rng("ring2.count", 0)
    o = rng("overhead", 0)
    return c1[0] + c2[0] + o[0], c1[1] + c2[1] + o[1]


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec.

    Raises
    ------
    ConfigError
        Unknown field, empty range, bad value or a constraint no layout of the space can
        meet; the message names the field.
    """
    from pwb.design.rigfile import read_flat

    path = Path(path)
    if not path.is_file():
        raise _err(path, "<file>", "does not exist", "pass a sweep spec such as "
                   "scenes/design/best7_sweep.toml")
    try:
        d = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise _err(path, "<syntax>", f"is not valid TOML ({e})", "fix the syntax") from None
    _check_keys(path, d, TOP_KEYS, "")
    base = (path.parent / str(d.get("base", "../rigs/reference.toml"))).resolve()
    base_flat = read_flat(base)
    method = d.get("method", "tpe")
    if method not in METHODS:
        raise _err(path, "method", f"is {method!r}", "use one of: " + ", ".join(METHODS))
    ev = d.get("evaluate", {})
    _check_keys(path, ev, EVALUATE_KEYS, "evaluate.")
    try:
        objects = check_names(ev.get("objects", DEFAULT_OBJECTS))
    except ConfigError as e:
        raise _err(path, "evaluate.objects", str(e), "use library object names") from None
    obj = d.get("objective", {})
    _check_keys(path, obj, {"minimise"}, "objective.")
    objective = obj.get("minimise", "floor_mean_pct")
    if objective not in OBJECTIVES:
        raise _err(path, "objective.minimise", f"is {objective!r}",
                   "use one of: " + ", ".join(OBJECTIVES))
    space = d.get("space", {})
    if not isinstance(space, dict) or not space:
        raise _err(path, "space", "names no field to vary", "add e.g. "
                   "\"ceiling_lights.radius\" = { min = 0.8, max = 1.6 }")
    dims = tuple(_dim(path, k, v) for k, v in space.items())
    for dm in dims:
        if dm.name.endswith("height") or dm.name == "overhead.height" or \
                re.fullmatch(r"light\.\d+\.z", dm.name):
            lo, _hi = dm.value_range()
            if lo < MIN_LIGHT_HEIGHT_M:
                raise _err(path, f"space.{dm.name}", f"reaches down to {lo} m",
                           f"lights must hang above the hull's 1 m slab: keep heights >= "
                           f"{MIN_LIGHT_HEIGHT_M} m")
    con = d.get("constraints", {})
    _check_keys(path, con, CONSTRAINT_KEYS, "constraints.")
    base_cl = base_flat.get("ceiling_lights", {})
    base_count = len(base_cl["positions"]) if "positions" in base_cl else \
        int(base_cl.get("count", 7))
    lo_n, hi_n = light_count_bounds(dims, base_count)
    constraints = {}
    for k, v in con.items():
        if k in ("coverage_min_pct", "reconstructed_min_pct", "pointing_min_pct") and \
                v == "base":
            constraints[k] = "base"
            continue
        if k in ("lights_max", "lights_min"):
            constraints[k] = _num(path, f"constraints.{k}", v, integer=True, lo=1)
        else:
            constraints[k] = _num(path, f"constraints.{k}", v, lo=0.0, hi=100.0)
    if constraints.get("lights_max", 10**9) < constraints.get("lights_min", 0):
        raise _err(path, "constraints.lights_max", "is below constraints.lights_min",
                   "give lights_min <= lights_max")
    if constraints.get("lights_max", 10**9) < lo_n:
        raise _err(path, "constraints.lights_max",
                   f"is {constraints['lights_max']} but every layout of the space has at "
                   f"least {lo_n} lights (an impossible constraint)",
                   "widen the space's light counts or raise lights_max")
    if constraints.get("lights_min", 0) > hi_n:
        raise _err(path, "constraints.lights_min",
                   f"is {constraints['lights_min']} but no layout of the space has more than "
                   f"{hi_n} lights (an impossible constraint)",
                   "widen the space's light counts or lower lights_min")
    cf = d.get("confirm", {})
    _check_keys(path, cf, CONFIRM_KEYS, "confirm.")
    trials = _num(path, "trials", d.get("trials", 20), integer=True, lo=1)
    return SweepSpec(
        path=path, name=str(d.get("name", path.stem)), base=base, method=method,
        trials=trials, seed=_num(path, "seed", d.get("seed", 0), integer=True),
        batch=_num(path, "batch", d.get("batch", 4), integer=True, lo=1),
        objects=objects,
        poses=_num(path, "evaluate.poses", ev.get("poses", 3), integer=True, lo=1),
        eval_seed=_num(path, "evaluate.seed", ev.get("seed", 2002), integer=True),
        samples=_num(path, "evaluate.samples", ev.get("samples", 5000), integer=True,
                     lo=100),
        coverage_height=_num(path, "evaluate.coverage_height",
                             ev.get("coverage_height", 0.30), lo=0.0, hi=1.0),
        coverage_radius=_num(path, "evaluate.coverage_radius",
                             ev.get("coverage_radius", 0.02), lo=0.0, hi=0.5),
        objective=objective, constraints=constraints, dims=dims,
        confirm={"top": int(cf.get("top", 2)), "poses": int(cf.get("poses", 2)),
                 "seed": int(cf.get("seed", 4242)), "render": bool(cf.get("render", True)),
                 "samples": int(cf.get("samples", 20000))})
