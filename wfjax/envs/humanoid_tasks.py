"""The humanoid's tasks, crawling and jumping (paper §VI; docs/humanoid.md#crawl, docs/humanoid.md#jump),
as named reward terms over the filtered floor contacts.

A humanoid task is a small object that :class:`wfjax.envs.humanoid.Humanoid` steps once per physics
substep, after the engine and the contact filter:

* ``name``, ``max_time`` (default episode limit [s]) and ``reward_terms`` (the names of its terms, in
  the order they are summed);
* ``initial() -> dict``: its own state (a dict of scalar arrays) at the start of an episode;
* ``terms(state, contact, sub, h) -> (dict, state)``: the reward of each term over one physics step
  of ``h`` seconds, from the filtered contact flags ``contact`` (18,) and the substep's torso height
  ``sub.z`` and velocity ``sub.vxy``; the humanoid sums them in ``reward_terms`` order;
* ``ends(state, reward_sum) -> bool``: the episode ends in a failure state (terminal);
* ``start_action(state, done) -> state``: a new action starts (re-arm "once per action" terms).

Rewards are written per second and multiplied by ``h`` (the authors' reference implementation gave
them per 0.2 ms physics step: 0.01·vx per step = 50·vx per second), so the sum over a control step
does not depend on the physics step.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from wfjax.envs import humanoid_model as hm

# Task constants (docs/humanoid.md#crawl, docs/humanoid.md#jump), per second unless stated.
CRAWL_VX_GAIN = 50.0  # 0.01 per 0.2 ms step
CRAWL_VY2_GAIN = -500.0  # −0.1 per 0.2 ms step
CRAWL_FALL_PENALTY = -4.0  # once per action (L0 or L1 touches)
CRAWL_SUM_MIN = -40.0  # episode ends (failure) when the reward sum falls below
CRAWL_MAX_TIME = 20.0
JUMP_Z_GAIN = 50.0  # 0.01·z per 0.2 ms step while no link touches
JUMP_HEAD_PENALTY = -2.0  # L0/L1 touches: penalty and end
JUMP_LIMB_PENALTY = -1.0  # any link of hm.JUMP_LIMB_LINKS touches: penalty and end
JUMP_MAX_TIME = 5.0


def head_down(contact: jax.Array) -> jax.Array:
    """The torso (L0) or the head (L1) touches the floor."""
    return contact[hm.TORSO] | contact[hm.HEAD]


class Crawl:
    """Crawl forward (docs/humanoid.md#crawl): ``velocity`` = (50·vx − 500·vy²)·h (forward speed, less
    sideways drift) and ``fall`` = −4 the first time in an action that the torso or head touches;
    the episode fails once its reward sum falls below −40."""

    name = "crawl"
    max_time = CRAWL_MAX_TIME
    reward_terms = ("velocity", "fall")

    def initial(self) -> dict:
        return {"fall_armed": jnp.array(True)}

    def terms(self, state: dict, contact: jax.Array, sub: Any, h: float) -> tuple[dict, dict]:
        vx, vy = sub.vxy[0], sub.vxy[1]
        pen = state["fall_armed"] & head_down(contact)
        terms = {"velocity": (CRAWL_VX_GAIN * vx + CRAWL_VY2_GAIN * vy * vy) * h,
                 "fall": jnp.where(pen, CRAWL_FALL_PENALTY, 0.0)}
        return terms, {"fall_armed": state["fall_armed"] & ~pen}

    def ends(self, state: dict, reward_sum: jax.Array) -> jax.Array:
        return reward_sum < CRAWL_SUM_MIN

    def start_action(self, state: dict, done: jax.Array) -> dict:
        return {"fall_armed": state["fall_armed"] | ~done}


class Jump:
    """Jump high (docs/humanoid.md#jump): ``height`` = 50·z·h while no link touches the floor, ``head``
    = −2 when the torso or head touches and ``limb`` = −1 when a link other than the feet and shanks
    touches (:data:`~wfjax.envs.humanoid_model.JUMP_LIMB_LINKS`); either touch ends the episode (failure)."""

    name = "jump"
    max_time = JUMP_MAX_TIME
    reward_terms = ("height", "head", "limb")

    def __init__(self):
        limb = np.zeros(hm.N_LINKS, bool)
        limb[list(hm.JUMP_LIMB_LINKS)] = True
        self._limb_mask = jax.device_put(limb)

    def initial(self) -> dict:
        return {"head_hit": jnp.array(False), "limb_hit": jnp.array(False)}

    def terms(self, state: dict, contact: jax.Array, sub: Any, h: float) -> tuple[dict, dict]:
        airborne = ~jnp.any(contact)
        pen_h = ~state["head_hit"] & head_down(contact)
        pen_l = ~state["limb_hit"] & jnp.any(contact & self._limb_mask)
        terms = {"height": jnp.where(airborne, JUMP_Z_GAIN * sub.z * h, 0.0),
                 "head": jnp.where(pen_h, JUMP_HEAD_PENALTY, 0.0),
                 "limb": jnp.where(pen_l, JUMP_LIMB_PENALTY, 0.0)}
        return terms, {"head_hit": state["head_hit"] | pen_h, "limb_hit": state["limb_hit"] | pen_l}

    def ends(self, state: dict, reward_sum: jax.Array) -> jax.Array:
        # sticky flags: after a touch the episode is over (done is sticky), so this equals "touched now"
        return state["head_hit"] | state["limb_hit"]

    def start_action(self, state: dict, done: jax.Array) -> dict:
        return state


TASKS = {"crawl": Crawl, "jump": Jump}


def sum_terms(terms: dict, names: tuple[str, ...]) -> jax.Array:
    """The reward: the terms added left to right in ``names`` order (a fixed order of float operations)."""
    total = terms[names[0]]
    for n in names[1:]:
        total = total + terms[n]
    return total
