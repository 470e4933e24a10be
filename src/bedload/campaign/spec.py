"""Campaign files: a base case plus a table of runs (``[[runs]]``) or a Cartesian product (``[product]``).

A campaign file (TOML, see docs/campaigns.md)::

    name = "paper_table2"
    run_name = "r{s_minus_one_index}d{d_mm:g}s{shields_index}"   # optional pattern (Python format)
    base = "../cases/r2d6s2.toml"          # a case file (relative to this file) ... or an inline [base] table

    [execution]                             # optional
    device = "cpu"                          # cpu | cuda
    resources = {}                          # Dask resources per run, e.g. {GPU = 1}

    [product]                               # every combination ...
    s_minus_one = [0.375, 0.75, 1.5]
    diameter = ["3 mm", "6 mm", "12 mm"]
    shields = [0.2, 0.4, 0.6]

    [[runs]]                                # ... or one table per run
    name = "r0d3s1"
    s_minus_one = 0.375
    diameter = "3 mm"
    shields = 0.214

Each run parameter maps onto the case fields as listed in :data:`PARAMETERS`; a dotted key
``"section.field"`` sets any other case field. ``shields`` is a *target*: the Euler-Euler model picks the
water depth that gives it (:func:`bedload.twophase.water_depth_for_shields`) just before the run.
Everything is validated on load; errors are :class:`InputError` with one line naming the file, the run and
the field.
"""

from __future__ import annotations

import itertools
import math
import re
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from bedload.case import Case, case_from_dict, load_case, read_toml
from bedload.errors import InputError
from bedload.units import parse_quantity

NAME_PATTERN = re.compile(r"^[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class Parameter:
    """A campaign parameter: where it goes in the case and how it is read."""

    targets: tuple[str, ...]          # dotted case fields it sets ("" for shields: resolved by the EE model)
    dimension: str | None             # units.parse_quantity dimension, None for a plain number
    kind: type = float
    low: float | None = None          # exclusive lower bound checked here (the case checks the rest)
    high: float | None = None
    doc: str = ""


PARAMETERS: dict[str, Parameter] = {
    "s_minus_one": Parameter(("particles.density",), None, float, 0.0, 20.0,
                             "rho_p/rho_f - 1: particles.density = (1 + value) * fluid.density"),
    "diameter": Parameter(("particles.diameter",), "length", float, 0.0, None, "d -> particles.diameter"),
    "shields": Parameter((), None, float, 0.0, 5.0, "target Shields number: channel.water_depth chosen by "
                         "the EE model before the run"),
    "water_depth": Parameter(("channel.water_depth",), "diameters", float, 0.0, None,
                             "water depth above the bed (d) -> channel.water_depth"),
    "restitution": Parameter(("particles.restitution",), None, float, 0.0, None, "e_n -> particles.restitution"),
    "friction": Parameter(("particles.friction",), None, float, None, None, "mu_p -> particles.friction"),
    "seed": Parameter(("numerics.seed",), None, int, None, None, "-> numerics.seed"),
    "cell_size": Parameter(("channel.cell_length", "channel.cell_width"), "diameters", float, 0.0, None,
                           "square cell (d) -> channel.cell_length and channel.cell_width"),
    "cell_length": Parameter(("channel.cell_length",), "diameters", float, 0.0, None, "-> channel.cell_length"),
    "cell_width": Parameter(("channel.cell_width",), "diameters", float, 0.0, None, "-> channel.cell_width"),
    "mobile_layers": Parameter(("channel.mobile_layers",), None, float, 0.0, None, "-> channel.mobile_layers"),
    "slope": Parameter(("channel.slope",), "angle", float, 0.0, None, "-> channel.slope"),
    "averaging_duration": Parameter(("numerics.averaging_duration",), "time", float, 0.0, None,
                                    "-> numerics.averaging_duration"),
    "max_spinup_duration": Parameter(("numerics.max_spinup_duration",), "time", float, 0.0, None,
                                     "-> numerics.max_spinup_duration"),
    "sample_period": Parameter(("numerics.sample_period",), "time", float, 0.0, None, "-> numerics.sample_period"),
    "checkpoint_period": Parameter(("numerics.checkpoint_period",), "time", float, 0.0, None,
                                   "-> numerics.checkpoint_period"),
    "time_step_fraction": Parameter(("particles.time_step_fraction",), None, float, 0.0, None,
                                    "-> particles.time_step_fraction"),
    "stiffness": Parameter(("particles.stiffness",), "stiffness", float, 0.0, None, "k_n -> particles.stiffness"),
}
"""The named run parameters (see docs/campaigns.md for the table)."""

SECTIONS = ("particles", "fluid", "channel", "numerics", "rheology", "output")


# --- the file --------------------------------------------------------------------------------------------
class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Execution(_Model):
    device: Literal["cpu", "cuda"] = Field("cpu", description="device of every run")
    resources: dict[str, float] = Field(default_factory=dict, description="Dask resources each run needs, "
                                        "e.g. {GPU = 1}")
    targeting_rtol: float = Field(0.005, gt=0, le=0.2, description="relative tolerance of the EE Shields targeting")
    shields_control: bool = Field(True, description="runs with a Shields target move their own free surface "
                                  "during the spin-up until they hold it (channel.shields; the EE depth is the "
                                  "first guess); false: the EE depth is imposed, corrected once after a miss")
    shields_tolerance: float = Field(0.05, gt=0, le=1.0, description="without shields_control: relative miss of the "
                                     "reached Shields number beyond which a run's water depth is corrected once")
    depth_correction: bool = Field(True, description="without shields_control: correct the water depth once when "
                                   "the reached Shields number misses its target by more than shields_tolerance")

    @field_validator("resources")
    @classmethod
    def _positive(cls, value):
        for key, amount in value.items():
            if not amount > 0:
                raise ValueError(f"resource {key!r} must be > 0 (got {amount})")
        return value


class CampaignFile(_Model):
    name: str = Field("campaign", min_length=1, max_length=200, pattern=NAME_PATTERN.pattern)
    description: str = ""
    base: str | dict[str, Any] = Field(default_factory=dict, description="case file path or inline case table")
    run_name: str | None = Field(None, min_length=1, description="run-name pattern (Python format string)")
    execution: Execution = Execution()
    product: dict[str, list[Any]] | None = None
    runs: list[dict[str, Any]] | None = None


def _one_line_error(error: ValidationError, source: str) -> str:
    first = error.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "(top level)"
    if first["type"] == "extra_forbidden":
        known = {"": ", ".join(CampaignFile.model_fields), "execution": ", ".join(Execution.model_fields)}
        parent = ".".join(str(p) for p in first["loc"][:-1])
        return f"{source}: unknown key '{where}' (known keys here: {known.get(parent, '')})"
    message = first["msg"].removeprefix("Value error, ")
    got = first.get("input")
    got_text = f" (got {got!r})" if got is not None and not isinstance(got, (dict, list)) else ""
    return f"{source}: {where}: {message}{got_text}"


# --- runs -------------------------------------------------------------------------------------------------
@dataclass
class RunSpec:
    """One run of a campaign: its name, its parameters (as written, SI values) and its case.

    ``case`` has every parameter applied except ``shields`` (the water depth for a target Shields number is
    chosen by the EE model when the run starts)."""

    name: str
    index: int
    parameters: dict[str, Any]
    case: Case
    shields_target: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "index": self.index, "parameters": dict(self.parameters),
                "shields_target": self.shields_target, "case": self.case.to_toml()}


@dataclass
class Campaign:
    name: str
    description: str
    source: Path | None
    base: Case
    runs: list[RunSpec]
    device: str = "cpu"
    resources: dict[str, float] = field(default_factory=dict)
    targeting_rtol: float = 0.005
    shields_tolerance: float = 0.05
    depth_correction: bool = True
    shields_control: bool = True

    @property
    def correction_tolerance(self) -> float | None:
        """The miss beyond which a finished run is made again at a corrected depth (None: never; with
        shields_control the runs hold their target themselves)."""
        return self.shields_tolerance if (self.depth_correction and not self.shields_control) else None

    def run(self, name: str) -> RunSpec:
        return next(r for r in self.runs if r.name == name)

    @property
    def parameter_names(self) -> list[str]:
        names: list[str] = []
        for r in self.runs:
            for k in r.parameters:
                if k not in names:
                    names.append(k)
        return names


def _convert(key: str, value: Any, where: str) -> Any:
    """A parameter value in SI (or the plain value for dotted keys)."""
    if "." in key:
        section, _, fld = key.partition(".")
        if section not in SECTIONS or not fld or "." in fld:
            raise InputError(f"{where}: unknown parameter '{key}' (dotted keys are 'section.field' with a section "
                             f"among {', '.join(SECTIONS)})")
        if isinstance(value, (dict, list)):
            raise InputError(f"{where}: {key}: expected a single value (got {value!r})")
        return value
    if key not in PARAMETERS:
        raise InputError(f"{where}: unknown parameter '{key}' (known: {', '.join(PARAMETERS)}, or a dotted "
                         "'section.field' of the case)")
    p = PARAMETERS[key]
    try:
        if isinstance(value, bool) or isinstance(value, (dict, list)):
            raise ValueError("expected a number" + (" or a string 'value unit'" if p.dimension else ""))
        if p.kind is int:
            if not isinstance(value, int):
                raise ValueError("expected an integer")
            out: Any = int(value)
        elif p.dimension:
            out = parse_quantity(value, p.dimension)
        else:
            if not isinstance(value, (int, float)):
                raise ValueError("expected a number")
            out = float(value)
    except ValueError as error:
        raise InputError(f"{where}: {key}: {error} (got {value!r})") from None
    if isinstance(out, float) and not math.isfinite(out):
        raise InputError(f"{where}: {key}: must be finite (got {value!r})")
    if p.low is not None and not out > p.low:
        raise InputError(f"{where}: {key}: must be > {p.low} (got {value!r})")
    if p.high is not None and not out <= p.high:
        raise InputError(f"{where}: {key}: must be <= {p.high} (got {value!r})")
    return out


def apply_parameters(base: Case, parameters: dict[str, Any], name: str, where: str) -> Case:
    """The base case with the run's parameters applied (everything but the Shields target)."""
    data = base.to_dict()
    data["name"] = name
    for key, value in parameters.items():
        if key == "s_minus_one":
            continue
        if "." in key:
            section, _, fld = key.partition(".")
            data.setdefault(section, {})[fld] = value
            continue
        for target in PARAMETERS[key].targets:
            section, _, fld = target.partition(".")
            data.setdefault(section, {})[fld] = value
    if "s_minus_one" in parameters:          # after the fluid density is known
        rho_f = float(parse_quantity(data.get("fluid", {}).get("density", 1000.0), "density"))
        data.setdefault("particles", {})["density"] = (1.0 + parameters["s_minus_one"]) * rho_f
    return case_from_dict(data, source=where)


def _format_name(pattern: str, values: dict[str, Any], where: str) -> str:
    try:
        name = pattern.format(**values)
    except (KeyError, IndexError) as error:
        fields = [f for _, f, _, _ in string.Formatter().parse(pattern) if f]
        raise InputError(f"{where}: run_name '{pattern}': unknown field {error} (fields here: "
                         f"{', '.join(sorted(values))}; pattern uses {', '.join(fields)})") from None
    except (ValueError, TypeError) as error:
        raise InputError(f"{where}: run_name '{pattern}': {error}") from None
    return name


def _name_values(index: int, parameters: dict[str, Any], indices: dict[str, int], case: Case) -> dict[str, Any]:
    values: dict[str, Any] = {"index": index, "d_mm": case.d * 1e3,
                              "s1": case.particles.density / case.fluid.density - 1.0}
    for key, value in parameters.items():
        values[key.replace(".", "_")] = value
    for key, i in indices.items():
        values[key.replace(".", "_") + "_index"] = i
    return values


def parse_campaign(data: dict[str, Any], source: str = "campaign", root: Path | None = None) -> Campaign:
    """Validate a campaign dictionary (as read from TOML); relative base paths are taken from ``root``."""
    try:
        spec = CampaignFile.model_validate(data)
    except ValidationError as error:
        raise InputError(_one_line_error(error, source)) from None
    if (spec.product is None) == (spec.runs is None):
        raise InputError(f"{source}: give either a [product] table or [[runs]] tables (exactly one of them)")

    if isinstance(spec.base, str):
        path = Path(spec.base)
        if not path.is_absolute() and root is not None:
            path = root / path
        if not path.is_file():
            raise InputError(f"{source}: base: case file '{path}' does not exist")
        base = load_case(path)
    else:
        base = case_from_dict(dict(spec.base), source=f"{source}: base")

    combos: list[tuple[dict[str, Any], dict[str, int], str | None]] = []
    if spec.product is not None:
        if not spec.product:
            raise InputError(f"{source}: product: empty (give at least one parameter with a list of values)")
        keys = list(spec.product)
        lists = []
        for key in keys:
            values = spec.product[key]
            if not values:
                raise InputError(f"{source}: product.{key}: empty list of values")
            lists.append([_convert(key, v, f"{source}: product") for v in values])
        for idx in itertools.product(*[range(len(v)) for v in lists]):
            params = {k: lists[j][i] for j, (k, i) in enumerate(zip(keys, idx))}
            combos.append((params, dict(zip(keys, idx)), None))
    else:
        if not spec.runs:
            raise InputError(f"{source}: runs: empty (give at least one [[runs]] table)")
        for i, raw in enumerate(spec.runs):
            where = f"{source}: runs[{i}]"
            raw = dict(raw)
            name = raw.pop("name", None)
            if name is not None and not isinstance(name, str):
                raise InputError(f"{where}: name: expected a string (got {name!r})")
            params = {k: _convert(k, v, where) for k, v in raw.items()}
            combos.append((params, {}, name))

    runs: list[RunSpec] = []
    seen: dict[str, int] = {}
    for index, (params, indices, explicit) in enumerate(combos):
        where = f"{source}: run {index}"
        if "shields" in params and ("water_depth" in params or "channel.water_depth" in params):
            raise InputError(f"{where}: give either shields (a target) or water_depth, not both")
        case = apply_parameters(base, params, explicit or "run", where)
        if explicit is None:
            pattern = spec.run_name or "run{index:03d}"
            name = _format_name(pattern, _name_values(index, params, indices, case), where)
        else:
            name = explicit
        if not NAME_PATTERN.match(name) or len(name) > 200:
            raise InputError(f"{where}: run name '{name}' may only hold letters, digits, '_', '.' and '-'")
        if name in seen:
            raise InputError(f"{where}: run name '{name}' is used twice (runs {seen[name]} and {index}); "
                             "make run_name include every varied parameter")
        seen[name] = index
        case = case.model_copy(update={"name": name})
        runs.append(RunSpec(name=name, index=index, parameters=params, case=case,
                            shields_target=params.get("shields")))
    return Campaign(name=spec.name, description=spec.description, source=None, base=base, runs=runs,
                    device=spec.execution.device, resources=dict(spec.execution.resources),
                    targeting_rtol=spec.execution.targeting_rtol,
                    shields_tolerance=spec.execution.shields_tolerance,
                    depth_correction=spec.execution.depth_correction,
                    shields_control=spec.execution.shields_control)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file; raises :class:`InputError` with a one-line message."""
    path = Path(path)
    campaign = parse_campaign(read_toml(path, "campaign"), source=str(path), root=path.parent)
    campaign.source = path
    return campaign


__all__ = ["PARAMETERS", "Parameter", "RunSpec", "Campaign", "parse_campaign", "load_campaign", "apply_parameters"]
