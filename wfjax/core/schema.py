"""Every configuration default, once: typed, frozen dataclasses, one per config section, each value
converted and checked in ``__post_init__`` (a one-line :class:`ConfigError` naming the key).

The YAML files in ``wfjax/configs/`` repeat these defaults only so that hydra knows the keys
(``key=value`` overrides, "valid keys" messages); ``tests/test_schema.py`` fails when a YAML value
differs from its default here. A YAML ``null`` means "not set at this level": the value comes from
the task file (``per_method``, then the task's own section) when it sets one, else from here. The
task files set only what differs from these defaults, which are the paper's maze values (§V).

This module imports nothing from wfjax: the learner, the training loop and the action sets build on it.
"""

from __future__ import annotations

import copy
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


def opt(default: Any = dataclasses.MISSING, conv=_same, key: str | None = None):
    """A field with its default (none: required), the conversion of a given value and (when it is
    not ``<section>.<name>``) the key error messages name."""
    return dataclasses.field(default=default, metadata={"conv": conv, "key": key})


class Section:
    """A config section: ``__post_init__`` converts every field (one-line errors naming its key)
    and then runs :meth:`check`. ``section`` is the key prefix of the messages ("" at top level)."""

    section: ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            conv = f.metadata.get("conv", _same)
            key = f.metadata.get("key") or (f"{self.section}.{f.name}" if self.section else f.name)
            object.__setattr__(self, f.name, conv(key, getattr(self, f.name)))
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


def _plain(v):
    return [_plain(x) for x in v] if isinstance(v, (tuple, list)) else v


# -- learner (eqs. 1, 17, 18) ---------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LearnerConfig(Section):
    """Hyper-parameters of Peng's Q(λ) and the exploration schedule (all per episode N_eps), with
    the maze's values of §V; ``grad_clip`` and ``trace_max`` come from the method section."""

    section: ClassVar[str] = "learner"
    gamma: float = opt(0.9, as_f32)
    lam: float = opt(0.9, as_f32)
    alpha0: float = opt(0.7, as_f32)
    alpha_decay: float = opt(0.002, as_f32)
    alpha_min: float = opt(0.0, as_f32)
    tau0: float = opt(0.03, as_f32)
    tau_decay: float = opt(0.001, as_f32)
    tau_min: float = opt(1e-30, as_f32)
    grad_clip: float = opt(math.inf, as_f32_or_inf, "method.grad_clip")  # C_maxgrad of eq. (17); inf = off
    trace_max: float = opt(math.inf, as_f32_or_inf, "method.trace_max")  # replacing-trace clip (DCOB: 1.0); inf = accumulating

    SWEEPABLE: ClassVar[tuple[str, ...]] = ("gamma", "lam", "alpha0", "alpha_decay", "alpha_min", "tau0",
                                             "tau_decay", "tau_min")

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

    def traced(self, **values) -> "LearnerConfig":
        """A copy holding the compiled loop's per-learner values (tracers of a checked
        LearnerConfig or sweep), which are neither converted nor checked again."""
        new = copy.copy(self)
        for k, v in values.items():
            object.__setattr__(new, k, v)
        return new

    def schedule(self) -> dict[str, float]:
        """The sweepable values (eq. 1 and the α/τ schedules), as in a run's config.yaml."""
        return {k: getattr(self, k) for k in self.SWEEPABLE}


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
    episodes: int = opt(conv=as_int, key="episodes")  # RunConfig.episodes
    sync_actions: bool = opt(True, as_bool)  # every learner decides at once (nav); humanoid: false
    finish_action: bool = opt(False, as_bool)  # reference: keep running the action after the episode ends
    bootstrap_terminal: bool = opt(False, as_bool)  # reference: bootstrap from V(x') at terminal states too
    select_before_update: bool = opt(False, as_bool)  # reference: choose the next action with the pre-update θ
    decide_fraction: float = opt(0.125, as_float)  # per-step schedule: decision slots per pass, a fraction of the batch
    decide_passes: int = opt(0, as_int)  # per-step schedule: passes of decision slots per control step (0: all due)
    microbatch: int | str = opt("auto", _microbatch)  # learners in consecutive chunks of at most this many (0: one batch)

    def check(self) -> None:
        _check(0 < self.decide_fraction <= 1, f"loop.decide_fraction must be in (0, 1], got {self.decide_fraction}")
        _check(self.decide_passes >= 0,
               f"loop.decide_passes must be >= 0 (0: until no learner waits), got {self.decide_passes}")

    def as_dict(self) -> dict:
        return {k: v for k, v in super().as_dict().items() if k != "episodes"}


# -- methods (action sets) ---------------------------------------------------------------------------
NORMS = ("l2", "max")


@dataclasses.dataclass(frozen=True)
class TrajectoryConfig(Section):
    """Options of the trajectory methods (DCOB, WF-DCOB): the cubic of eqs. 9-10 and its abbreviation."""

    section: ClassVar[str] = "method"
    norm: str = opt("l2")  # norm of the abbreviation distance and d_n (l2 = paper; max = reference maze)
    dn_floor: str = opt("eig")  # footnote 1: eig = max eigenvalue of Σ^Q (paper), std = its sqrt (reference)
    abbreviate: bool = opt(True, as_bool)
    hold_first: bool = opt(False, as_bool)  # the first command of each action is the current position (reference)

    def check(self) -> None:
        _check(self.norm in NORMS, f"method.norm must be l2 or max, got {self.norm!r}")
        _check(self.dn_floor in ("eig", "std", "none"),
               f"method.dn_floor must be eig, std or none, got {self.dn_floor!r}")


@dataclasses.dataclass(frozen=True)
class DCOBConfig(TrajectoryConfig):
    """DCOB (§III-B): discrete actions (BF k, interval factor g_ℓ)."""

    name: ClassVar[str] = "dcob"
    intervals: tuple[float, ...] = opt((0.3,), as_floats)  # interval factors g_ℓ
    abbreviate_distance: str = opt("joints")  # ||C_p(μ_k) − C_p(x)|| (paper) or ||μ_k − x|| ("state", reference crawl)
    grad_clip: float = opt(math.inf, as_f32_or_inf)  # C_maxgrad of eq. 17 (off for the linear DCOB)
    trace_max: float = opt(1.0, as_f32_or_inf)  # replacing trace (inf: accumulating)

    def check(self) -> None:
        super().check()
        _check(bool(self.intervals) and min(self.intervals) > 0,
               f"method.intervals must be a non-empty list of positive factors, got {list(self.intervals)}")
        _check(self.abbreviate_distance in ("joints", "state"),
               f"method.abbreviate_distance must be joints or state, got {self.abbreviate_distance!r}")


@dataclasses.dataclass(frozen=True)
class WFDCOBConfig(TrajectoryConfig):
    """WF-DCOB (§III-C, D): |K||I_R| wires tied to the BFs, U_i = (g_i, q_trg_i), eqs. 13-15."""

    name: ClassVar[str] = "wfdcob"
    interval_ranges: tuple[tuple[float, float], ...] = opt(((0.1, 0.5),), as_ranges)  # I_R
    Fn: float = opt(1.0, as_f32)  # eq. 13
    C: float = opt(1e-3, as_f32)  # smoothing factor of eq. 3
    eps: float = opt(1e-4, as_f32)  # ε of eq. 2
    interval_unit_from: str = opt("centre")  # centre: T_f = g·δC_p(x, μ_k) (paper); target: g·|q_trg − C_p x|_∞
    project_norm: str | None = opt(None)  # norm of the eq. 13 ball (None: norm); the reference always uses l2
    grad_clip: float = opt(1.0, as_f32_or_inf)  # C_maxgrad of eq. 17
    trace_max: float = opt(math.inf, as_f32_or_inf)  # accumulating traces

    def check(self) -> None:
        super().check()
        _check(bool(self.interval_ranges), "method.interval_ranges must not be empty")
        for a, b in self.interval_ranges:
            _check(0 < a <= b, f"method.interval_ranges: each range needs 0 < start <= end, got ({a}, {b})")
        _check(self.interval_unit_from in ("centre", "target"),
               f"method.interval_unit_from must be centre or target, got {self.interval_unit_from!r}")
        _check(self.project_norm in (None, *NORMS),
               f"method.project_norm must be l2, max or null (= method.norm), got {self.project_norm!r}")
        _check(self.Fn > 0, f"method.Fn must be > 0, got {self.Fn}")
        _wire_fitting_checks(self)


@dataclasses.dataclass(frozen=True)
class WFConfig(Section):
    """Plain wire-fitting (§V-B, §VI-B): U_i random over the control box, applied for T_WF seconds."""

    section: ClassVar[str] = "method"
    name: ClassVar[str] = "wf"
    wires: int = opt(20, as_int)
    u_range: float = opt(0.03, as_f32)  # half-width of the control box U_i is drawn from
    T_wf: float = opt(0.1, as_f32)
    C: float = opt(1e-3, as_f32)
    eps: float = opt(1e-4, as_f32)
    normalized: bool = opt(True, as_bool)  # wire controls in box-normalised units [-1, 1]
    grad_clip: float = opt(1.0, as_f32_or_inf)
    trace_max: float = opt(math.inf, as_f32_or_inf)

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


METHODS: dict[str, type[Section]] = {c.name: c for c in (DCOBConfig, WFDCOBConfig, WFConfig)}
MethodConfig = DCOBConfig | WFDCOBConfig | WFConfig


def method_config(name, *layers: Mapping | None) -> MethodConfig:
    """The section of method ``name`` (a one-line error for an unknown one) from its layers."""
    _check(name in METHODS, f"unknown method {name!r}; choose one of {', '.join(METHODS)}")
    return METHODS[name].layered(*layers)


# -- run options (the batch, devices, physics) ------------------------------------------------------
PHYSICS = ("auto", "mujoco", "mjx")  # also in envs.humanoid_physics (envs import no other layer; a test keeps them equal)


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

    seeds: int = opt(25, as_int)  # learners trained together (vmapped) in one compiled loop
    seed: int = opt(0, as_int)  # master seed; learner s uses fold_in(PRNGKey(seed), s)
    episodes: int = opt(1000, as_int)  # episodes per learner
    chunk: int = opt(500, as_int)  # scan iterations per compiled chunk
    bf: str | None = opt(None, _bf)  # basis functions: None = the task's set, or a .dat file
    devices: int | None = opt(None, as_opt_int)  # shard the learner axis over this many devices (None: all)
    pad: bool = opt(True, as_bool)  # pad the batch to a multiple of the device count
    physics: str = opt("auto")  # humanoid physics engine: auto (C MuJoCo on the CPU backend, else MJX), mujoco, mjx
    physics_threads: int | None = opt(None, as_opt_int)  # C MuJoCo threads per CPU device (None: cores / the run's CPU devices)

    def check(self) -> None:
        _check(self.seeds >= 1, f"seeds must be >= 1, got {self.seeds}")
        _check(0 <= self.seed <= SEED_MAX, f"seed must be 0 to {SEED_MAX} (a 32-bit PRNG seed: larger ones repeat "
                                           f"smaller ones), got {self.seed}")
        _check(self.episodes >= 1, f"episodes must be >= 1, got {self.episodes}")
        _check(self.episodes <= INT32_MAX, f"episodes must be at most {INT32_MAX} (int32 episode counters), "
                                           f"got {self.episodes}")
        _check(self.chunk >= 1, f"chunk must be >= 1, got {self.chunk}")
        _check(self.devices is None or self.devices >= 1, f"devices must be >= 1 or null, got {self.devices}")
        _check(self.physics in PHYSICS, f"physics must be one of {', '.join(PHYSICS)}, got {self.physics!r}")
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

    out: str = opt("runs", lambda k, v: _out(v))  # parent folder of run folders
    name: Any = opt(None)  # run folder name (None: <task>-<method>-<timestamp>)
    progress: bool = opt(True, as_bool)  # tqdm progress bar
    time_limit_s: float | None = opt(None, _time_limit)  # stop at the first chunk boundary after this
    resume: str | None = opt(None)  # a run folder to continue from its latest checkpoint
    overwrite: bool = opt(False, as_bool)  # clear an existing run folder first
    on_nonfinite: str = opt("stop")  # a non-finite update: stop the run, or drop that learner
    cpu_devices: int | str | None = opt("auto", _cpu_devices)  # XLA CPU devices (auto: the core count; wfjax.train.devices)

    def check(self) -> None:
        _check(self.on_nonfinite in NONFINITE, f"on_nonfinite must be stop or drop, got {self.on_nonfinite!r}")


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
    enabled: bool = opt(True, as_bool)
    every_episodes: int = opt(250, _every)  # when the slowest learner passes another multiple of N (0/None: off)
    every_chunks: int = opt(None, _every)  # or every M chunks (0/None: off)
    keep: int | None = opt(3, _keep)  # the last K checkpoints (None: all)
    min_interval_s: float = opt(30.0, _min_interval)  # a due periodic one waits until this long after the last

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

    run: str | None = opt(None, _run_dir)  # the run folder (required)
    step: int | str = opt("latest", _step)  # checkpoint step, or latest
    episodes: int = opt(10, _at_least(1))  # evaluation episodes per learner
    boltzmann: bool = opt(False, as_bool)  # also the Boltzmann policy at each learner's τ
    seed: int = opt(0, _at_least(0, hi=SEED_MAX))  # a 32-bit PRNG seed
    max_steps: int | None = opt(None, _at_least(1, null_ok=True))  # None: the env's episode length
    video: int | None = opt(None, _at_least(0, null_ok=True))  # humanoid: a video of this learner
    video_format: str = opt("gif")
    fps: int = opt(50, _at_least(1))
    pictures: bool = opt(True, as_bool)  # the maze's eval-map.png

    def check(self) -> None:
        _check(self.video_format in ("gif", "mp4"), f"video_format must be gif or mp4, got {self.video_format!r}")


# -- several processes (jax.distributed) -------------------------------------------------------------
def _coordinator(key: str, v):
    ok = v is None or (isinstance(v, str) and v.rpartition(":")[0] != "" and v.rpartition(":")[2].isdigit())
    _check(ok, f"{key} must be HOST:PORT (process 0's address) or null, got {v!r}")
    return v


@dataclasses.dataclass(frozen=True)
class DistributedConfig(Section):
    """One training process per host, the learner axis over all of their devices (``jax.distributed``;
    README, "Several hosts"). ``coordinator`` null: this process alone; HOST:PORT (process 0's): with
    ``processes`` and this process's ``process_id`` (under SLURM, e.g. ``$SLURM_NTASKS`` and
    ``$SLURM_PROCID``)."""

    section: ClassVar[str] = "distributed"
    coordinator: str | None = opt(None, _coordinator)
    processes: int | None = opt(None, _at_least(1, null_ok=True))
    process_id: int | None = opt(None, _at_least(0, null_ok=True))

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
