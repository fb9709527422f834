"""Where the escapee is placed and how it moves (paper, Fig. 3 and the baseline section).

Each scenario is a frozen dataclass of its numbers; ``begin(rng, chaser_start)`` draws one
episode's plan, whose ``place(chaser_pose)`` gives the escapee's pose at reset and after every
catch and whose ``move(pose, dt)`` advances a scripted target. The paper gives no cone angle or
ring radii; the defaults below are ours (2-3 m ahead within +-30 deg, as in our feasibility runs).

=================  ==========================================================  ==========  =====
name               placement                                                    escapee     steps
=================  ==========================================================  ==========  =====
``static_zigzag``  zigzag vertices (below); Algorithm 1's generation-1 pi_a^0   still       2000
``cone``           r in [2, 3] m, bearing in [-30, 30] deg of the chaser's      still       2000
                   current heading
``circular``       r in [2, 3] m, bearing in [-180, 180) deg                    still       2000
``straight``       50 m straight ahead (not in the paper: the top-speed test)    still       2000
``turn``           r in [5, 8] m, bearing in [-90, 90] deg (not in the paper:   still       2000
                   the Laikago locomotion prior's task: run fast, turn at speed)
``zigzag``         vertices drawn at reset in the start frame: x advances       still       2000
                   U[1.5, 2.5] m per vertex, y alternates sides at U[1, 2] m
``sine``           starts 2 m ahead; moves at 2 m/s along y = A sin(w (x - 2)),  scripted    10000
                   A in [2, 4] m, w in [0.1 pi, pi] rad/m; ends on catch, or
                   on escape when d > 3 m
``learned``        as ``cone``; the escapee agent's actions move the dot-bot    the agent   2000
``unseen``         as ``learned``, but a catch ends the episode and a time-out   the agent   10000
                   counts as an escape (the held-out test, Table II bottom)
=================  ==========================================================  ==========  =====

In the placement scenarios a catch re-places the escapee and the episode goes on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, Union

import numpy as np

from chase_escape.core.geometry import SCALAR, Pose2D, local_to_planar, wrap_angle


class Plan(Protocol):
    """One episode's escapee plan."""

    def place(self, chaser: Pose2D) -> Pose2D: ...

    def move(self, pose: Pose2D, dt: float) -> Pose2D: ...


class _StillPlan:
    """Base for plans whose target does not move by itself."""

    def move(self, pose: Pose2D, dt: float) -> Pose2D:
        return pose


class _RingPlan(_StillPlan):
    def __init__(self, rng: np.random.Generator, cfg: Cone) -> None:
        self.rng, self.cfg = rng, cfg

    def place(self, chaser: Pose2D) -> Pose2D:
        c, rng = self.cfg, self.rng
        r = rng.uniform(c.min_radius, c.max_radius)
        bearing = math.radians(rng.uniform(-c.half_angle_deg, c.half_angle_deg))
        x, y = local_to_planar(chaser, r * math.cos(bearing), r * math.sin(bearing))
        return Pose2D(x, y, rng.uniform(-math.pi, math.pi))


class _ZigzagPlan(_StillPlan):
    def __init__(self, rng: np.random.Generator, cfg: Zigzag, start: Pose2D) -> None:
        self.rng, self.cfg, self.start = rng, cfg, start
        self.side = 1.0 if rng.random() < 0.5 else -1.0
        self.x = 0.0
        self.vertices = [self._draw() for _ in range(cfg.num_vertices)]
        self.next = 0

    def _draw(self) -> Pose2D:
        c = self.cfg
        self.x += self.rng.uniform(*c.forward_step)
        y = self.side * self.rng.uniform(*c.lateral_offset)
        self.side = -self.side
        x, y = local_to_planar(self.start, self.x, y)
        return Pose2D(x, y, self.start.yaw)

    def place(self, chaser: Pose2D) -> Pose2D:
        if self.next == len(self.vertices):  # more catches than drawn vertices: extend the pattern
            self.vertices.append(self._draw())
        self.next += 1
        return self.vertices[self.next - 1]


class SinePlan:
    def __init__(self, rng: np.random.Generator, cfg: Sine, start: Pose2D) -> None:
        self.cfg, self.start = cfg, start
        self.amplitude = rng.uniform(*cfg.amplitude)
        self.frequency = rng.uniform(cfg.frequency[0], cfg.frequency[1])
        self.u = cfg.start_ahead  # x along the curve, in the start frame

    def _pose(self) -> Pose2D:
        return Pose2D(*sine_pose(self.u, self.amplitude, self.frequency, self.cfg, self.start))

    def place(self, chaser: Pose2D) -> Pose2D:
        return self._pose()

    def move(self, pose: Pose2D, dt: float) -> Pose2D:
        self.u = sine_advance(self.u, self.amplitude, self.frequency, self.cfg, dt)
        return self._pose()


def sine_advance(u: Any, amplitude: Any, frequency: Any, cfg: Sine, dt: float, xp: Any = SCALAR) -> Any:
    """The sine target's curve parameter (x in the start frame) after ``dt`` at arc-length speed
    ``cfg.speed``: ``dx = v dt / sqrt(1 + y'(x)^2)``; on floats (``xp=SCALAR``) or arrays (``xp=numpy``)."""
    off = u - cfg.start_ahead
    slope = amplitude * frequency * xp.cos(frequency * off)
    return u + cfg.speed * dt / xp.sqrt(1.0 + slope * slope)


def sine_pose(
    u: Any, amplitude: Any, frequency: Any, cfg: Sine, start: Pose2D, xp: Any = SCALAR
) -> tuple[Any, Any, Any]:
    """The target's world ``(x, y, yaw)`` at curve parameter ``u``: on ``y = A sin(w (x - start_ahead))``
    in the start frame, heading along the curve."""
    off = u - cfg.start_ahead
    x, y = local_to_planar(start, u, amplitude * xp.sin(frequency * off))
    slope = amplitude * frequency * xp.cos(frequency * off)
    return x, y, wrap_angle(start.yaw + xp.arctan(slope))


@dataclass(frozen=True)
class Cone:
    """Escapee in a ring sector ahead of the chaser (radii in m, half-angle in degrees)."""

    name: ClassVar[str] = "cone"
    escapee_acts: ClassVar[bool] = False
    end_on_catch: ClassVar[bool] = False
    min_radius: float = 2.0
    max_radius: float = 3.0
    half_angle_deg: float = 30.0
    max_steps: int = 2000
    escape_distance: float | None = None

    def begin(self, rng: np.random.Generator, chaser_start: Pose2D) -> Plan:
        return _RingPlan(rng, self)


@dataclass(frozen=True)
class Circular(Cone):
    """As :class:`Cone` over the full ring, so targets appear behind the chaser too."""

    name: ClassVar[str] = "circular"
    half_angle_deg: float = 180.0


@dataclass(frozen=True)
class Straight(Cone):
    """A still target straight ahead, farther than any chaser runs in an episode: the top-speed
    test (not in the paper). A chaser trained here learns only to run forward fast without
    falling (Eq. 1's progress term is its forward speed), which bounds what a robot can reach."""

    name: ClassVar[str] = "straight"
    min_radius: float = 50.0
    max_radius: float = 50.0
    half_angle_deg: float = 0.0


@dataclass(frozen=True)
class Turn(Cone):
    """Still targets 5-8 m away at bearings within +-90 deg of the chaser's heading, re-placed on
    every catch (not in the paper): the task of the Laikago's locomotion prior. Farther than the
    cone's, so that a chaser is paid to run fast, and wide, so that it turns at speed after every
    catch; near enough that a 2 m/s runner catches two or three in a 6-s episode."""

    name: ClassVar[str] = "turn"
    min_radius: float = 5.0
    max_radius: float = 8.0
    half_angle_deg: float = 90.0


@dataclass(frozen=True)
class Learned(Cone):
    """Cone placement; the escapee agent's twist actions drive the dot-bot."""

    name: ClassVar[str] = "learned"
    escapee_acts: ClassVar[bool] = True


@dataclass(frozen=True)
class Unseen(Learned):
    """The held-out adversary test (paper Sec. V-E): ``learned`` placement and escapee, one catch
    ends the episode, a time-out is an escape (as on the sine curves)."""

    name: ClassVar[str] = "unseen"
    end_on_catch: ClassVar[bool] = True
    # The paper gives no length for this test; the sine test's 20 s. In 4 s a 2.5 m/s chaser
    # cannot close a 2-3 m gap on a 2 m/s target fleeing straight (it takes 4-6 s).
    max_steps: int = 10000


@dataclass(frozen=True)
class Zigzag:
    """Zigzag vertices drawn at reset in the chaser's start frame, served in order on each catch."""

    name: ClassVar[str] = "zigzag"
    escapee_acts: ClassVar[bool] = False
    end_on_catch: ClassVar[bool] = False
    forward_step: tuple[float, float] = (1.5, 2.5)
    lateral_offset: tuple[float, float] = (1.0, 2.0)
    num_vertices: int = 32
    max_steps: int = 2000
    escape_distance: float | None = None

    def begin(self, rng: np.random.Generator, chaser_start: Pose2D) -> Plan:
        return _ZigzagPlan(rng, self, chaser_start)


@dataclass(frozen=True)
class StaticZigzag(Zigzag):
    """Algorithm 1's initial adversary pi_a^0: a still dot-bot on zigzag vertices (same numbers)."""

    name: ClassVar[str] = "static_zigzag"


@dataclass(frozen=True)
class Sine:
    """A target running at ``speed`` along ``y = A sin(w (x - start_ahead))`` (paper, sine test)."""

    name: ClassVar[str] = "sine"
    escapee_acts: ClassVar[bool] = False
    end_on_catch: ClassVar[bool] = True
    amplitude: tuple[float, float] = (2.0, 4.0)
    frequency: tuple[float, float] = (0.1 * math.pi, math.pi)
    speed: float = 2.0
    start_ahead: float = 2.0
    max_steps: int = 10000
    escape_distance: float | None = 3.0

    def begin(self, rng: np.random.Generator, chaser_start: Pose2D) -> Plan:
        return SinePlan(rng, self, chaser_start)


ScenarioConfig = Union[Cone, Zigzag, Sine]
SCENARIOS: dict[str, type[ScenarioConfig]] = {
    cls.name: cls for cls in (StaticZigzag, Cone, Circular, Straight, Turn, Zigzag, Sine, Learned, Unseen)
}


def scenario_config(scenario: str | ScenarioConfig, **overrides: Any) -> ScenarioConfig:
    """Resolve a scenario name or config, applying keyword overrides to its fields."""
    if isinstance(scenario, str):
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario: expected one of {sorted(SCENARIOS)}, got {scenario!r}")
        scenario = SCENARIOS[scenario]()
    elif not isinstance(scenario, tuple(SCENARIOS.values())):
        raise TypeError(f"scenario: expected a name or a scenario config, got {scenario!r}")
    return dataclasses.replace(scenario, **overrides) if overrides else scenario
