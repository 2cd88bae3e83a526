"""The drums' and mesh walls' rotation on the host: each one's speed and the angle it has turned through.

A drum turns at a constant angular velocity between speed changes, so its
angle is kept as (angle [rad], step) at the last change plus speed x dt x the
steps since; a resumed run restores those pairs and turns the same.
"""
from ..core.arguments import real


class DrumMotion:
    """Speeds [rad/s] and turns of the drums, keyed by their wall index."""

    def __init__(self):
        self.speeds: dict = {}
        self.turns: dict = {}      # wall index -> (angle [rad], step) when its speed was last set

    def add(self, wall: int, angular_velocity: float):
        self.speeds[wall] = angular_velocity
        self.turns[wall] = (0.0, 0)

    def check(self, wall):
        if wall not in self.speeds:
            raise ValueError(f"wall must be the index of a Drum, a MeshWall or a PlaneWall with an axis (the "
                             f"walls that turn), one of {sorted(self.speeds)}, "
                             f"got {wall!r}")

    def set_speed(self, wall: int, angular_velocity, step: int, dt: float) -> float:
        """Change drum ``wall``'s speed at ``step``; return the new speed (validated)."""
        self.check(wall)
        omega = real("angular_velocity", angular_velocity)
        self.turns[wall] = (self.angle(wall, step, dt), step)
        self.speeds[wall] = omega
        return omega

    def angle(self, wall: int, step: int, dt: float) -> float:
        """Angle [rad] drum ``wall`` has turned through by ``step``."""
        self.check(wall)
        angle, since = self.turns[wall]
        return angle + self.speeds[wall] * dt * (step - since)
