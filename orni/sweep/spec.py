"""Sweep specs (``config/sweeps/*.yaml``): parse, validate, sample, and resolve each sample to a RunSpec.

    from orni.sweep.spec import load_sweep
    sw = load_sweep("config/sweeps/cma_tail_grid.yaml")     # ConfigError (one line, naming the key)
    table = sw.samples()                                     # {"sample": [...], "draw": [...], "seed": [...], <param>: [...]}
    spec = sw.resolve(sw.sample_values(table, 0))            # orni.runspec.RunSpec of sample 0

A spec::

    name: cma_tail_grid                 # optional; default: the file name
    description: "..."                  # optional
    base: default                       # scenario name (config/scenarios/<name>.yaml) or path (relative to this file)
    seed: 14                            # integer >= 0; required when a parameter is random
    samples: 1000                       # random draws; required when a parameter is random
    set:                                # fixed values for every sample (any path, see below)
      scenario.failures: [{t_s: 0.0, cm_alpha_scale: 1.0, tail_effectiveness: 1.0}]
    parameters:                         # column name -> what to vary
      cm_alpha_scale:
        path: scenario.failures[0].cm_alpha_scale
        grid: {min: -1.5, max: 1.5, n: 20}
      mass_scale:
        path: [aircraft.mass.body_lbm, aircraft.mass.wing_lbm]   # one value applied to each path
        op: scale                       # set (default) | scale (x the base value) | add (+ the base value)
        uniform: {min: 0.9, max: 1.1}

Paths: ``scenario.<key>`` is a key of the scenario file (``scenario.pilot.amplitude_radps``,
``scenario.controller.mode``, ``scenario.failures[0].tail_effectiveness``); ``aircraft.<key>`` a key of
``config/slowhawk.yaml`` in its own units (``aircraft.mass.body_lbm``, ``aircraft.mass.body_inertia[1]``);
``controller.<key>`` a key of ``config/control_<mode>.yaml`` (``controller.adaptive_bias.learning_rate``).
A controller key under ``pi.`` / ``pd.`` applies only to the samples of that mode.  Every path is checked
against the real files when the spec is loaded: an unknown key, a bad value or a value out of range
stops it with one line naming the parameter and the key.

Values (one :class:`Sampling` class per kind, :data:`SAMPLINGS`): ``values: [...]`` (a list),
``grid: {min, max, n}`` (n evenly spaced, ends included),
``uniform: {min, max}``, ``normal: {mean, std[, min, max]}`` (truncated to [min, max] when given),
``lhs: {min, max}`` (one Latin-hypercube design over every ``lhs`` parameter).  ``values`` and ``grid``
are crossed (full factorial); the random ones are drawn ``samples`` times, and every draw is crossed
with every grid point (common random numbers: ABC off and on see the same draws).

Determinism: row ``i = g * n_draws + r`` (grid point g, draw r).  Draw r has the seed
``splitmix64(splitmix64(seed) ^ r)`` (column ``seed``); its uniform and normal values are a pure
function of that seed and the parameter's position, and the Latin-hypercube strata come from the
sweep seed.  The same spec and seed therefore always give the same samples, on any number of
workers and in any chunking.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orni.runspec import RunSpec, resolve_run
from orni_sim.scenario import parse_scenario, resolve_scenario_path
from orni_control.core.registry import names as controller_names
from orni_control.core.specs import controller_mapping
from orni_sim.base.configio import Validator, deep_merge, load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import aircraft_file, config_dir, config_file
from orni_sim.model.aircraft import Aircraft, aircraft_from_mapping

ROOTS = ("scenario", "aircraft", "controller")
OPS = ("set", "scale", "add")
#: columns every result table has; a parameter may not take these names
RESERVED = ("sample", "draw", "seed", "controller_mode", "abc", "sim_time_s")
MAX_SAMPLES = 50_000_000

_PATH_RE = re.compile(r"^(scenario|aircraft|controller)((?:\.[A-Za-z_][A-Za-z0-9_]*|\[\d+\])+)$")
_TOKEN_RE = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MASK = (1 << 64) - 1


def sweep_dir() -> Path:
    return config_dir() / "sweeps"


# ---------------------------------------------------------------------------------------------
# paths
def parse_path(path: Any, where: str) -> tuple:
    """``"scenario.failures[0].t_s"`` -> ("scenario", ("failures", 0, "t_s")); ConfigError naming ``where``."""
    if not isinstance(path, str):
        raise ConfigError(f"{where}: must be a path string such as scenario.pilot.amplitude_radps, got {path!r}")
    m = _PATH_RE.match(path)
    if not m:
        root = path.split(".", 1)[0].split("[", 1)[0]
        if root not in ROOTS:
            raise ConfigError(f"{where}: {path!r}: must start with one of {', '.join(r + '.' for r in ROOTS)}")
        raise ConfigError(f"{where}: {path!r}: not a path of the form {root}.key.key[index]")
    parts = tuple(a if a else int(b) for a, b in _TOKEN_RE.findall(m.group(2)))
    return m.group(1), parts


def _get(node: Any, parts: tuple, default: Any = None) -> Any:
    for p in parts:
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                return default
        elif not isinstance(node, dict) or p not in node:
            return default
        node = node[p]
    return node


def assign(node: dict, parts: tuple, value: Any, op: str, where: str) -> None:
    """Set ``node[parts...]`` (op set), or multiply / add the value there (op scale / add; a list of
    numbers is scaled element by element).  Missing mappings are created; a list index must exist."""
    for i, p in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                raise ConfigError(f"{where}: [{p}]: no such list entry in the base")
            node = node[p]
            continue
        if not isinstance(node, dict):
            raise ConfigError(f"{where}: {p!r}: the base has no mapping here")
        if p not in node or node[p] is None:
            if isinstance(nxt, int):
                raise ConfigError(f"{where}: {p!r}: no such list in the base")
            node[p] = {}
        node = node[p]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise ConfigError(f"{where}: [{last}]: no such list entry in the base")
    elif not isinstance(node, dict):
        raise ConfigError(f"{where}: {last!r}: the base has no mapping here")
    if op == "set":
        node[last] = copy.deepcopy(value)
        return
    cur = node[last] if (isinstance(last, int) or last in node) else None
    if cur is None:
        raise ConfigError(f"{where}: op {op}: the base has no value here (unknown key?)")
    node[last] = apply_op(cur, value, op, where)


def apply_op(cur: Any, value: Any, op: str, where: str) -> Any:
    """``cur`` scaled by / plus ``value`` (element by element for a list of numbers)."""
    def one(x):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ConfigError(f"{where}: op {op} needs a number in the base, got {x!r}")
        return x * value if op == "scale" else x + value

    return [one(x) for x in cur] if isinstance(cur, list) else one(cur)


# ---------------------------------------------------------------------------------------------
# counter-based random numbers (vectorised, chunk- and worker-independent)
def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64 of a uint64 array (wraps modulo 2**64)."""
    x = np.asarray(x, dtype=np.uint64)
    with np.errstate(over="ignore"):
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def draw_seeds(seed: int, n: int) -> np.ndarray:
    """The seed of each draw r = 0..n-1 (int64, >= 0)."""
    base = _mix(np.array([seed & _MASK], dtype=np.uint64))[0]
    return (_mix(np.arange(n, dtype=np.uint64) ^ base) >> np.uint64(1)).astype(np.int64)


def _uniform01(seeds: np.ndarray, stream: int) -> np.ndarray:
    """U[0, 1) for each seed, stream ``stream`` (parameter position x 1024 + attempt)."""
    k = _mix(np.array([stream + 1], dtype=np.uint64))[0]
    return (_mix(seeds.astype(np.uint64) ^ k) >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))


def _norm_cdf(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


# ---------------------------------------------------------------------------------------------
# sampling kinds: one class each (the key of a parameter's spec names it: KINDS)
@dataclass(frozen=True)
class Sampling:
    """How one parameter's values are given or drawn; ``args`` are its numbers as the spec states them.

    A grid kind (``random`` False) has :meth:`points`, crossed with the other grid parameters; a random
    kind has :meth:`draw`, one value per draw."""
    args: dict
    name = ""                    # the spec key (values | grid | uniform | normal | lhs)
    random = False

    @classmethod
    def parse(cls, v: Validator, kk: str, source: str) -> "Sampling":
        """Read and check the spec's ``kk`` (``parameters.<name>.<kind>``); ConfigError naming the key."""
        raise NotImplementedError

    def numbers(self) -> list:
        """Values an op other than ``set`` must find numeric."""
        return [0.0]

    def describe(self) -> str:
        raise NotImplementedError

    def probes(self, column: np.ndarray) -> list:
        """The values ``validate`` resolves (``column``: this parameter's values in the probe table)."""
        return [float(np.min(column)), float(np.max(column))]

    # grid kinds
    def points(self) -> list:
        raise NotImplementedError

    @property
    def size(self) -> int:
        return len(self.points())

    # random kinds
    def draw(self, sw: "Sweep", p: "Parameter", seeds: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The values of draws ``r`` (their seeds ``seeds``)."""
        raise NotImplementedError


def _min_max(v: Validator, kk: str, source: str) -> dict:
    args = {"min": _num(v, f"{kk}.min"), "max": _num(v, f"{kk}.max")}
    if not args["max"] > args["min"]:
        raise ConfigError(f"{source}: '{kk}.max': must be > {kk}.min")
    return args


class Values(Sampling):
    """``values: [...]``: the listed values (numbers, true/false or strings), crossed."""
    name = "values"

    @classmethod
    def parse(cls, v, kk, source):
        vals = v.raw(kk)
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"{source}: '{kk}': must be a non-empty list")
        for j, x in enumerate(vals):
            if not isinstance(x, (bool, int, float, str)):
                raise ConfigError(f"{source}: '{kk}[{j}]': must be a number, true/false or a string, got {x!r}")
            if isinstance(x, float) and not math.isfinite(x):
                raise ConfigError(f"{source}: '{kk}[{j}]': must be finite, got {x!r}")
        if len({json.dumps(x) for x in vals}) != len(vals):
            raise ConfigError(f"{source}: '{kk}': a value is listed twice")
        return cls({"values": list(vals)})

    def numbers(self):
        return self.args["values"]

    def describe(self):
        return f"values {self.args['values']}"

    def probes(self, column):
        return list(self.args["values"])

    def points(self):
        return list(self.args["values"])


class Grid(Sampling):
    """``grid: {min, max, n}``: n evenly spaced values, ends included, crossed."""
    name = "grid"

    @classmethod
    def parse(cls, v, kk, source):
        v.mapping(kk)
        args = {"min": _num(v, f"{kk}.min"), "max": _num(v, f"{kk}.max"), "n": v.integer(f"{kk}.n", min=1, max=1_000_000)}
        if args["n"] > 1 and not args["max"] > args["min"]:
            raise ConfigError(f"{source}: '{kk}.max': must be > {kk}.min")
        return cls(args)

    def describe(self):
        a = self.args
        return f"grid {a['min']:g} .. {a['max']:g}, {a['n']} points"

    def probes(self, column):
        return [self.args["min"], self.args["max"]]

    def points(self):
        a = self.args
        return [float(x) for x in np.linspace(a["min"], a["max"], int(a["n"]))]

    @property
    def size(self):
        return int(self.args["n"])


class Uniform(Sampling):
    """``uniform: {min, max}``: one value per draw, U[min, max)."""
    name = "uniform"
    title = "uniform"
    random = True

    @classmethod
    def parse(cls, v, kk, source):
        v.mapping(kk)
        return cls(_min_max(v, kk, source))

    def describe(self):
        return f"{self.title} {self.args['min']:g} .. {self.args['max']:g}"

    def draw(self, sw, p, seeds, r):
        a = self.args
        u = _uniform01(seeds, p.index * 1024)
        return a["min"] + u * (a["max"] - a["min"])


class Normal(Sampling):
    """``normal: {mean, std[, min, max]}``: one value per draw, truncated to [min, max] by redrawing."""
    name = "normal"
    random = True

    @classmethod
    def parse(cls, v, kk, source):
        v.mapping(kk)
        args = {"mean": _num(v, f"{kk}.mean"), "std": _num(v, f"{kk}.std", min=0.0, exclusive_min=True)}
        for b in ("min", "max"):
            if v.has(f"{kk}.{b}"):
                args[b] = _num(v, f"{kk}.{b}")
        lo, hi = args.get("min", -math.inf), args.get("max", math.inf)
        if not hi > lo:
            raise ConfigError(f"{source}: '{kk}.max': must be > {kk}.min")
        mass = _norm_cdf((hi - args["mean"]) / args["std"]) - _norm_cdf((lo - args["mean"]) / args["std"])
        if mass < 1e-3:
            raise ConfigError(f"{source}: '{kk}': [min, max] holds {mass:.1e} of the distribution (< 1e-3)")
        return cls(args)

    def describe(self):
        a = self.args
        return (f"normal mean {a['mean']:g}, std {a['std']:g}"
                + (f", truncated to [{a.get('min', -math.inf):g}, {a.get('max', math.inf):g}]"
                   if "min" in a or "max" in a else ""))

    def draw(self, sw, p, seeds, r):
        a = self.args
        lo, hi = a.get("min", -math.inf), a.get("max", math.inf)
        out = np.full(len(seeds), np.nan)
        todo = np.arange(len(seeds))
        for attempt in range(256):
            if not len(todo):
                break
            s = seeds[todo]
            u1 = _uniform01(s, p.index * 1024 + 2 * attempt)
            u2 = _uniform01(s, p.index * 1024 + 2 * attempt + 1)
            z = np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * math.pi * u2)
            x = a["mean"] + a["std"] * z
            ok = (x >= lo) & (x <= hi)
            out[todo[ok]] = x[ok]
            todo = todo[~ok]
        if len(todo):   # cannot happen for the bounds load_sweep accepts (>= 1e-3 of the mass)
            raise ConfigError(f"parameters.{p.name}: truncated normal: no value inside [{lo}, {hi}] in 256 draws")
        return out


class Lhs(Uniform):
    """``lhs: {min, max}``: one Latin-hypercube design over every ``lhs`` parameter (draw r in its stratum
    of this dimension, the strata from the sweep seed); read and described as :class:`Uniform`."""
    name = "lhs"
    title = "Latin hypercube"

    def draw(self, sw, p, seeds, r):
        a = self.args
        j = [q for q in sw.random_parameters if isinstance(q.sampling, Lhs)].index(p)
        perm = sw._lhs_strata(j)
        u = _uniform01(seeds, p.index * 1024)
        return a["min"] + (perm[r] + u) / sw.n_draws * (a["max"] - a["min"])


#: the sampling kinds by spec key, in the order the errors list them
SAMPLINGS = {c.name: c for c in (Values, Grid, Uniform, Normal, Lhs)}
KINDS = tuple(SAMPLINGS)


@dataclass(frozen=True)
class Parameter:
    name: str
    paths: tuple                 # ((root, parts, text), ...)
    op: str
    sampling: Sampling           # its kind and numbers (Values, Grid, Uniform, Normal, Lhs)
    index: int                   # position among the parameters (the random stream)

    @property
    def kind(self) -> str:
        return self.sampling.name

    @property
    def args(self) -> dict:
        return self.sampling.args

    @property
    def random(self) -> bool:
        return self.sampling.random

    @property
    def size(self) -> int:
        """Number of points of a grid parameter."""
        return self.sampling.size

    def points(self) -> list:
        return self.sampling.points()

    def describe(self) -> str:
        op = {"set": "", "scale": " (x the base value)", "add": " (+ the base value)"}[self.op]
        return f"{', '.join(p[2] for p in self.paths)}: {self.sampling.describe()}{op}"


@dataclass
class Sweep:
    """A loaded, validated sweep spec.  Picklable: workers get it whole and resolve their samples."""
    name: str
    description: str
    source: str
    raw: dict                              # the spec file as read
    base_name: str
    base_source: str
    scenario_raw: dict                     # the base scenario file as read
    aircraft_raw: dict                     # config/slowhawk.yaml as read
    aircraft_source: str
    seed: int
    n_draws: int                           # random draws (1 when nothing is random)
    fixed: tuple                           # ((root, parts, text, value), ...) from `set`
    parameters: tuple                      # (Parameter, ...)
    fingerprint: str = ""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    # -- shape --------------------------------------------------------------------------------
    @property
    def grid_parameters(self) -> list:
        return [p for p in self.parameters if not p.random]

    @property
    def random_parameters(self) -> list:
        return [p for p in self.parameters if p.random]

    @property
    def n_grid(self) -> int:
        return math.prod(p.size for p in self.grid_parameters)

    @property
    def n_samples(self) -> int:
        return self.n_grid * self.n_draws

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_cache"] = {}
        return d

    # -- samples ------------------------------------------------------------------------------
    def samples(self, which: "np.ndarray | None" = None) -> dict:
        """The sample table (columns of equal length): sample, draw, seed, then one column per
        parameter.  ``which``: only these sample indices (default all)."""
        n = self.n_samples
        idx = np.arange(n, dtype=np.int64) if which is None else np.asarray(which, dtype=np.int64)
        g, r = np.divmod(idx, self.n_draws)
        seeds_all = draw_seeds(self.seed, self.n_draws)
        out: dict = {"sample": idx, "draw": r.astype(np.int64), "seed": seeds_all[r]}
        grid = self.grid_parameters
        if grid:
            sizes = [p.size for p in grid]
            coords = np.unravel_index(g, sizes) if len(idx) else [np.zeros(0, dtype=np.int64)] * len(grid)
            for p, c in zip(grid, coords):
                pts = p.points()
                out[p.name] = _column([pts[int(k)] for k in c])
        for p in self.random_parameters:
            out[p.name] = p.sampling.draw(self, p, seeds_all[r], r)
        return out

    def _lhs_strata(self, j: int) -> np.ndarray:
        """The stratum of each draw in LHS dimension j: a permutation of 0..n_draws-1 from the sweep seed."""
        key = ("lhs", j)
        if key not in self._cache:
            base = _mix(np.array([(self.seed ^ 0x5BD1E995) & _MASK], dtype=np.uint64))[0]
            k = _mix(np.array([j + 1], dtype=np.uint64))[0]
            h = _mix(np.arange(self.n_draws, dtype=np.uint64) ^ base ^ k)
            order = np.argsort(h, kind="stable")
            strata = np.empty(self.n_draws, dtype=np.int64)
            strata[order] = np.arange(self.n_draws)
            self._cache[key] = strata
        return self._cache[key]

    @staticmethod
    def sample_values(table: dict, row: int) -> dict:
        """{parameter name: value} of one row of a sample table (plain Python scalars)."""
        skip = {"sample", "draw", "seed"}
        return {k: _scalar(v[row]) for k, v in table.items() if k not in skip}

    # -- resolve ------------------------------------------------------------------------------
    def base_aircraft(self) -> Aircraft:
        if "aircraft" not in self._cache:
            self._cache["aircraft"] = aircraft_from_mapping(copy.deepcopy(self.aircraft_raw), source=self.aircraft_source)
        return self._cache["aircraft"]

    def _controller_base(self, sc) -> dict:
        key = ("ctrl", sc.controller_config or sc.mode, json.dumps(sc.controller_overrides, sort_keys=True, default=str))
        if key not in self._cache:
            raw, _ = controller_mapping(sc.mode, sc.controller_config)
            self._cache[key] = deep_merge(raw, sc.controller_overrides) if sc.controller_overrides else raw
        return self._cache[key]

    def assignments(self, values: dict) -> list:
        """((root, parts, text, value, op, where), ...): `set` first, then the parameters in order."""
        out = [(root, parts, text, val, "set", f"{self.source}: 'set.{text}'") for root, parts, text, val in self.fixed]
        for p in self.parameters:
            if p.name not in values:
                raise ConfigError(f"{self.source}: 'parameters.{p.name}': no value given for this sample")
            for root, parts, text in p.paths:
                out.append((root, parts, text, values[p.name], p.op, f"{self.source}: 'parameters.{p.name}' ({text})"))
        return out

    def resolve(self, values: dict) -> RunSpec:
        """The RunSpec of one sample ({parameter name: value}); ConfigError (one line) on a bad value."""
        sc_raw = copy.deepcopy(self.scenario_raw)
        ac_raw = None
        ac_keys: dict = {}                   # aircraft YAML key -> its path in ac_raw (an element: its vector)
        ctrl_items = []
        for root, parts, text, val, op, where in self.assignments(values):
            if root == "scenario":
                assign(sc_raw, parts, val, op, where)
            elif root == "aircraft":
                if ac_raw is None:
                    ac_raw = copy.deepcopy(self.aircraft_raw)
                assign(ac_raw, parts, val, op, where)
                whole = parts[:next((i for i, q in enumerate(parts) if isinstance(q, int)), len(parts))]
                ac_keys[".".join(whole)] = whole
            else:
                ctrl_items.append((parts, val, op, where))
        try:
            sc = parse_scenario(sc_raw, source=self.base_source, name=self.base_name)
        except ConfigError as exc:
            raise ConfigError(f"{self._culprit(values, 'scenario', exc)}: {exc}") from None
        ctrl: dict = {}
        for parts, val, op, where in ctrl_items:
            if parts[0] in controller_names() and parts[0] != sc.mode:
                continue                     # a pi.* key on a PD sample (a controller's own section elsewhere)
            if op != "set":
                cur = _get(ctrl, parts, _get(self._controller_base(sc), parts))
                if cur is None:
                    raise ConfigError(f"{where}: op {op}: the controller config has no value here (unknown key?)")
                val = apply_op(copy.deepcopy(cur), val, op, where)
            assign(ctrl, parts, val, "set", where)
        overrides = None
        ac = self.base_aircraft()
        if ac_raw is not None:
            try:
                ac = aircraft_from_mapping(ac_raw, source=self.aircraft_source)
            except ConfigError as exc:
                raise ConfigError(f"{self._culprit(values, 'aircraft', exc)}: {exc}") from None
            overrides = {k: copy.deepcopy(_get(ac_raw, q)) for k, q in ac_keys.items()}
        try:
            return resolve_run(sc, aircraft=ac, aircraft_overrides=overrides, controller_overrides=ctrl or None)
        except ConfigError as exc:
            raise ConfigError(f"{self._culprit(values, 'controller', exc)}: {exc}") from None

    def row_mode(self, values: dict) -> str:
        """The controller mode of a sample (from the scenario keys alone, without resolving it)."""
        sc_raw = copy.deepcopy(self.scenario_raw)
        for root, parts, text, val, op, where in self.assignments(values):
            if root == "scenario":
                assign(sc_raw, parts, val, op, where)
        return str(_get(sc_raw, ("controller", "mode"), ""))

    def _culprit(self, values: dict, root: str, exc: Exception) -> str:
        """Which parameter (or `set` entry) the key named in ``exc`` belongs to."""
        m = re.search(r"'([^']+)':", str(exc))
        key = m.group(1) if m else ""

        def hit(text: str) -> bool:
            rel = text.split(".", 1)[1] if "." in text else ""
            return bool(key) and (key == rel or key.startswith((rel + ".", rel + "[")) or
                                  rel.startswith((key + ".", key + "[")))

        # the root the error came from first, then the others (a scenario key such as controller.mode is
        # resolved by the controller's side)
        for want in [root] + [r for r in ("scenario", "aircraft", "controller") if r != root]:
            for p in self.parameters:
                for r, _, text in p.paths:
                    if r == want and hit(text):
                        return f"{self.source}: 'parameters.{p.name}' ({text} = {values.get(p.name)!r})"
            for r, _, text, _ in self.fixed:
                if r == want and hit(text):
                    return f"{self.source}: 'set.{text}'"
        names = [p.name for p in self.parameters if any(q[0] == root for q in p.paths)]
        what = ", ".join(f"{n} = {values.get(n)!r}" for n in names)
        return f"{self.source}: sample with {what or 'the set values'}"

    # -- description --------------------------------------------------------------------------
    def summary(self) -> dict:
        return {"name": self.name, "description": self.description, "source": self.source, "base": self.base_name,
                "seed": self.seed, "samples": self.n_samples, "draws": self.n_draws, "grid_points": self.n_grid,
                "fingerprint": self.fingerprint,
                "parameters": {p.name: p.describe() for p in self.parameters},
                "set": {t: v for _, _, t, v in self.fixed}}


def _scalar(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def _column(vals: list) -> np.ndarray:
    if vals and all(isinstance(v, bool) for v in vals):
        return np.array(vals, dtype=bool)
    if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return np.array(vals, dtype=np.float64)
    return np.array([str(v) for v in vals], dtype=object)


# ---------------------------------------------------------------------------------------------
# loading
def resolve_sweep_path(name_or_path: "str | Path") -> Path:
    s = str(name_or_path)
    p = Path(s)
    if p.suffix in (".yaml", ".yml") or "/" in s or p.is_file():
        if not p.is_file():
            raise ConfigError(f"sweep {s}: file not found")
        return p
    cand = config_file(f"sweeps/{s}.yaml")
    if not cand.is_file():
        names = sorted(q.stem for q in sweep_dir().glob("*.yaml")) if sweep_dir().is_dir() else []
        raise ConfigError(f"sweep '{s}': not found in {sweep_dir()}" + (f"; available: {', '.join(names)}" if names else ""))
    return cand


def load_sweep(name_or_path: "str | Path") -> Sweep:
    path = resolve_sweep_path(name_or_path)
    return parse_sweep(load_yaml(path), source=str(path), name=path.stem)


def _num(v: Validator, key: str, **kw) -> float:
    return v.number(key, **kw)


def parse_sweep(raw: dict, source: str = "sweep", name: str = "sweep") -> Sweep:
    v = Validator(raw, source=source)
    nm = v.string("name", name)
    description = v.string("description", "")
    base = v.raw("base")
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{source}: 'base': must be a scenario name or path, got {base!r}")
    if base.endswith((".yaml", ".yml")) or "/" in base:
        bp = Path(base)
        if not bp.is_absolute():
            bp = Path(source).resolve().parent / bp
        base = str(bp)
    try:
        base_path = resolve_scenario_path(base)
    except ConfigError as exc:
        raise ConfigError(f"{source}: 'base': {exc}") from None
    scenario_raw = load_yaml(base_path)

    params_raw = v.mapping("parameters")
    if not params_raw:
        raise ConfigError(f"{source}: 'parameters': needs at least one parameter")
    params = []
    for i, (pname, spec) in enumerate(params_raw.items()):
        key = f"parameters.{pname}"
        if not isinstance(pname, str) or not _NAME_RE.match(pname):
            raise ConfigError(f"{source}: '{key}': a parameter name is a column name: letters, digits, _")
        if pname in RESERVED:
            raise ConfigError(f"{source}: '{key}': {pname!r} is a reserved column ({', '.join(RESERVED)})")
        if not isinstance(spec, dict):
            raise ConfigError(f"{source}: '{key}': must be a mapping with path and one of {', '.join(KINDS)}")
        v.mapping(key)
        praw = v.raw(f"{key}.path")
        plist = praw if isinstance(praw, list) else [praw]
        if not plist:
            raise ConfigError(f"{source}: '{key}.path': needs at least one path")
        paths = []
        for j, pt in enumerate(plist):
            root, parts = parse_path(pt, f"{source}: '{key}.path" + (f"[{j}]'" if isinstance(praw, list) else "'"))
            paths.append((root, parts, pt))
        op = v.choice(f"{key}.op", list(OPS), "set")
        kinds = [k for k in KINDS if k in spec]
        if len(kinds) != 1:
            raise ConfigError(f"{source}: '{key}': needs exactly one of {', '.join(KINDS)}"
                              + (f", got {', '.join(kinds)}" if kinds else ""))
        kind = kinds[0]
        sampling = SAMPLINGS[kind].parse(v, f"{key}.{kind}", source)
        if op != "set" and any(isinstance(x, (bool, str)) for x in sampling.numbers()):
            raise ConfigError(f"{source}: '{key}.op': {op} needs numeric values")
        params.append(Parameter(name=pname, paths=tuple(paths), op=op, sampling=sampling, index=i))

    has_random = any(p.random for p in params)
    if has_random:
        seed = v.integer("seed", min=0, max=2 ** 63 - 1)
        n_draws = v.integer("samples", min=1, max=MAX_SAMPLES)
    else:
        seed = v.integer("seed", 0, min=0, max=2 ** 63 - 1)
        if v.has("samples"):
            raise ConfigError(f"{source}: 'samples': only for uniform, normal or lhs parameters (a grid has "
                              f"as many samples as points)")
        n_draws = 1

    fixed = []
    for text, val in v.mapping("set", {}).items():
        root, parts = parse_path(text, f"{source}: 'set.{text}'")
        fixed.append((root, parts, text, val))
    _mark_tree(v, "set", v.raw("set", {}))
    v.no_unknown_keys()

    ac_path = aircraft_file()
    sw = Sweep(name=nm, description=description, source=source, raw=raw, base_name=base_path.stem,
               base_source=str(base_path), scenario_raw=scenario_raw, aircraft_raw=load_yaml(ac_path),
               aircraft_source=str(ac_path), seed=seed, n_draws=n_draws, fixed=tuple(fixed), parameters=tuple(params))
    if sw.n_samples > MAX_SAMPLES:
        raise ConfigError(f"{source}: 'parameters': {sw.n_samples} samples (more than {MAX_SAMPLES})")
    sw.fingerprint = fingerprint(sw)
    validate(sw)
    return sw


def _mark_tree(v: Validator, prefix: str, node: Any) -> None:
    if isinstance(node, dict):
        for k in node:
            v._mark(f"{prefix}.{k}")


def fingerprint(sw: Sweep) -> str:
    """A hash of what decides the results: the spec, the base scenario and the config files."""
    h = hashlib.sha256()
    h.update(json.dumps(sw.raw, sort_keys=True, default=str).encode())
    h.update(json.dumps(sw.scenario_raw, sort_keys=True, default=str).encode())
    h.update(json.dumps(sw.aircraft_raw, sort_keys=True, default=str).encode())
    for mode in controller_names():
        raw, _ = controller_mapping(mode)
        h.update(json.dumps(raw, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def validate(sw: Sweep) -> None:
    """Resolve the first sample, and for each parameter its extreme values (numbers) or each of its
    values (lists), the others held at a sample's (of the right controller mode for a ``pi.`` /
    ``pd.`` key): every path meets the real files.  ConfigError (one line naming the parameter and
    the key) on the first failure."""
    n = sw.n_samples
    probe = min(n, 4096)
    rows = np.unique(np.linspace(0, n - 1, probe).astype(np.int64))
    table = sw.samples(rows)
    first = Sweep.sample_values(table, 0)
    sw.resolve(first)
    by_mode: dict = {}
    for i in range(len(rows)):
        vals = Sweep.sample_values(table, i)
        by_mode.setdefault(sw.row_mode(vals), vals)
        if len(by_mode) == len(controller_names()):
            break
    for p in sw.parameters:
        scoped = {parts[0] for root, parts, _ in p.paths if root == "controller" and parts[0] in controller_names()}
        for mode in scoped:
            if mode not in by_mode:
                raise ConfigError(f"{sw.source}: 'parameters.{p.name}': {mode}.* applies only to {mode} samples, "
                                  f"and the sweep has none")
        bases = [by_mode[m] for m in sorted(scoped)] or [first]
        cands = p.sampling.probes(table[p.name])
        for b in bases:
            for c in cands:
                vals = dict(b)
                vals[p.name] = c
                sw.resolve(vals)
