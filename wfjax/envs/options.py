"""The options of the built-in envs (``task.env.<key>``), each defined once: a frozen dataclass per env
whose fields are the option's name, type, default and (in ``metadata``) its one-line ``help`` and,
for a closed set of values, its ``choices``. The env classes take their keywords from these
(:class:`~wfjax.envs.nav.Navigation` is a :class:`NavOptions`; :class:`~wfjax.envs.humanoid.Humanoid`
builds a :class:`HumanoidOptions`), and the command line's ``task.env`` block, its checks, ``--help``
and docs/configuration.md are generated from them (:mod:`wfjax.cli.options`).

This module imports nothing but the standard library, so that listing the options (``--help``)
loads neither JAX nor MuJoCo.
"""

from __future__ import annotations

import dataclasses

PHYSICS = ("auto", "mujoco", "mjx")  # the humanoid's engines (wfjax.envs.humanoid_physics); auto: C MuJoCo on the CPU
GAINS = ("reference", "paper")  # PD gain sets of wfjax.envs.humanoid_model.GAINS
CONES = ("pyramidal", "elliptic")  # MuJoCo's friction cones
CONTROL_DT = 0.005  # the humanoid's control cycle [s] (docs/humanoid.md#contacts)


def option(default, help: str, choices: tuple | None = None):
    """A dataclass field that is a ``task.env`` option: its default and one-line meaning."""
    return dataclasses.field(default=default, metadata={"help": help, "choices": choices})


def option_fields(options_cls) -> tuple[dataclasses.Field, ...]:
    """The option fields of an options dataclass (those with a ``help``), in their order."""
    return tuple(f for f in dataclasses.fields(options_cls) if f.metadata.get("help"))


_TYPES = {"float": float, "int": int, "bool": bool, "str": str}


def option_type(field: dataclasses.Field):
    """The type a value of option ``field`` is checked for: ``float``, ``int``, ``bool`` or ``str``, else
    the annotation's text (``"tuple[float, float]"``), ``| None`` dropped (null always passes)."""
    t = field.type
    text = t if isinstance(t, str) else t.__name__ if isinstance(t, type) else str(t)
    text = " | ".join(p for p in text.split(" | ") if p.strip() != "None").strip()
    return _TYPES.get(text, text)


def defaults(options_cls) -> dict:
    """``{key: default}`` of the options (tuples as lists, as YAML holds them)."""
    return {f.name: list(f.default) if isinstance(f.default, tuple) else f.default for f in option_fields(options_cls)}


@dataclasses.dataclass(frozen=True)
class NavOptions:
    """The maze's options (paper §V and the reference implementation)."""

    start: tuple[float, float] = option((-0.8, 0.1), "start position (x1, x2) in the map [-1, 1]²")
    goal: tuple[float, float] = option((0.75, 0.0), "goal centre (x1, x2) in the map [-1, 1]²")
    goal_radius: float = option(0.15, "radius of the goal region")
    max_power: float = option(0.03, "largest |control| (displacement per 0.01 s step)")
    wind1: float = option(0.01, "wind strength of the first wind field")
    wind2: float = option(0.08, "wind strength of the second wind field")
    step_cost: float = option(-25.0, "reward per unit of path length")
    exit_penalty: float = option(-0.5, "reward for leaving the map (once per episode)")
    goal_reward: float = option(1.0, "reward for reaching the goal (once per episode)")
    max_time: float = option(100.0, "episode time limit [s]")
    walls: bool = option(True, "the reference map's walls (false: an empty map)")


@dataclasses.dataclass(frozen=True)
class PhysicsConfig:
    """The humanoid's MuJoCo options, chosen by the physics-step study (results/humanoid_physics_step/)
    and the crawl fidelity study (results/humanoid_fidelity/)."""

    gains: str = option("reference", "PD gains: reference (Kp 2.5, Kd 0.08, 1.029 N m; results/humanoid_fidelity) "
                        "or paper (5.0, 1.6, 2.06; §VI)", GAINS)
    physics_dt: float = option(0.001, "MuJoCo step [s]; must divide the 5 ms control step "
                               "(results/humanoid_physics_step)")
    iterations: int = option(4, "Newton solver iterations")
    ls_iterations: int = option(6, "Newton solver line-search iterations")
    self_collision: bool = option(True, "keep the MJCF's self-collision pair list")
    # rotor inertia: lets a 1 ms step reproduce a 0.1 ms one with the damping-dominated paper gains,
    # while changing the 0.1 ms behaviour by < 0.01 rad (study)
    armature: float = option(1e-4, "rotor inertia added to every hinge [kg m²]")
    # ODE (docs/humanoid.md#contacts): mu = ∞ (no slip), k = 1e6 N/m and c = 800 N·s/m per contact point, all
    # non-jointed link pairs collide. 100, an int: as the config.yaml of every run folder records it.
    friction: float | None = option(100, "sliding friction of every contact (ODE reference: infinite, no slip; "
                                    "null: the MJCF's 2)")
    contact_timeconst: float | None = option(None, "solref[0] of every contact [s] (null: the MJCF's 0.005)")
    contact_dampratio: float | None = option(None, "solref[1] of every contact (null: the MJCF's 1)")
    noslip_iterations: int = option(0, "MuJoCo's no-slip solver iterations (0: off)")
    cone: str = option("elliptic", "friction cone (the MJCF's: pyramidal; a large friction needs elliptic)", CONES)
    collide_all: bool = option(False, "every non-jointed link pair collides (ODE reference) instead of the "
                               "MJCF's pair list")

    @property
    def dt(self) -> float:
        """The physics step [s]."""
        return float(self.physics_dt)

    @property
    def n_sub(self) -> int:
        n = round(CONTROL_DT / self.dt) if self.dt > 0 else 0
        if n < 1 or abs(n * self.dt - CONTROL_DT) > 1e-9:
            raise ValueError(f"physics dt {self.dt} must divide the control step {CONTROL_DT}")
        return n


@dataclasses.dataclass(frozen=True)
class HumanoidOptions(PhysicsConfig):
    """The humanoid's options: its MuJoCo options and the episode length."""

    max_time: float | None = option(None, "episode time limit [s] (null: the task's, 20 crawl, 5 jump)")

    def physics(self) -> PhysicsConfig:
        """The MuJoCo options alone."""
        return PhysicsConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(PhysicsConfig)})


@dataclasses.dataclass(frozen=True)
class MujocoTaskOptions:
    """The options of Gymnasium's MuJoCo robots (:class:`wfjax.envs.mujoco_task.MujocoTask`; docs/gym_tasks.md)."""

    joints: str | None = option(None, "the joints DCOB drives, comma-separated (null: every joint with a motor)")
    kp: float | None = option(None, "PD gain [N m/rad] (null: the robot's, wfjax/envs/mujoco_task.py ROBOTS)")
    kd: float | None = option(None, "PD damping [N m s/rad] (null: the robot's)")
    clip: float = option(1.0, "the PD command is clipped to this fraction of each motor's ctrlrange")
    max_steps: int = option(1000, "control steps per episode (Gymnasium's TimeLimit)")


# the options of each built-in task's env, readable without importing the env (its class has them
# as ``Options``: tests/test_options.py keeps the two equal)
TASK_OPTIONS = {"nav": NavOptions, "crawl": HumanoidOptions, "jump": HumanoidOptions,
                "hopper": MujocoTaskOptions, "walker2d": MujocoTaskOptions, "halfcheetah": MujocoTaskOptions}
