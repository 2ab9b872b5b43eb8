"""base_driver's loop: cmd_vel and ticks in, wheel targets out; telemetry → odometry."""

from __future__ import annotations

from mecanav.config import MecanavConfig
from mecanav.runtime import Call, Node, Refused, Sample, Tick
from schemas import (
    Diagnostics,
    ResetOdometryRequest,
    ResetOdometryResponse,
    TwistStamped,
)
from schemas.status import Level
from services.base_driver.driver import BaseDriver, Outputs
from services.base_driver.link import SerialLink

LEVELS: dict[str, Level] = {"connected": "ok", "handshaking": "warn", "silent": "error"}


def publish_status(node: Node, link: str, problem: str = "") -> None:
    """status/base_driver: the link's level (base/state has the details) and,
    like every service's status, the runtime's drop counters. A known problem
    (a firmware of another protocol version) is an error whatever the link."""
    node.publish(
        node.keys.status("base_driver"),
        Diagnostics(
            stamp_ns=node.clock.now_ns(),
            service="base_driver",
            level="error" if problem else LEVELS.get(link, "error"),
            message=f"link {link}: {problem}" if problem else f"link {link}",
        ),
    )


def run(config: MecanavConfig, node: Node) -> None:
    cfg = config.base_driver
    keys = node.keys
    outputs = Outputs(
        odom=node.publisher(keys.odom_wheel).put,
        imu=node.publisher(keys.imu_mpu).put,
        state=node.publisher(keys.base_state).put,
    )
    driver = BaseDriver(cfg, config.robot, outputs, node.clock.now_ns)
    with SerialLink(cfg.serial, driver.on_bytes) as link:
        driver.attach(link)
        next_status_ns = 0
        events = node.inputs(
            keys.cmd_vel, keys.reset_odometry, tick_s=1.0 / cfg.link.command_rate_hz
        )
        for event in events:
            match event:
                case Sample(message=TwistStamped() as cmd):
                    driver.on_cmd_vel(cmd, node.clock.now_ns())
                case Refused(key=key) if key == keys.cmd_vel.expr:
                    driver.stop()
                case Call(request=ResetOdometryRequest() as request):
                    pose = request.pose.pose.pose.to_2d()
                    driver.reset_odometry(pose.x, pose.y, pose.yaw)
                    event.reply(ResetOdometryResponse())
                case Tick(now_ns=now_ns):
                    driver.tick(now_ns)
                    if now_ns >= next_status_ns:
                        next_status_ns = now_ns + int(cfg.status_period_s * 1e9)
                        publish_status(node, driver.state, driver.problem)
