"""Message and interface types of the thesis system: what its components say to each other."""

from __future__ import annotations

from typing import Any

from pydantic import ConfigDict

from zccm import Interface, Message
from zccm.model import foxglove, ros2


class Pose2D(Message):
    """The simulator's true pose: for the sensor model, the camera and the report only."""

    __type_name__ = "thesis.Pose2D"
    __foxglove_schemas__ = ("foxglove.PoseInFrame",)
    __wire_aliases__ = ("zccm.interfaces.thesis.Pose2D",)  # release 0.1

    stamp: float
    x: float
    y: float
    theta: float
    robot: str = ""  # the simulator instance it is the pose of: a fleet's world tells them apart

    def to_foxglove(self) -> tuple[str, dict[str, Any]]:
        return "foxglove.PoseInFrame", {"timestamp": foxglove.timestamp(self.stamp),
                                        "frame_id": "world",
                                        "pose": foxglove.planar_pose(self.x, self.y, self.theta),
                                        **foxglove.exact_stamp(self.stamp),
                                        **({"zccm_robot": self.robot} if self.robot else {})}

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        """The true pose, in the world frame."""
        return "geometry_msgs/msg/PoseStamped", {"header": ros2.header(self.stamp, "world"),
                                                 "pose": ros2.planar_pose(self.x, self.y,
                                                                          self.theta)}

    @classmethod
    def from_foxglove(cls, shape: dict[str, Any]) -> Pose2D:
        pose = shape["pose"]
        return cls(stamp=foxglove.stamp_of(shape), x=pose["position"]["x"],
                   y=pose["position"]["y"], theta=foxglove.heading(pose["orientation"]),
                   robot=shape.get("zccm_robot", ""))

    def foxglove_extras(self) -> list[tuple[str, str, dict[str, Any]]]:
        """The robot's frame for Foxglove's 3D panel: world -> ROBOT/base_link, named by the
        simulator instance as a ROS namespace would, so a fleet's frames stay apart."""
        child = f"{self.robot}/base_link" if self.robot else "base_link"
        return [("tf", "foxglove.FrameTransform", foxglove.frame_transform(
            self.stamp, "world", child, self.x, self.y, self.theta))]


class VelocityCommand(Message):
    """Nominal inputs: u1 forward (m/s), u2 rotation (rad/s).

    duration 0: hold until the next command. duration > 0: a timed move, executed exactly
    in simulated time and then stopped; the robot answers with MotionDone(seq). ``until``:
    like a timed move, but ending at that simulated instant, however late the command came;
    it replaces whatever move is pending, so a sender can keep correcting a scheduled stop,
    and one for a seq that has already ended is ignored. ``sender``: the instance that
    sent it, echoed in its MotionDone, so that only that instance acts on the answer.
    """

    __type_name__ = "thesis.VelocityCommand"
    __wire_aliases__ = ("zccm.interfaces.thesis.VelocityCommand",)  # release 0.1
    # a robot is never sent nan or infinity: such a command is dropped at the sink, counted
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    stamp: float
    u1: float
    u2: float
    duration: float = 0.0
    seq: int = 0
    until: float | None = None
    sender: str = ""


class TorqueCommand(Message):
    """The wheels' torques over their radius, as forces at the rims (N): ``right`` and
    ``left`` (seed 003's T1 and T2), for a robot simulated with its dynamics
    (``PioneerSim`` with ``dynamics: torque``). Held until the next command, or a velocity
    command, for at most the robot's watchdog."""

    __type_name__ = "thesis.TorqueCommand"
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    stamp: float
    right: float
    left: float


class MotionDone(Message):
    """A timed move ended: its command's seq and sender, at the simulated instant it ended."""

    __type_name__ = "thesis.MotionDone"
    __wire_aliases__ = ("zccm.interfaces.thesis.MotionDone",)  # release 0.1

    seq: int
    stamp: float
    sender: str = ""


class WheelTicks(Message):
    """Cumulative encoder counts of the two wheels (ARIA's convention: ticks per mm)."""

    __type_name__ = "thesis.WheelTicks"
    __wire_aliases__ = ("zccm.interfaces.thesis.WheelTicks",)  # release 0.1

    stamp: float
    left: int
    right: int


class OdometryEstimate(Message):
    __type_name__ = "thesis.OdometryEstimate"
    __foxglove_schemas__ = ("foxglove.PoseInFrame",)
    __wire_aliases__ = ("zccm.interfaces.thesis.OdometryEstimate",)  # release 0.1

    stamp: float
    x: float
    y: float
    theta: float
    covariance: list[float]  # 3x3, row major, over (x, y, theta)

    def to_foxglove(self) -> tuple[str, dict[str, Any]]:
        """As Foxglove's PoseInFrame in the world (odometry starts where the exploration
        does); its covariance rides along for replay, which Foxglove ignores."""
        return "foxglove.PoseInFrame", {"timestamp": foxglove.timestamp(self.stamp),
                                        "frame_id": "world",
                                        "pose": foxglove.planar_pose(self.x, self.y, self.theta),
                                        **foxglove.exact_stamp(self.stamp),
                                        "zccm_pose": [self.x, self.y, self.theta],
                                        "zccm_covariance": self.covariance}

    def to_ros2(self) -> tuple[str, dict[str, Any]]:
        """nav_msgs/Odometry from ``odom`` to ``base_link``; the export fills its twist from
        the step before (zccm/data/ros2export.py)."""
        zero = {"x": 0.0, "y": 0.0, "z": 0.0}
        return "nav_msgs/msg/Odometry", {
            "header": ros2.header(self.stamp, "odom"), "child_frame_id": "base_link",
            "pose": {"pose": ros2.planar_pose(self.x, self.y, self.theta),
                     "covariance": ros2.planar_covariance(self.covariance)},
            "twist": {"twist": {"linear": zero, "angular": zero}, "covariance": [0.0] * 36}}

    def ros2_extras(self) -> list[tuple[str, str, dict[str, Any]]]:
        """The robot's frame on /tf, as ROS 2 odometry publishes it: odom -> base_link."""
        return [("/tf", "tf2_msgs/msg/TFMessage", {"transforms": [ros2.planar_transform(
            self.stamp, "odom", "base_link", self.x, self.y, self.theta)]})]

    @classmethod
    def from_foxglove(cls, shape: dict[str, Any]) -> OdometryEstimate:
        x, y, theta = shape["zccm_pose"]
        return cls(stamp=foxglove.stamp_of(shape), x=x, y=y, theta=theta,
                   covariance=shape["zccm_covariance"])


class RobotStatus(Message):
    """What a real robot says of itself besides its pose: battery, stalls, motors."""

    __type_name__ = "thesis.RobotStatus"

    stamp: float
    battery: float  # V
    left_stalled: bool
    right_stalled: bool
    motors_enabled: bool


class SensorObservation(Message):
    """What the method sees: s, stamped with the instant it was sensed."""

    __type_name__ = "thesis.SensorObservation"
    __wire_aliases__ = ("zccm.interfaces.thesis.SensorObservation",)  # release 0.1

    stamp: float
    s: list[float]
    confidence: float = 1.0
    source: str = ""


class ExplorationDataset(Message):
    __type_name__ = "thesis.ExplorationDataset"
    __wire_aliases__ = ("zccm.interfaces.thesis.ExplorationDataset",)  # release 0.1

    observations: list[list[float]]
    chained: list[list[float]]
    stages: list[int]
    for_fit: list[bool] = []  # which observations phi is fitted to; empty: all
    virtual_rotation: float
    drive_per_unit: float
    jacobians: list[list[float]]
    mixing: list[list[float]] = [[1.0, 0.0], [0.0, 1.0]]  # physical = mixing @ (drive, turn)


class FitReport(Message):
    __type_name__ = "thesis.FitReport"
    __wire_aliases__ = ("zccm.interfaces.thesis.FitReport",)  # release 0.1

    max_error: float  # max |phi(s_i) - z_i| over the fitted observations
    rms_error: float
    max_error_axes: list[float] = []  # the same per axis of z; the third is the thesis's E_phi3
    kernels: int
    sigma: float
    observations: int
    kernel_centres: list[list[float]]
    time_axis: list[list[float]]


class ChainedState(Message):
    """What the controller acts on: the chained coordinates phi gave (brought to now) and the
    phase of the run; for plots (Foxglove's), not for control."""

    __type_name__ = "thesis.ChainedState"

    stamp: float  # the instant z stands for
    run: int
    z: list[float]  # (tau, zeta2, zeta3)
    phase: str  # align, settle or converge


class RunResult(Message):
    __type_name__ = "thesis.RunResult"
    __wire_aliases__ = ("zccm.interfaces.thesis.RunResult",)  # release 0.1

    run: int
    converged: bool
    reason: str
    sim_time_s: float
    final_chained: list[float]
    observation_age_s: float = 0.0  # mean sim time from an observation's stamp to its command


class GoalDistance(Message):
    """How far the true pose is from the goal during a control run: the experiment's measure,
    published as it goes so a live view can plot it."""

    __type_name__ = "thesis.GoalDistance"

    stamp: float
    run: int
    distance: float  # m, from (x, y) to the exploration origin


class Simulator(Interface):
    __type_name__ = "thesis.Simulator"

    def teleport(self, x: float, y: float, theta: float) -> Pose2D: ...

    def reset(self) -> Pose2D: ...

    def truth(self) -> Pose2D: ...


class MoveResolution(Message):
    """The smallest moves a robot makes exactly, in the inputs' own terms: ``drive`` m of
    u1 times s and ``turn`` rad of u2 times s; any move is a whole number of them (0: any
    size). A firmware that holds speeds in whole units for whole cycles of ``cycle`` s moves
    in steps of one unit for one cycle."""

    __type_name__ = "thesis.MoveResolution"

    drive: float
    turn: float
    cycle: float


class Motion(Interface):
    """What a robot's driver says of the moves it can make."""

    __type_name__ = "thesis.Motion"

    def resolution(self) -> MoveResolution: ...


class Mapping(Interface):
    __type_name__ = "thesis.Mapping"

    def to_chained(self, s: list[float]) -> list[float]: ...

    def inputs(self) -> list[list[float]]:
        """The input mix the map was learned with: physical (u1, u2) = mix @ (drive, turn)."""
        ...


class Exploration(Interface):
    __type_name__ = "thesis.Exploration"

    def start(self) -> bool: ...


class Control(Interface):
    __type_name__ = "thesis.Control"

    def start(self, run: int, timeout: float) -> bool: ...

    def end(self, run: int) -> bool:
        """End the run now (the experiment saw it reach its end): stop and report it."""
        ...
