"""What a sweep varies: grid axes (``--grid``) and sampled parameters (``--sample``).

Syntax (values in the FMU variable's unit; ``P`` in percent of the nominal
value, i.e. the one the system's parameter files give)::

    --grid   COMPONENT.PARAM=LO:HI:N        N values from LO to HI (linspace)
    --grid   COMPONENT.PARAM=-50%:50%:N     the same, relative to the nominal value
    --sample COMPONENT.PARAM=uniform:LO:HI
    --sample COMPONENT.PARAM=normal:MEAN:STD
    --sample COMPONENT.PARAM=uniform%:P     nominal * (1 + U(-P, P) / 100)
    --sample COMPONENT.PARAM=normal%:P      nominal * (1 + N(0, P) / 100)
    --sample A.X,B.Y=uniform%:P             one relative draw for both (they scale together,
                                            e.g. friction.Fc,friction.Fs keeps Fc <= Fs)

Parsing checks the syntax only; ``Space.points`` then needs the nominal values.
Draws come from one ``numpy.random.Generator(seed)``, parameter after
parameter in the order given, so the same command gives the same points.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ...cosim.errors import UserError
from ...cosim.limits import check

DISTRIBUTIONS = ("uniform", "normal", "uniform%", "normal%")


@dataclass(frozen=True)
class GridAxis:
    name: str  # COMPONENT.PARAM
    text: str  # as given, for messages and the report
    lo: float
    hi: float
    count: int
    relative: bool  # lo, hi in percent around the nominal value

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name,)

    def values(self, nominal: float | None) -> list[float]:
        lo, hi = self.lo, self.hi
        if self.relative:
            nominal = _nominal_for_relative(self.text, nominal)
            lo, hi = (nominal * (1 + p / 100) for p in (lo, hi))
            lo, hi = min(lo, hi), max(lo, hi)  # a negative nominal value flips the range
        return [float(v) for v in np.linspace(lo, hi, self.count)]

    def describe(self) -> str:
        unit = "%" if self.relative else ""
        return f"grid {self.lo:g}{unit} to {self.hi:g}{unit}, {self.count} values"


@dataclass(frozen=True)
class SampledParameter:
    names: tuple[str, ...]  # more than one: a group sharing one relative draw
    text: str
    distribution: str  # one of DISTRIBUTIONS
    a: float  # uniform: LO, normal: MEAN, relative forms: P
    b: float | None  # uniform: HI, normal: STD

    def draw(self, nominals: list[float | None], count: int, rng: np.random.Generator) -> list[list[float]]:
        """``count`` values of each of ``names`` (one list per name)."""
        if self.distribution == "uniform":
            return [[float(v) for v in rng.uniform(self.a, self.b, count)]]
        if self.distribution == "normal":
            return [[float(v) for v in rng.normal(self.a, self.b, count)]]
        nominals = [_nominal_for_relative(self.text, nominal) for nominal in nominals]
        if self.distribution == "uniform%":
            factors = 1 + rng.uniform(-self.a, self.a, count) / 100
        else:
            factors = 1 + rng.normal(0.0, self.a, count) / 100
        return [[float(nominal * f) for f in factors] for nominal in nominals]

    def describe(self) -> str:
        if self.distribution == "uniform":
            return f"uniform on [{self.a:g}, {self.b:g}]"
        if self.distribution == "normal":
            return f"normal, mean {self.a:g}, std {self.b:g}"
        if self.distribution == "uniform%":
            return f"uniform within ±{self.a:g} % of nominal"
        return f"normal around nominal, std {self.a:g} %"


def _nominal_for_relative(text: str, nominal: float | None) -> float:
    if nominal is None:
        raise UserError(f"{text!r}: the parameter has no nominal value in the system's parameter files; "
                        "give an absolute range")
    if nominal == 0:
        raise UserError(f"{text!r}: the nominal value is 0, so a range relative to it is empty; "
                        "give an absolute range")
    return float(nominal)


def _split_assignment(text: str, option: str) -> tuple[list[str], str]:
    name, sep, value = text.partition("=")
    names = [n.strip() for n in name.split(",")]
    for name in names:
        component, dot, variable = name.partition(".")
        if not sep or not dot or not component or not variable or not value.strip():
            raise UserError(f"{option} {text!r}: expected COMPONENT.PARAM="
                            f"{'LO:HI:N' if option == '--grid' else 'DIST'}")
    return names, value.strip()


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UserError(f"{where}: {text!r} is not a finite number")
    return value


def parse_grid(text: str) -> GridAxis:
    where = f"--grid {text!r}"
    names, spec = _split_assignment(text, "--grid")
    if len(names) > 1:
        raise UserError(f"{where}: one parameter per --grid")
    name = names[0]
    parts = spec.split(":")
    if len(parts) != 3:
        raise UserError(f"{where}: expected LO:HI:N (or LO%:HI%:N)")
    lo_text, hi_text, n_text = (p.strip() for p in parts)
    relative = lo_text.endswith("%")
    if relative != hi_text.endswith("%"):
        raise UserError(f"{where}: give both ends in percent or neither")
    lo = _number(lo_text.rstrip("%"), where)
    hi = _number(hi_text.rstrip("%"), where)
    try:
        count = int(n_text)
    except ValueError:
        raise UserError(f"{where}: N={n_text!r} is not a whole number") from None
    if count < 1:
        raise UserError(f"{where}: empty range (N={count}; need N >= 1)")
    if lo > hi:
        raise UserError(f"{where}: empty range (LO {lo:g} > HI {hi:g})")
    if count == 1 and lo != hi:
        raise UserError(f"{where}: N=1 takes one value; give LO=HI")
    if count > 1 and lo == hi:
        raise UserError(f"{where}: LO = HI with N={count} would repeat one run")
    return GridAxis(name=name, text=text, lo=lo, hi=hi, count=count, relative=relative)


def parse_sample(text: str) -> SampledParameter:
    where = f"--sample {text!r}"
    names, spec = _split_assignment(text, "--sample")
    kind, *args = (p.strip() for p in spec.split(":"))
    if kind not in DISTRIBUTIONS:
        raise UserError(f"{where}: unknown distribution {kind!r} (choose from {', '.join(DISTRIBUTIONS)})")
    if kind.endswith("%"):
        if len(args) != 1:
            raise UserError(f"{where}: expected {kind}:P (P in percent of the nominal value)")
        spread = _number(args[0].rstrip("%"), where)
        if spread <= 0:
            raise UserError(f"{where}: empty range (P={spread:g}; need P > 0)")
        return SampledParameter(names=tuple(names), text=text, distribution=kind, a=spread, b=None)
    if len(names) > 1:
        raise UserError(f"{where}: parameters drawn together share one relative draw: use uniform% or normal%")
    if len(args) != 2:
        raise UserError(f"{where}: expected {'uniform:LO:HI' if kind == 'uniform' else 'normal:MEAN:STD'}")
    a, b = (_number(arg, where) for arg in args)
    if kind == "uniform" and not a < b:
        raise UserError(f"{where}: empty range (LO {a:g} >= HI {b:g})")
    if kind == "normal" and not b > 0:
        raise UserError(f"{where}: STD must be > 0 (got {b:g})")
    return SampledParameter(names=tuple(names), text=text, distribution=kind, a=a, b=b)


@dataclass(frozen=True)
class Space:
    """The parsed ``--grid`` or ``--sample`` options of one sweep."""

    grid: tuple[GridAxis, ...] = ()
    sampled: tuple[SampledParameter, ...] = ()
    samples: int | None = None
    seed: int = 0

    @property
    def parameters(self) -> list:
        return list(self.grid or self.sampled)

    @property
    def names(self) -> list[str]:
        return [name for p in self.parameters for name in p.names]

    def points(self, nominal: dict[str, float | None]) -> list[dict[str, float]]:
        """Every parameter point (grid: all combinations, last axis fastest; sampling: N draws)."""
        if self.grid:
            axes = [axis.values(nominal.get(axis.name)) for axis in self.grid]
            return [dict(zip(self.names, combo)) for combo in itertools.product(*axes)]
        rng = np.random.default_rng(self.seed)
        columns = [column for p in self.sampled
                   for column in p.draw([nominal.get(name) for name in p.names], self.samples, rng)]
        return [dict(zip(self.names, row)) for row in zip(*columns)]


def make_space(grid: list[str] = (), sample: list[str] = (), samples: int | None = None,
               seed: int | None = None) -> Space:
    """A Space from the command-line texts; one line of reason for anything that cannot run."""
    grid, sample = list(grid or ()), list(sample or ())
    if grid and sample:
        raise UserError("give either --grid (every combination) or --sample (Monte Carlo), not both")
    if not grid and not sample:
        raise UserError("nothing to vary: give --grid COMPONENT.PARAM=LO:HI:N or --sample COMPONENT.PARAM=DIST")
    if grid and (samples is not None or seed is not None):
        raise UserError("--samples and --seed go with --sample, not with --grid")
    if sample and samples is None:
        raise UserError("--sample needs --samples N (the number of draws)")
    if samples is not None and samples < 1:
        raise UserError(f"--samples {samples}: empty sample (need N >= 1)")
    if seed is not None and seed < 0:
        raise UserError(f"--seed {seed}: the seed must be >= 0")
    parsed = [parse_grid(t) for t in grid] or [parse_sample(t) for t in sample]
    names = [name for p in parsed for name in p.names]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise UserError(f"parameter {repeated[0]} is varied twice")
    if grid:  # every combination is a run: refuse a plan larger than the bound before making it
        check("runs", math.prod(axis.count for axis in parsed), "--grid " + " ".join(grid))
        return Space(grid=tuple(parsed))
    check("runs", samples, f"--samples {samples}")
    return Space(sampled=tuple(parsed), samples=samples, seed=seed if seed is not None else 0)
