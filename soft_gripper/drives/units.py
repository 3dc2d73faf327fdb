"""The unit conversions between one joint and its drive (:class:`JointDrive`).

* position: ``θ = s · counts · 2π / (N · cpr)`` (counts are motor-side encoder
  increments, 0x6064; ``N`` the gear ratio, ``s`` = ±1 the direction sign);
* velocity: ``ω = s · v · 2π / (N · cpr)`` for a drive reporting increments per second
  (0x606C), or ``ω = s · v · 2π / (60 · N)`` for one reporting motor revolutions per
  minute;
* torque: the joint torque ``τ`` is ``N`` times the motor torque, and CiA 402's target
  torque (0x6071) is in thousandths of the motor's rated torque ``τ_r`` (0x6076), so
  ``t‰ = round(1000 · s · τ / (N · τ_r))`` and back ``τ = s · t‰ · N · τ_r / 1000``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .objects import INT16_MAX, PERMILLE


@dataclass(frozen=True)
class JointDrive:
    """One joint's drive: CANopen node and the units between joint and drive.

    Attributes
    ----------
    joint : str
        Joint name of the topic contract.
    node_id : int
        CANopen node id, 1-127.
    gear_ratio : float
        N = motor turns per joint turn (> 0).
    counts_per_rev : int
        Encoder increments per motor revolution as the drive counts them
        (4 × lines for a quadrature encoder).
    torque_constant_nm_per_a : float
        k_t of the motor, N·m/A (rated current = rated torque / k_t).
    rated_torque_nm : float
        Motor rated torque τ_r, N·m: the drive's 0x6076 (mN·m) must agree.
    direction : int
        +1 if positive motor counts turn the joint positively, −1 if not.
    max_joint_torque_nm : float
        |τ| limit at the joint, N·m; written to the drive's 0x6072 too.
    min_position_rad, max_position_rad : float
        Joint travel allowed, rad: outside it the driver quick-stops the drive
        (set them inside the mechanical end stops, with the stopping distance).
    velocity_unit : str
        What 0x606C reports: ``increments_per_s`` or ``rpm`` (motor side).
    """

    joint: str
    node_id: int
    gear_ratio: float
    counts_per_rev: int
    torque_constant_nm_per_a: float
    rated_torque_nm: float
    direction: int = 1
    max_joint_torque_nm: float = math.inf
    min_position_rad: float = -math.pi
    max_position_rad: float = math.pi
    velocity_unit: str = 'increments_per_s'

    # -- derived scales -----------------------------------------------------
    @property
    def rad_per_count(self) -> float:
        """Joint radians per motor increment: 2π / (N · cpr)."""
        return 2.0 * math.pi / (self.gear_ratio * self.counts_per_rev)

    @property
    def rated_current_a(self) -> float:
        return self.rated_torque_nm / self.torque_constant_nm_per_a

    @property
    def nm_per_permille(self) -> float:
        """Joint N·m per unit of 0x6071/0x6077: N · τ_r / 1000."""
        return self.gear_ratio * self.rated_torque_nm / PERMILLE

    @property
    def max_torque_permille(self) -> int:
        """0x6072 for ``max_joint_torque_nm`` (capped at the object's range)."""
        if not math.isfinite(self.max_joint_torque_nm):
            return INT16_MAX
        return int(min(INT16_MAX, math.floor(self.max_joint_torque_nm / self.nm_per_permille)))

    # -- conversions --------------------------------------------------------
    def counts_to_rad(self, counts: int) -> float:
        return self.direction * counts * self.rad_per_count

    def rad_to_counts(self, rad: float) -> int:
        return int(round(self.direction * rad / self.rad_per_count))

    def velocity_to_rad_s(self, v: int) -> float:
        if self.velocity_unit == 'rpm':
            return self.direction * v * 2.0 * math.pi / (60.0 * self.gear_ratio)
        return self.direction * v * self.rad_per_count

    def torque_to_permille(self, torque_nm: float) -> int:
        """0x6071 for a joint torque, rounded, saturated at ±``max_torque_permille``."""
        t = int(round(self.direction * torque_nm / self.nm_per_permille))
        lim = self.max_torque_permille
        return max(-lim, min(lim, t))

    def permille_to_torque(self, permille: int) -> float:
        return self.direction * permille * self.nm_per_permille
