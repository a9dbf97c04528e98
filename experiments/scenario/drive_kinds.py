"""The drive kinds, one class each: its keys, its checks and what it gives the ring.

A ``[drive]`` table (the first ``[[drive]]``) is one of these, picked by ``mode`` (and, for a
controlled drive, ``action``): pydantic's discriminated union ``DRIVE``.  Each kind owns

- its keys (the fields) and the checks across them;
- whether the drive pulley is prescribed (``prescribed``);
- the force–time load on the free pulley (``pulley_load``) and its brakes (``brakes``);
- whether the run is a stop (``stopping``) and its one summary line (``describe``).

The keys of one drive unit (position, inertia, share, ...) are ``DriveUnit``'s, for every drive.
The kinds are data: what each gives the ring that is physics (its motion, the forces that
depend on the belt state, with their tangents) is built in ``model.drives``.  A new kind is one
class, registered with ``DRIVE.register(tag, cls)`` (here or from a user's module), with its
forces, if it has any of its own, registered with ``model.drives.own_controller``;
``tests/test_scenario.py`` and ``docs/architecture.md`` add one each.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import model_validator

from beltlab.experiments.errors import MISSING
from beltlab.experiments.scenario.schema import (
    PROFILES,
    boolean,
    choice,
    fraction,
    number,
    rotor_steps,
    time_series,
)
from beltlab.experiments.scenario.schema import torque_curve as motor_curve
from beltlab.experiments.scenario.sections import (
    Kinds,
    NonNegative,
    Number,
    Pairs,
    PositiveOr,
    Problem,
    Section,
    checked,
    suggest,
)


class DriveUnit(Section):
    """One drive pulley and its motor: where it sits, its inertia, its part of the demand."""

    toml_table: ClassVar = "drive"

    units: ClassVar = {"position": "m", "inertia": "kg", "share": "1", "max_force": "N", "delay": "s",
                       "wrap_angle": "degree", "friction": "1"}
    position: Number(0, strict=False, optional=True) = None  # m, loop coordinate
    inertia: NonNegative = 0.0  # kg, the pulley and motor reduced to the belt
    share: PositiveOr = None  # of the controller's demand
    max_force: PositiveOr = None  # N
    delay: NonNegative = 0.0  # s
    holdback: checked(boolean, bool) = False
    wrap_angle: checked(number(0, hi=720.0001), float | None) = None  # degrees
    friction: PositiveOr = None  # pulley friction coefficient, for the slip check


class PlacedUnit(DriveUnit):
    """A drive unit on its node, with its share of the demand (equal shares when none given)."""

    node: int
    position: float
    share: float


class Drive(Section):
    """What every drive kind has: the design speed, and the defaults of what it gives the ring."""

    speed: checked(number(0), description="m/s, the design belt speed")
    units: ClassVar = {"speed": "m s-1", "start_time": "s", "stop_time": "s", "jerk": "m s-3",
                       "power_off": "s", "brake_force": "N", "brake_delay": "s", "gear_ratio": "1",
                       "pulley_radius": "m",
                       "efficiency": "1", "kp": "N s m-1", "ki": "N m-1", "nominal_force": "N", "slip": "1",
                       "start_factor": "1", "points": "[s, m s-1]", "force": "[s, N]",
                       "torque_curve": "[rpm, N m]", "synchronous_speed": "rpm",
                       "breakdown_torque": "N m", "rotor_steps": "[s, 1]", "motors": "1"}
    toml_table: ClassVar = "drive"
    prescribed: ClassVar[bool] = False  # the drive pulley follows the profile (a velocity drive)
    free_at_rest: ClassVar[bool] = False  # nothing but a brake holds the pulley at rest before a start

    @property
    def label(self) -> str:
        return f"mode = {self.mode!r}"

    @property
    def stopping(self) -> bool:
        return False

    def pulley_load(self):
        """(t, F) points of a force–time load on the free head pulley, or None."""
        return None

    def brakes(self) -> list[tuple[int, float, float]]:
        """(node, force N, from t s) of the brakes this kind applies at the head pulley."""
        return []

    def describe(self) -> str:
        """The kind in one line, for the run's summary."""
        return f"{self.mode} drive, {self.speed:g} m/s"

    def _ramp_text(self) -> str:
        key, t = self.ramp
        return f"{self.profile} profile to {self.speed:g} m/s in {t:g} s"

    @classmethod
    def misplaced(cls, key: str) -> str | None:
        owners = [c.model_construct().label for c in KINDS.values() if key in c.model_fields]
        if not owners:
            return suggest(key, [*cls.model_fields, *DriveUnit.model_fields])
        return f"not for {cls.model_construct().label}; only for {' or '.join(owners)}"


class _Shaped(Drive):
    """A drive (or its motor) that follows a speed profile to the design speed."""

    profile: checked(choice(*PROFILES), str) = "linear"
    points: checked(time_series("v", from_rest=True), Pairs | None) = None
    jerk: PositiveOr = None  # m/s3, for the s-curve

    @property
    def ramp(self) -> tuple[str, float]:
        return "start_time", self.start_time

    @model_validator(mode="after")
    def _shape(self):
        key, t_ramp = self.ramp
        if self.profile == "piecewise":
            if self.points is None:
                raise Problem("points", MISSING, "required for profile = 'piecewise'")
            if self.points[-1][0] > t_ramp or self.points[-1][1] != self.speed:
                raise Problem("points", list(self.points[-1]), f"the last point must be [t <= {key}, "
                              f"speed] = [<= {t_ramp:g}, {self.speed:g}]")
        elif self.points is not None:
            raise Problem("points", [list(p) for p in self.points], "only for profile = 'piecewise'")
        if self.profile == "s-curve":
            if self.jerk is None:
                raise Problem("jerk", MISSING, "required for profile = 's-curve' (m/s3)")
            least = 4 * self.speed / t_ramp**2
            if self.jerk < least:
                raise Problem("jerk", self.jerk, f"must be >= 4·speed/{key}² = {least:.4g} m/s3 to reach "
                              f"the speed within {key}")
        elif self.jerk is not None:
            raise Problem("jerk", self.jerk, "only for profile = 's-curve'")
        return self


class _Starts(_Shaped):
    start_time: checked(number(0),
                        description="s, the start profile's duration")


class FreePulley:
    """No profile: the pulley moves under its forces from rest."""

    start_time = 0.0
    free_at_rest: ClassVar[bool] = True

    @property
    def profile(self) -> str:
        return self.mode


class VelocityDrive(_Starts):
    """The drive pulley follows the start profile exactly (an ideal speed-controlled drive)."""

    mode: Literal["velocity"] = "velocity"
    prescribed: ClassVar[bool] = True
    action: ClassVar[str] = "start"
    power_off: ClassVar[None] = None

    def describe(self):
        return f"velocity drive: the head pulley follows the {self._ramp_text()}"


class CoastDrive(FreePulley, Drive):
    """Power off from steady running: the pulleys run free, braked by ``brake_force``."""

    mode: Literal["coast"] = "coast"
    brake_force: PositiveOr = None  # N at the belt
    brake_delay: NonNegative = 0.0  # s
    action: ClassVar[str] = "start"
    power_off: ClassVar[None] = None

    @property
    def stopping(self) -> bool:
        return True

    def brakes(self):
        return [(0, self.brake_force, self.brake_delay)] if self.brake_force else []

    def describe(self):
        brake = f", braked by {self.brake_force / 1e3:g} kN from {self.brake_delay:g} s" if self.brake_force \
            else ""
        return f"coast: power off from {self.speed:g} m/s{brake}"


class Powered(Drive):
    power_off: PositiveOr = None  # s: the drives lose power then

    def describe(self):
        text = self.powered()
        return text if self.power_off is None else f"{text}; power off at {self.power_off:g} s"

    def powered(self) -> str:
        return super().describe()


class TorqueDrive(FreePulley, Powered):
    """A force–time profile at the pulley, or a motor on its torque–speed curve through a gear."""

    mode: Literal["torque"] = "torque"
    force: checked(time_series("F", from_rest=False), Pairs | None) = None  # [[t, F], ...] s, N
    torque_curve: checked(motor_curve, Pairs | None) = None  # [[rpm, N m], ...] of the motor
    gear_ratio: PositiveOr = None
    pulley_radius: PositiveOr = None  # m
    efficiency: checked(fraction, float) = 1.0
    action: ClassVar[str] = "start"

    @model_validator(mode="after")
    def _source(self):
        if (self.force is None) == (self.torque_curve is None):
            raise Problem("force/torque_curve", MISSING if self.force is None else "both", "give exactly "
                          "one for mode = 'torque': force = [[t, F], ...] (s, N) or torque_curve = "
                          "[[rpm, T], ...] (motor speed, N m)")
        curve_keys = ("gear_ratio", "pulley_radius")
        if self.torque_curve is not None:
            for k in curve_keys:
                if getattr(self, k) is None:
                    raise Problem(k, MISSING, "required with torque_curve")
        else:
            for k in (*curve_keys, "efficiency"):
                if k in self.model_fields_set:
                    raise Problem(k, getattr(self, k), "only with torque_curve")
        return self

    def pulley_load(self):
        return None if self.force is None else np.array(self.force, dtype=float).T

    def powered(self):
        if self.force is not None:
            return f"torque drive: a force–time profile of {len(self.force)} points at the head pulley"
        return (f"torque drive: a motor on its torque–speed curve, gear {self.gear_ratio:g}, pulley radius "
                f"{self.pulley_radius:g} m, efficiency {self.efficiency:g}")


class WoundRotorDrive(FreePulley, Powered):
    """Slip-ring induction motors on the free head pulley, their rotor resistance switched out in
    steps: each step's torque–slip curve is Kloss's, T(s) = 2·T_b/(s/s_b + s_b/s), with the
    breakdown slip s_b of that step's rotor resistance (s_b grows in proportion to it)."""

    mode: Literal["wound_rotor"] = "wound_rotor"
    synchronous_speed: checked(number(0), float, description="rpm, the motors' synchronous speed")
    breakdown_torque: checked(number(0), float,
                              description="N m, each motor's breakdown (pull-out) torque")
    rotor_steps: checked(rotor_steps, Pairs,
                         description="[[t, s_b], ...]: the breakdown slip of each resistor step from "
                                     "its switching time (s), the last with the rotor short-circuited")
    motors: checked(number(0), float, description="motors on the pulley") = 1.0
    gear_ratio: checked(number(0), float, description="motor speed / pulley speed")
    pulley_radius: checked(number(0), float, description="m")
    efficiency: checked(fraction, float) = 1.0
    action: ClassVar[str] = "start"

    def powered(self):
        return (f"wound-rotor drive: {self.motors:g} motor(s) of breakdown torque {self.breakdown_torque:g} "
                f"N m at {self.synchronous_speed:g} rpm synchronous, {len(self.rotor_steps)} rotor step(s), "
                f"gear {self.gear_ratio:g}, pulley radius {self.pulley_radius:g} m")


class _PI(Drive):
    kp: checked(number(0), float,
                description="N s/m, the proportional gain")
    ki: checked(number(0), float,
                description="N/m, the integral gain")
    anti_windup: checked(boolean, bool) = False


class ControlledDrive(_Starts, _PI, Powered):
    """A VFD speed controller: one PI loop on the head pulley shares its demand over the drives."""

    mode: Literal["controlled"] = "controlled"
    action: Literal["start"] = "start"

    def powered(self):
        return (f"controlled drive: PI (kp {self.kp:g} N s/m, ki {self.ki:g} N/m"
                f"{', anti-windup' if self.anti_windup else ''}) on the {self._ramp_text()}")


class ControlledStop(_Shaped, _PI):
    """A controlled stop from steady running: the reference ramps from the speed to 0."""

    mode: Literal["controlled"] = "controlled"
    action: Literal["stop"]
    stop_time: checked(number(0),
                       description="s, speed to 0")
    power_off: ClassVar[None] = None

    @property
    def label(self) -> str:
        return "mode = 'controlled' with action = 'stop'"

    @property
    def ramp(self):
        return "stop_time", self.stop_time

    @property
    def stopping(self) -> bool:
        return True

    def describe(self):
        return (f"controlled stop: PI (kp {self.kp:g} N s/m, ki {self.ki:g} N/m) from {self.speed:g} m/s "
                f"to 0 by the {self.profile} profile in {self.stop_time:g} s")


class CouplingDrive(_Starts, Powered):
    """A fluid coupling between a motor that follows the start profile and the head pulley."""

    mode: Literal["coupling"] = "coupling"
    free_at_rest: ClassVar[bool] = True
    nominal_force: checked(number(0),
                           description="N, the belt force at nominal slip")
    slip: checked(number(0, hi=1),
                  description="the slip at the nominal force")
    start_factor: checked(number(1),
                          description="stall force / nominal force")
    action: ClassVar[str] = "start"

    def powered(self):
        return (f"fluid coupling: {self.nominal_force / 1e3:g} kN at slip {self.slip:g}, start factor "
                f"{self.start_factor:g}; the motor follows the {self._ramp_text()}")


KINDS: dict[str, type[Drive]] = {
    "velocity": VelocityDrive, "coast": CoastDrive, "torque": TorqueDrive,
    "controlled": ControlledDrive, "controlled-stop": ControlledStop, "coupling": CouplingDrive,
    "wound_rotor": WoundRotorDrive}


def _tag(data: Any) -> str:
    mode = data.get("mode", "velocity") if isinstance(data, dict) else data.mode
    return "controlled-stop" if mode == "controlled" and data.get("action") == "stop" else mode


def _check_tag(data: dict):
    mode, action = data.get("mode", "velocity"), data.get("action", "start")
    modes = dict.fromkeys(c.model_fields["mode"].default for c in KINDS.values())
    if (why := choice(*modes)(mode)) is not None:
        raise Problem("mode", mode, why)
    if (why := choice("start", "stop")(action)) is not None:
        raise Problem("action", action, why)
    if action == "stop" and mode != "controlled":
        raise Problem("action", action, "'stop' is for mode = 'controlled' (mode = 'coast' is the "
                      "uncontrolled stop)")


DRIVE = Kinds(KINDS, _tag, _check_tag)  # the discriminated union of the drive kinds
