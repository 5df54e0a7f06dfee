"""Every configuration option, once: typed, frozen dataclasses, one per config section, each field an
option (:func:`opt`: default, conversion, allowed values, one-line help), each value converted and
checked in ``__post_init__`` (a one-line :class:`ConfigError` naming the key).

The YAML files in ``configs/`` hold no defaults: hydra learns the keys from configs that
:mod:`wfjax.cli.options` generates from these classes, where a layered option (run, learner, loop,
method) is null, meaning "not set at this level": the value comes from the task file (``per_method``,
then the task's own section) when it sets one, else from here. The task files set only what differs
from these defaults, which are the paper's maze values (§V). ``--help`` and docs/configuration.md
are generated from the same fields.

This module imports nothing from wfjax: the learner, the training loop and the action sets build on it.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from typing import Any, ClassVar


class ConfigError(ValueError):
    """A configuration value is invalid (the message is one line)."""


# -- conversions (one-line errors naming the key) -------------------------------------------------
def as_float(key: str, v) -> float:
    """A number (``.inf``/``inf`` allowed); anything else is a one-line ConfigError naming ``key``."""
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ConfigError(f"{key} must be a number, got {v!r}")
    try:
        return float(v.replace(".inf", "inf")) if isinstance(v, str) else float(v)
    except ValueError:
        raise ConfigError(f"{key} must be a number, got {v!r}") from None


F32_MAX = 3.4028234663852886e38  # the largest float32
F32_TINY = 1.1754943508222875e-38  # the smallest normal float32
INT32_MAX = 2**31 - 1  # the loop's counters and indices are int32
SEED_MAX = 2**32 - 1  # JAX's PRNG seeds are 32-bit (without x64): PRNGKey(2**32) == PRNGKey(0)


def as_f32(key: str, v, inf_ok: bool = False) -> float:
    """A number the compiled loop holds as a float32: finite, of magnitude at most :data:`F32_MAX` and,
    unless 0, at least :data:`F32_TINY`, or +inf where ``inf_ok`` ("off"). A value that float32 would
    turn into inf or flush towards 0, and nan, are a one-line ConfigError naming ``key``."""
    x = as_float(key, v)
    if x == 0 or F32_TINY <= abs(x) <= F32_MAX or (inf_ok and x == math.inf):
        return x
    raise ConfigError(f"{key} must be a finite float32 number (0, or 1.2e-38 to 3.4e+38 in magnitude)"
                      f"{' or inf (off)' if inf_ok else ''}, got {x!r}")


def as_f32_or_inf(key: str, v) -> float:
    return as_f32(key, v, inf_ok=True)


def as_int(key: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{key} must be an integer, got {v!r}")
    return int(v)


def as_int32(key: str, v) -> int:
    """An integer the compiled loop or MuJoCo holds as an int32."""
    n = as_int(key, v)
    _check(abs(n) <= INT32_MAX, f"{key} must be an int32 (at most {INT32_MAX} in magnitude), got {n}")
    return n


def as_bool(key: str, v) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{key} must be true or false, got {v!r}")
    return v


def as_str(key: str, v) -> str:
    if not isinstance(v, str):
        raise ConfigError(f"{key} must be a string, got {v!r}")
    return v


def as_list(key: str, v, length: int | None = None) -> list:
    if not isinstance(v, (list, tuple)) or (length is not None and len(v) != length):
        what = "a list" if length is None else f"a list of {length} values"
        raise ConfigError(f"{key} must be {what}, got {v!r}")
    return list(v)


def as_floats(key: str, v) -> tuple[float, ...]:
    return tuple(as_f32(key, x) for x in as_list(key, v))


def as_ranges(key: str, v) -> tuple[tuple[float, float], ...]:
    return tuple(tuple(as_f32(key, x) for x in as_list(key, r, 2)) for r in as_list(key, v))


def as_opt_int(key: str, v) -> int | None:
    return None if v is None else as_int(key, v)


def _same(key: str, v):
    return v


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def opt(default: Any = dataclasses.MISSING, conv=_same, key: str | None = None, *, help: str = "",
        choices: tuple | None = None, sweep: bool = False):
    """An option: a field with its default (none: required), the conversion of a given value, (when
    it is not ``<section>.<name>``) the key error messages name, its one-line ``help``, the values
    it allows when they are a closed set (``choices``, checked by the section) and whether a sweep
    may vary it. ``--help`` and docs/configuration.md are generated from these
    (:mod:`wfjax.cli.options`)."""
    return dataclasses.field(default=default, metadata={"conv": conv, "key": key, "help": help, "choices": choices,
                                                        "sweep": sweep})


class Section:
    """A config section: ``__post_init__`` converts every field (one-line errors naming its key)
    and then runs :meth:`check`. ``section`` is the key prefix of the messages ("" at top level)."""

    section: ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            conv = f.metadata.get("conv", _same)
            key = f.metadata.get("key") or (f"{self.section}.{f.name}" if self.section else f.name)
            value = conv(key, getattr(self, f.name))
            allowed = f.metadata.get("choices")
            if allowed is not None and value not in allowed:
                raise ConfigError(f"{key} must be {alternatives(allowed)}, got {value!r}")
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Range checks after conversion (one-line ConfigError)."""

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def layered(cls, *layers: Mapping | None, **fixed):
        """Each field from the first layer where it is not null, else its default (``fixed``:
        values given outright)."""
        vals = dict(fixed)
        for k in cls.keys():
            if k in vals:
                continue
            for layer in layers:
                if layer and layer.get(k) is not None:
                    vals[k] = layer[k]
                    break
        return cls(**vals)

    @classmethod
    def from_mapping(cls, block: Mapping | None):
        """The section of one YAML block, where null is a value (other keys are ignored)."""
        return cls(**{k: v for k, v in (block or {}).items() if k in cls.keys()})

    def as_dict(self) -> dict:
        """The values as written to a run's config.yaml (lists, not tuples)."""
        return {k: _plain(getattr(self, k)) for k in self.keys()}


def alternatives(values) -> str:
    """``a or b``, ``one of a, b, c``; ``a, b or null`` where null is allowed."""
    names = [("null" if v is None else str(v)) for v in values]
    if len(names) == 2 or None in values:
        return f"{', '.join(names[:-1])} or {names[-1]}"
    return f"one of {', '.join(names)}"


def _plain(v):
    return [_plain(x) for x in v] if isinstance(v, (tuple, list)) else v


# -- learner (eqs. 1, 17, 18) ---------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LearnerConfig(Section):
    """Hyper-parameters of Peng's Q(λ) and the exploration schedule (all per episode N_eps), with
    the maze's values of §V; ``grad_clip`` and ``trace_max`` come from the method section."""

    section: ClassVar[str] = "learner"
    gamma: float = opt(0.9, as_f32, help="discount factor γ per action (eq. 1)", sweep=True)
    lam: float = opt(0.9, as_f32, help="trace decay λ of Peng's Q(λ) (eq. 1e)", sweep=True)
    alpha0: float = opt(0.7, as_f32, help="initial step size α0; α = α0·exp(−alpha_decay·N_eps)", sweep=True)
    alpha_decay: float = opt(0.002, as_f32, help="decay rate of the step size per episode", sweep=True)
    alpha_min: float = opt(0.0, as_f32, help="floor of the step size", sweep=True)
    tau0: float = opt(0.03, as_f32, help="initial Boltzmann temperature τ0 (eq. 18); τ = τ0·exp(−tau_decay·N_eps)",
                      sweep=True)
    tau_decay: float = opt(0.001, as_f32, help="decay rate of the temperature per episode", sweep=True)
    tau_min: float = opt(1e-30, as_f32, help="floor of the temperature", sweep=True)
    grad_clip: float = opt(math.inf, as_f32_or_inf, "method.grad_clip",
                           help="C_maxgrad of eq. 17 (from the method section; inf: off)")
    trace_max: float = opt(math.inf, as_f32_or_inf, "method.trace_max",
                           help="replacing-trace clip (from the method section; inf: accumulating)")

    SWEEPABLE: ClassVar[tuple[str, ...]]  # the fields with sweep=True (set below the class)

    def check(self) -> None:
        _check(0.0 <= self.gamma < 1.0, f"gamma must be in [0, 1), got {self.gamma}")
        _check(0.0 <= self.lam <= 1.0, f"lambda must be in [0, 1], got {self.lam}")
        for name in ("alpha0", "tau0", "grad_clip", "trace_max"):
            _check(getattr(self, name) > 0, f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("alpha_decay", "tau_decay", "alpha_min", "tau_min"):
            _check(getattr(self, name) >= 0, f"{name} must be >= 0, got {getattr(self, name)}")
        for low, start in (("alpha_min", "alpha0"), ("tau_min", "tau0")):  # the floor of a decaying schedule
            _check(getattr(self, low) <= getattr(self, start),
                   f"{low} must be <= {start} (the floor of its decay), got {getattr(self, low)} > {getattr(self, start)}")

    def schedule(self) -> dict[str, float]:
        """The sweepable values (eq. 1 and the α/τ schedules), as in a run's config.yaml."""
        return {k: getattr(self, k) for k in self.SWEEPABLE}


LearnerConfig.SWEEPABLE = tuple(f.name for f in dataclasses.fields(LearnerConfig) if f.metadata["sweep"])


# -- the training loop ------------------------------------------------------------------------------
def _microbatch(key: str, v):
    """An int (0 = off) or "auto" (resolved against the env by wfjax.cli.config.build)."""
    if v is None or v == "auto":
        return "auto"
    n = as_int(key, v)
    _check(n >= 0, f"{key} must be >= 0 (0: off) or auto, got {n}")
    return n


@dataclasses.dataclass(frozen=True)
class LoopConfig(Section):
    section: ClassVar[str] = "loop"
    episodes: int = opt(conv=as_int, key="episodes", help="episodes per learner (the top-level episodes=)")
    env_steps: int | None = opt(None, as_opt_int, key="env_steps",
                                help="control steps per learner (the top-level env_steps=; null: off)")
    sync_actions: bool = opt(True, as_bool,
                             help="every learner decides at once (task default: nav true, humanoid false)")
    finish_action: bool = opt(False, as_bool, help="reference: keep running the action after the episode ends")
    bootstrap_terminal: bool = opt(False, as_bool, help="reference: bootstrap from V(x') at terminal states too")
    select_before_update: bool = opt(False, as_bool,
                                     help="reference: choose the next action with the pre-update parameters")
    decide_fraction: float = opt(0.125, as_float,
                                 help="per-step schedule: decision slots per pass, as a fraction of the learners")
    decide_passes: int = opt(0, as_int,
                             help="per-step schedule: passes of slots per control step (0: until none waits)")
    microbatch: int | str = opt("auto", _microbatch,
                                help="learners run in consecutive chunks of at most this many (0: off; auto: 32 for "
                                     "the MJX humanoid on the CPU, else off)")

    def check(self) -> None:
        _check(0 < self.decide_fraction <= 1, f"loop.decide_fraction must be in (0, 1], got {self.decide_fraction}")
        _check(self.decide_passes >= 0,
               f"loop.decide_passes must be >= 0 (0: until no learner waits), got {self.decide_passes}")

    def as_dict(self) -> dict:
        return {k: v for k, v in super().as_dict().items() if k not in ("episodes", "env_steps")}


# -- methods (action sets) ---------------------------------------------------------------------------
NORMS = ("l2", "max")
DN_FLOORS = ("eig", "std", "none")


@dataclasses.dataclass(frozen=True)
class TrajectoryConfig(Section):
    """Options of the trajectory methods (DCOB, WF-DCOB): the cubic of eqs. 9-10 and its abbreviation."""

    section: ClassVar[str] = "method"
    norm: str = opt("l2",
                    help="norm of the abbreviation distance and d_n (l2: paper; max: reference maze)", choices=NORMS)
    dn_floor: str = opt("eig",
                        help="footnote 1: eig = max eigenvalue of Σ^Q (paper), std = its sqrt (reference), none",
                        choices=DN_FLOORS)
    abbreviate: bool = opt(True, as_bool,
                           help="abbreviate the trajectory by the distance to a neighbour BF (§III-B step 2; false: "
                                "follow it to T_f)")
    hold_first: bool = opt(False, as_bool,
                           help="the first command of each action is the current position (reference trajectory "
                                "generator)")



@dataclasses.dataclass(frozen=True)
class DCOBConfig(TrajectoryConfig):
    """DCOB (§III-B): discrete actions (BF k, interval factor g_ℓ)."""

    name: ClassVar[str] = "dcob"
    intervals: tuple[float, ...] = opt((0.3,), as_floats,
                                       help="interval factors g_ℓ (task default: humanoid [0.075, 0.1, 0.2])")
    abbreviate_distance: str = opt("joints",
                                   help="joints: ||C_p(μ_k) − C_p(x)|| (paper), state: ||μ_k − x|| (reference crawl; "
                                        "task default there)", choices=("joints", "state"))
    grad_clip: float = opt(math.inf, as_f32_or_inf, help="C_maxgrad of eq. 17 (inf: off, the linear DCOB)")
    trace_max: float = opt(1.0, as_f32_or_inf, help="replacing trace, clipped elementwise (inf: accumulating traces)")

    def check(self) -> None:
        super().check()
        _check(bool(self.intervals) and min(self.intervals) > 0,
               f"method.intervals must be a non-empty list of positive factors, got {list(self.intervals)}")


@dataclasses.dataclass(frozen=True)
class WFDCOBConfig(TrajectoryConfig):
    """WF-DCOB (§III-C, D): |K||I_R| wires tied to the BFs, U_i = (g_i, q_trg_i), eqs. 13-15."""

    name: ClassVar[str] = "wfdcob"
    interval_ranges: tuple[tuple[float, float], ...] = opt(((0.1, 0.5),), as_ranges,
                                                           help="I_R, the interval ranges (task default: humanoid "
                                                                "[[0.05, 0.1], [0.1, 0.2], [0.2, 0.3]])")
    Fn: float = opt(1.0, as_f32, help="F_n of eq. 13: a wire's target stays within F_n·d_n of its BF")
    C: float = opt(1e-3, as_f32, help="smoothing factor of eq. 3")
    eps: float = opt(1e-4, as_f32, help="ε of eq. 2")
    interval_unit_from: str = opt("centre",
                                  help="centre: T_f = g·δC_p(x, μ_k) (paper); target: g·|q_trg − C_p x|_∞ (reference)",
                                  choices=("centre", "target"))
    project_norm: str | None = opt(None,
                                   help="norm of the eq. 13 ball (null: method.norm)",
                                   choices=(*NORMS, None))
    grad_clip: float = opt(1.0, as_f32_or_inf, help="C_maxgrad of eq. 17 (inf: off)")
    trace_max: float = opt(math.inf, as_f32_or_inf, help="replacing-trace clip (inf: accumulating traces)")

    def check(self) -> None:
        super().check()
        _check(bool(self.interval_ranges), "method.interval_ranges must not be empty")
        for a, b in self.interval_ranges:
            _check(0 < a <= b, f"method.interval_ranges: each range needs 0 < start <= end, got ({a}, {b})")
        _check(self.Fn > 0, f"method.Fn must be > 0, got {self.Fn}")
        _wire_fitting_checks(self)


@dataclasses.dataclass(frozen=True)
class WFConfig(Section):
    """Plain wire-fitting (§V-B, §VI-B): U_i random over the control box, applied for T_WF seconds."""

    section: ClassVar[str] = "method"
    name: ClassVar[str] = "wf"
    wires: int = opt(20, as_int, help="number of wires (task default: humanoid 50)")
    u_range: float = opt(0.03, as_f32,
                         help="half-width of the control box U_i is drawn from (task default: humanoid 0.261799)")
    T_wf: float = opt(0.1, as_f32, help="time an action is applied [s]")
    C: float = opt(1e-3, as_f32, help="smoothing factor of eq. 3")
    eps: float = opt(1e-4, as_f32, help="ε of eq. 2")
    normalized: bool = opt(True, as_bool,
                           help="wire controls in box-normalised units [-1, 1] (false: raw control units)")
    grad_clip: float = opt(1.0, as_f32_or_inf, help="C_maxgrad of eq. 17 (inf: off)")
    trace_max: float = opt(math.inf, as_f32_or_inf, help="replacing-trace clip (inf: accumulating traces)")

    def check(self) -> None:
        _check(self.wires >= 1, f"method.wires must be >= 1, got {self.wires}")
        _check(self.wires <= INT32_MAX, f"method.wires must be at most {INT32_MAX} (int32 wire indices), got {self.wires}")
        _check(self.u_range > 0, f"method.u_range must be > 0, got {self.u_range}")
        _check(self.T_wf > 0, f"method.T_wf must be > 0, got {self.T_wf}")
        _wire_fitting_checks(self)


def _wire_fitting_checks(m) -> None:
    """Eqs. 2-3: d_i = ||u - u_i||² + C (max q - q_i) >= 0 needs C >= 0, and (d_i + ε)^-1 needs ε > 0."""
    _check(m.C >= 0, f"method.C must be >= 0 (the smoothing factor of eq. 3), got {m.C}")
    _check(m.eps > 0, f"method.eps must be > 0 (the ε of eq. 2), got {m.eps}")


@dataclasses.dataclass(frozen=True)
class NACConfig(TrajectoryConfig):
    """NAC over the DCOB action space (§VIII's future work): DCOB's choice, refined by a natural actor-critic
    within WF-DCOB's constraints (eqs. 13-16; docs/nac.md)."""

    name: ClassVar[str] = "nac"
    interval_ranges: tuple[tuple[float, float], ...] = opt(((0.1, 0.5),), as_ranges,
                                                           help="I_R, the interval ranges of the refined g (as WF-DCOB; "
                                                                "task default: humanoid [[0.05, 0.1], [0.1, 0.2], "
                                                                "[0.2, 0.3]])")
    Fn: float = opt(1.0, as_f32, help="F_n of eq. 13: the refined target stays within F_n·d_n of its BF")
    ball_norm: str | None = opt(None, help="norm of the eq. 13 ball (null: method.norm)", choices=(*NORMS, None))
    sigma0: float = opt(0.5, as_f32, help="initial exploration noise σ0 of the actor (unconstrained units)",
                        sweep=True)
    sigma_decay: float = opt(0.001, as_f32, help="decay of σ per episode: σ = σ0·exp(−sigma_decay·N_eps)",
                             sweep=True)
    sigma_min: float = opt(0.01, as_f32, help="floor of the exploration noise σ", sweep=True)
    actor_step: float = opt(0.01, as_f32, help="actor step size: W ← W + actor_step·w (w: natural gradient)",
                            sweep=True)
    critic_lam: float = opt(0.9, as_f32, help="λ of the critic, LSTD-Q(λ) or TD(λ) (trace decay γλ per action)")
    forget: float = opt(0.9, as_f32, help="forgetting factor β of the LSTD statistics after an actor update")
    update_every: int = opt(50, as_int, help="actions between actor updates")
    actor: str = opt("shared", help="per_choice: a mean W_i φ(x) per choice; shared: one W φ(x) for all choices "
                                    "(LSTD size K + (1+Q)K instead of K + |W|(1+Q)K)", choices=("per_choice", "shared"))
    ridge: float = opt(1e-3, as_f32, help="ridge added to the LSTD matrix before solving (keeps it regular)")
    critic: str = opt("lstd", help="lstd: NAC-LSTD (Peters & Schaal 2008; a (K+|W|)² matrix per learner); td: the "
                                   "incremental NAC (Bhatnagar et al. 2009, Alg. 3; O(K+|W|) per learner)",
                      choices=("lstd", "td"))
    critic_step: float = opt(0.1, as_f32, help="critic=td: step of the TD(λ) value weights, v ← v + critic_step·δ·e")
    advantage_step: float = opt(0.1, as_f32, help="critic=td: step of the compatible weights, "
                                                  "w ← w + advantage_step·σ²·(δ − ψ·w)·ψ")
    grad_clip: float = opt(math.inf, as_f32_or_inf, help="C_maxgrad of eq. 17 for the choice values (inf: off, as DCOB)")
    trace_max: float = opt(1.0, as_f32_or_inf,
                           help="replacing trace of the choice values, clipped elementwise (inf: accumulating; as DCOB)")

    def check(self) -> None:
        super().check()
        _check(bool(self.interval_ranges), "method.interval_ranges must not be empty")
        for a, b in self.interval_ranges:
            _check(0 < a <= b, f"method.interval_ranges: each range needs 0 < start <= end, got ({a}, {b})")
        for name in ("Fn", "sigma0", "sigma_min", "actor_step", "ridge", "critic_step", "advantage_step"):
            _check(getattr(self, name) > 0, f"method.{name} must be > 0, got {getattr(self, name)}")
        _check(self.sigma_decay >= 0, f"method.sigma_decay must be >= 0, got {self.sigma_decay}")
        _check(self.sigma_min <= self.sigma0,
               f"method.sigma_min must be <= method.sigma0 (the floor of its decay), "
               f"got {self.sigma_min} > {self.sigma0}")
        _check(0 <= self.critic_lam <= 1, f"method.critic_lam must be in [0, 1], got {self.critic_lam}")
        _check(0 <= self.forget <= 1, f"method.forget must be in [0, 1], got {self.forget}")
        _check(self.update_every >= 1, f"method.update_every must be >= 1, got {self.update_every}")
        _check(self.update_every <= INT32_MAX, f"method.update_every must be at most {INT32_MAX}, got {self.update_every}")


def sweepable(cls) -> tuple[str, ...]:
    """The options of a method section that a sweep may vary per learner (``sweep.method.<key>``)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.metadata.get("sweep"))


METHODS: dict[str, type[Section]] = {c.name: c for c in (DCOBConfig, WFDCOBConfig, WFConfig, NACConfig)}
MethodConfig = DCOBConfig | WFDCOBConfig | WFConfig | NACConfig


def method_config(name, *layers: Mapping | None) -> MethodConfig:
    """The section of method ``name`` (a one-line error for an unknown one) from its layers."""
    _check(name in METHODS, f"unknown method {name!r}; choose one of {', '.join(METHODS)}")
    return METHODS[name].layered(*layers)


# -- run options (the batch, devices, physics) ------------------------------------------------------


def _cpu_devices(key: str, v):
    _check(v is None or v == "auto" or (isinstance(v, int) and not isinstance(v, bool) and v >= 1),
           f"{key} must be a positive integer, auto or null, got {v!r}")
    return v


def _bf(key: str, v):
    _check(v is None or isinstance(v, str), f"{key} must be a path to a .dat file or null, got {v!r}")
    return v or None


@dataclasses.dataclass(frozen=True)
class RunConfig(Section):
    """Top-level options of a run's batch: learners, episodes, compiled chunk, devices, physics."""

    seeds: int = opt(25, as_int,
                     help="learners trained together (vmapped) in one compiled loop (task default: humanoid 10)")
    seed: int = opt(0, as_int, help="master seed; learner s uses fold_in(PRNGKey(seed), s)")
    episodes: int = opt(1000, as_int, help="episodes per learner (task default: crawl 200, jump 300); with env_steps, "
                                           "at most this many")
    env_steps: int | None = opt(None, as_opt_int,
                                help="a budget of control steps per learner: each stops once it has taken this many "
                                     "(the episode in progress is not recorded; null: off, episodes= alone ends a run)")
    chunk: int = opt(500, as_int,
                     help="loop iterations per compiled chunk at most (it stops once every learner is done); progress, "
                          "checkpoints and time_limit_s act between chunks (task default: humanoid 2000)")
    bf: str | None = opt(None, _bf, help="basis functions: a path to a .dat file (null: the task's set)")
    devices: int | None = opt(None, as_opt_int, help="shard the learner axis over this many local devices (null: all)")
    pad: bool = opt(True, as_bool,
                    help="pad the batch to a multiple of the device count (false: refuse uneven batches)")
    physics: str = opt("auto", help="humanoid physics engine (auto: C MuJoCo when JAX's backend is the CPU, else MJX)")
    physics_threads: int | None = opt(None, as_opt_int,
                                      help="C MuJoCo worker threads per CPU device (null: the cores / the run's CPU "
                                           "devices); results do not depend on it")

    def check(self) -> None:
        _check(self.seeds >= 1, f"seeds must be >= 1, got {self.seeds}")
        _check(0 <= self.seed <= SEED_MAX, f"seed must be 0 to {SEED_MAX} (a 32-bit PRNG seed: larger ones repeat "
                                           f"smaller ones), got {self.seed}")
        _check(self.episodes >= 1, f"episodes must be >= 1, got {self.episodes}")
        _check(self.episodes <= INT32_MAX, f"episodes must be at most {INT32_MAX} (int32 episode counters), "
                                           f"got {self.episodes}")
        _check(self.env_steps is None or 1 <= self.env_steps <= INT32_MAX - 1,
               f"env_steps must be 1 to {INT32_MAX - 1} (int32 step counters) or null, got {self.env_steps}")
        _check(1 <= self.chunk <= INT32_MAX, f"chunk must be 1 to {INT32_MAX} (iterations of one compiled chunk, an "
                                             f"int32 counter; a chunk stops early once every learner is done), "
                                             f"got {self.chunk}")
        _check(self.devices is None or self.devices >= 1, f"devices must be >= 1 or null, got {self.devices}")
        _check(self.physics_threads is None or self.physics_threads >= 1,
               f"physics_threads must be >= 1 (null: the cores shared among the run's CPU devices), got {self.physics_threads}")


# -- run-time settings of one invocation (may change on resume) ---------------------------------------
NONFINITE = ("stop", "drop")


def _time_limit(key: str, v):
    if v is None:
        return None
    t = as_float(key, v)
    _check(t > 0, f"{key} must be > 0 (seconds) or null, got {t}")
    return t


def _out(v) -> str:
    """``out=``: a folder; null means the default ``runs``, an empty value is an error (it used to
    mean ``runs`` silently)."""
    if v is None:
        return "runs"
    _check(str(v).strip() != "", "out= must not be empty (leave it unset for runs/)")
    return os.path.expanduser(str(v))  # out='~/runs' (quoted: hydra's grammar has no ~)


@dataclasses.dataclass(frozen=True)
class Session(Section):
    """Where a run goes and how this invocation trains it (not part of the run's config)."""

    out: str = opt("runs", lambda k, v: _out(v), help="parent folder of run folders")
    name: Any = opt(None, help="run folder name (null: <task>-<method>-<timestamp>)")
    progress: bool = opt(True, as_bool, help="progress bar while training")
    time_limit_s: float | None = opt(None, _time_limit,
                                     help="stop at the first chunk boundary after this many seconds (null: no limit)")
    resume: str | None = opt(None,
                             help="a run folder: continue it from its latest checkpoint (its config.yaml is used)")
    overwrite: bool = opt(False, as_bool, help="clear an existing run folder <out>/<name> first (false: refuse it)")
    on_nonfinite: str = opt("stop",
                            help="a learner's non-finite update: stop the run (exit 3), or drop that learner and train "
                                 "the others on", choices=NONFINITE)
    cpu_devices: int | str | None = opt("auto", _cpu_devices,
                                        help="split the CPU into this many XLA devices (auto: the core count; null: "
                                             "XLA's one device); resume reuses the run's")



# -- checkpoints ------------------------------------------------------------------------------------
def _every(key: str, v) -> int:
    _check(v is None or (isinstance(v, int) and not isinstance(v, bool) and v >= 0),
           f"{key} must be a non-negative integer or null, got {v!r}")
    return int(v or 0)


def _min_interval(key: str, v) -> float:
    _check(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0,
           f"{key} must be a non-negative number of seconds, got {v!r}")
    return float(v)


def _keep(key: str, v):
    _check(v is None or (isinstance(v, int) and not isinstance(v, bool) and v >= 1),
           f"{key} must be a positive integer or null (keep all), got {v!r}")
    return v


@dataclasses.dataclass(frozen=True)
class CheckpointConfig(Section):
    """Orbax checkpoints of the whole carry in <run dir>/checkpoints, at chunk boundaries."""

    section: ClassVar[str] = "checkpoint"
    enabled: bool = opt(True, as_bool,
                        help="write checkpoints (a final one and one on Ctrl-C are always written when enabled)")
    every_episodes: int = opt(250, _every,
                              help="save when the slowest learner has passed another multiple of N episodes (0/null: "
                                   "off)")
    every_chunks: int = opt(None, _every, help="or every M chunks (0/null: off)")
    keep: int | None = opt(3, _keep, help="keep the last K checkpoints (null: all)")
    min_interval_s: float = opt(30.0, _min_interval,
                                help="a due periodic checkpoint waits until S seconds after the last one (0: never "
                                     "waits)")

    @classmethod
    def from_mapping(cls, block: Mapping | None):
        unknown = sorted(set(block or {}) - set(cls.keys()))
        if unknown:
            raise ConfigError(f"unknown checkpoint setting {unknown[0]!r}; choose from {', '.join(cls.keys())}")
        return super().from_mapping(block)


def checkpoint_config(checkpoint: CheckpointConfig | Mapping | None) -> CheckpointConfig | None:
    """The checkpoint settings of a run (``Run.train``'s ``checkpoint``, the CLI's ``checkpoint:``
    block): a section, or a mapping of some of its keys (the others take the defaults above; unknown
    keys or bad values raise ConfigError); None or ``enabled: false``: no checkpoints."""
    if isinstance(checkpoint, Mapping):
        checkpoint = CheckpointConfig.from_mapping(checkpoint)
    return checkpoint if checkpoint is not None and checkpoint.enabled else None


# -- live metrics (run-time settings; docs/live_metrics.md) -----------------------------------------------
@dataclasses.dataclass(frozen=True)
class LogConfig(Section):
    """What a training run shows and logs while it trains (may change on resume)."""

    section: ClassVar[str] = "log"
    tensorboard: bool = opt(False, as_bool, help="TensorBoard event files in the run folder at every chunk boundary "
                                                 "(needs wfjax[tensorboard]; docs/live_metrics.md)")
    progress_every_s: float = opt(10.0, _min_interval, help="when stderr is not a terminal: one plain progress line "
                                                           "every S seconds (0: every chunk)")

    @classmethod
    def from_mapping(cls, block: Mapping | None):
        unknown = sorted(set(block or {}) - set(cls.keys()))
        if unknown:
            raise ConfigError(f"unknown log setting {unknown[0]!r}; choose from {', '.join(cls.keys())}")
        return super().from_mapping(block)


# -- evaluation (scripts/evaluate.py) ----------------------------------------------------------------
def _at_least(lo: int, null_ok: bool = False, hi: int = INT32_MAX):
    def conv(key: str, v):
        if null_ok and v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(f"{key} must be an integer{' or null' if null_ok else ''}, got {v!r}")
        _check(v >= lo, f"{key} must be >= {lo}, got {v}")
        _check(v <= hi, f"{key} must be at most {hi}, got {v}")
        return v
    return conv


def _step(key: str, v):
    return "latest" if v in (None, "latest") else _at_least(0)(key, v)


def _run_dir(key: str, v):
    _check(v is not None and v != "", "missing run=<run dir>")
    return str(v)


@dataclasses.dataclass(frozen=True)
class EvalConfig(Section):
    """``scripts/evaluate.py`` options (see wfjax.cli.evaluate)."""

    run: str | None = opt(None, _run_dir, help="the run folder to evaluate (required)")
    step: int | str = opt("latest", _step, help="checkpoint step, or latest (the latest readable one); "
                                                "list_checkpoints=true lists them")
    episode: int | None = opt(None, _at_least(0, null_ok=True),
                              help="instead of step: the first checkpoint at or after this episode (of the slowest learner)")
    list_checkpoints: bool = opt(False, as_bool, help="print the checkpoints with the episodes each holds, and exit")
    episodes: int = opt(10, _at_least(1), help="evaluation episodes per learner")
    boltzmann: bool = opt(False, as_bool, help="also the Boltzmann policy at each learner's temperature (eq. 18)")
    seed: int = opt(0, _at_least(0, hi=SEED_MAX), help="evaluation seed (32-bit)")
    max_steps: int | None = opt(None, _at_least(1, null_ok=True),
                                help="control steps per episode (null: the env's episode length)")
    video: int | None = opt(None, _at_least(0, null_ok=True),
                            help="humanoid: a video and frame strip of this learner's greedy episode")
    video_format: str = opt("gif", help="video file format", choices=("gif", "mp4"))
    fps: int = opt(50, _at_least(1), help="video frames per second")
    pictures: bool = opt(True, as_bool, help="maze: eval-map.png with every learner's greedy path")

    def check(self) -> None:
        _check(self.step == "latest" or self.episode is None,
               f"step={self.step} and episode={self.episode}: give one of them (episode= picks the first checkpoint "
               "at or after that episode)")


# -- several processes (jax.distributed) -------------------------------------------------------------
def _coordinator(key: str, v):
    ok = v is None or (isinstance(v, str) and v.rpartition(":")[0] != "" and v.rpartition(":")[2].isdigit())
    _check(ok, f"{key} must be HOST:PORT (process 0's address) or null, got {v!r}")
    return v


@dataclasses.dataclass(frozen=True)
class DistributedConfig(Section):
    """One training process per host, the learner axis over all of their devices (``jax.distributed``).
    ``coordinator`` null: this process alone; HOST:PORT (process 0's): with
    ``processes`` and this process's ``process_id`` (under SLURM, e.g. ``$SLURM_NTASKS`` and
    ``$SLURM_PROCID``)."""

    section: ClassVar[str] = "distributed"
    coordinator: str | None = opt(None, _coordinator, help="HOST:PORT of process 0 (null: this process alone)")
    processes: int | None = opt(None, _at_least(1, null_ok=True),
                                help="with HOST:PORT: the number of processes (cpu_devices= is then per process)")
    process_id: int | None = opt(None, _at_least(0, null_ok=True),
                                 help="with HOST:PORT: this process's index, 0 .. processes - 1")

    @property
    def enabled(self) -> bool:
        return self.coordinator is not None

    def check(self) -> None:
        given = (self.processes is not None, self.process_id is not None)
        _check(self.enabled or not any(given), "distributed.processes and distributed.process_id go with "
               "distributed.coordinator=HOST:PORT")
        _check(not self.enabled or all(given), "distributed.coordinator=HOST:PORT needs distributed.processes and "
               "distributed.process_id")
        _check(not self.enabled or self.process_id < self.processes,
               f"distributed.process_id must be below distributed.processes ({self.processes}), got {self.process_id}")
