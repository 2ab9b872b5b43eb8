"""The console service: the robot live in a browser, and the operator's tools."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable
from concurrent.futures import Future, ThreadPoolExecutor

import msgspec

from mecanav.config import MecanavConfig
from mecanav.runtime import Node, Sample, ServiceError, Tick, WallClock
from schemas import (
    CancelRequest,
    Message,
    OccupancyGrid,
    OccupancyGridUpdate,
    SaveMapRequest,
    Service,
    TwistStamped,
    frames,
)
from services.console.config import ConsoleConfig
from services.console.core import (
    BadCommand,
    Cancel,
    Deadman,
    Goal,
    GridChange,
    GridLayer,
    GridMismatch,
    PoseView,
    SaveMap,
    SetPose,
    Stop,
    Teleop,
    grid_frame,
    local_grid_frame,
    navigate_request,
    parse_command,
    pose_estimate,
    teleop_twist,
)
from services.console.scene import Scene
from services.console.web import Joined, Left, Said, WebServer

log = logging.getLogger(__name__)


def run(config: MecanavConfig, node: Node) -> None:
    """Serve the page; send it grids as they change and a live frame per tick;
    carry out what the pages ask as it arrives.

    Ticks run on the wall clock, so the page stays live (and the dead-man
    keeps time) while a simulator is paused or not yet started; everything
    sent to the robot is stamped with the node's clock (sim time under
    ``--sim-time``).
    """
    cfg, keys = config.console, node.keys
    scene = Scene(
        keys, cfg, config.robot, node.transforms(tolerance_s=cfg.tf_tolerance_s)
    )
    layers = {
        keys.map.expr: ("map", GridLayer(cfg.tile_cells)),
        keys.costmap.expr: ("costmap", GridLayer(cfg.tile_cells)),
    }
    local_costmap: OccupancyGrid | None = None
    deadman = Deadman(int(cfg.teleop.deadman_s * 1e9))
    next_alive_s = 0.0
    with (
        WebServer(
            cfg.host, cfg.port, on_event=node.post, allowed_hosts=cfg.allowed_hosts
        ) as web,
        ThreadPoolExecutor(max_workers=2, thread_name_prefix="call") as calls,
    ):
        operator = Operator(config, node, web, calls, scene, deadman)
        log.info("console at http://%s:%d/", cfg.host, web.port)
        inputs = node.inputs(
            keys.map,
            keys.map_updates,
            keys.costmap,
            keys.local_costmap,
            *scene.topics(),
            tick_s=1.0 / cfg.display_hz,
            tick_clock=WallClock(),
        )
        for event in inputs:
            match event:
                case Sample(key=key, message=OccupancyGrid() as grid) if key in layers:
                    name, layer = layers[key]
                    send_change(web, name, layer, layer.replace(grid), cfg)
                case Sample(message=OccupancyGridUpdate() as update):
                    name, layer = layers[keys.map.expr]
                    try:
                        send_change(web, name, layer, layer.patch(update), cfg)
                    except GridMismatch as err:
                        log.warning("map update dropped: %s", err)
                case Sample(message=OccupancyGrid() as grid):
                    local_costmap = grid
                    frame = local_grid_frame(
                        "local_costmap", grid, cfg.map_deflate_level
                    )
                    web.send(frame)
                case Sample(key=key, message=message):
                    scene.take(key, message)
                case Joined(client=client):
                    operator.welcome(client, layers.values(), local_costmap)
                case Left(client=client):
                    operator.release(client)
                case Said(client=client, text=text):
                    operator.handle(client, text)
                case Tick():
                    now_ns = node.clock.now_ns()
                    operator.drive(now_ns)
                    if time.monotonic() >= next_alive_s:
                        next_alive_s = time.monotonic() + cfg.alive_period_s
                        calls.submit(operator.poll_alive)
                    if web.clients:
                        web.send(scene.frame(now_ns))
        operator.release()


def send_change(
    web: WebServer,
    name: str,
    layer: GridLayer,
    change: GridChange,
    cfg: ConsoleConfig,
    client: int | None = None,
) -> None:
    """Send a grid layer's change to every page (or to ``client``)."""
    assert layer.geometry is not None
    frame = grid_frame(name, layer.geometry, change, cfg.map_deflate_level)
    if frame is not None:
        web.send(frame, client)


class Operator:
    """Carries out what the pages ask: pose estimates, goals, teleop, save map."""

    def __init__(
        self,
        config: MecanavConfig,
        node: Node,
        web: WebServer,
        calls: ThreadPoolExecutor,
        scene: Scene,
        deadman: Deadman,
    ) -> None:
        self._config = config
        self._cfg = config.console
        self._node = node
        self._web = web
        self._calls = calls
        self._scene = scene
        self._deadman = deadman

    def _say(self, client: int | None, **fields) -> None:
        self._web.send(
            msgspec.json.encode({"kind": "notice", **fields}).decode(), client
        )

    def welcome(
        self,
        client: int,
        layers: Iterable[tuple[str, GridLayer]],
        local_costmap: OccupancyGrid | None,
    ) -> None:
        """Everything a page needs to start drawing: robot, grids as held."""
        footprint = self._config.robot.footprint
        hello = {
            "kind": "hello",
            "robot": self._node.keys.robot,
            "footprint": {"length_m": footprint.length_m, "width_m": footprint.width_m},
            "display_hz": self._cfg.display_hz,
        }
        self._web.send(msgspec.json.encode(hello).decode(), client)
        for name, layer in layers:
            snapshot = layer.snapshot()
            if snapshot is not None:
                send_change(self._web, name, layer, snapshot, self._cfg, client)
        if local_costmap is not None:
            frame = local_grid_frame(
                "local_costmap", local_costmap, self._cfg.map_deflate_level
            )
            self._web.send(frame, client)

    def handle(self, client: int, text: str) -> None:
        """Carry out one command from page ``client``, stamped with the
        node's clock now."""
        keys, cfg = self._node.keys, self._cfg
        now_ns = self._node.clock.now_ns()
        try:
            command = parse_command(text)
        except BadCommand as err:
            log.warning("page %d: %s", client, err)
            self._say(client, level="error", text=str(err))
            return
        match command:
            case SetPose():
                estimate = pose_estimate(
                    command,
                    now_ns,
                    cfg.initial_pose_std_xy_m,
                    cfg.initial_pose_std_yaw_rad,
                )
                self._node.publish(keys.initialpose, estimate)
                self._say(client, level="info", text="pose estimate sent")
            case Goal(x=x, y=y, yaw=yaw):
                self._scene.goal = PoseView(x=x, y=y, yaw=yaw, source="console")
                request = navigate_request(command, now_ns)
                self._call(client, "goal", keys.navigate, request)
            case Cancel(goal_id=goal_id):
                self._call(
                    client, "cancel", keys.cancel, CancelRequest(goal_id=goal_id)
                )
            case Teleop():
                t = cfg.teleop
                twist = teleop_twist(
                    command, t.linear_mps, t.angular_radps, self._config.robot.limits
                )
                # The dead-man runs on wall time: the operator's hand is not
                # simulated, whatever the simulator's clock does.
                self._deadman.hold(twist, time.monotonic_ns(), owner=client)
            case Stop():
                self.release(client)
            case SaveMap(path=path):
                save = SaveMapRequest(path=path or cfg.save_map_path)
                self._call(client, "save_map", keys.save_map, save)

    def _call(self, client: int, op: str, service: Service, request: Message) -> None:
        future = self._calls.submit(
            self._node.call, service, request, self._cfg.call_timeout_s
        )

        def done(result: Future) -> None:
            try:
                response = result.result()
            except ServiceError as err:
                log.warning("%s failed: %s", service.expr, err)
                self._say(client, level="error", op=op, text=str(err))
                return
            self._say(
                client,
                level="info",
                op=op,
                text=f"{op}: ok",
                response=msgspec.to_builtins(response),
            )

        future.add_done_callback(done)

    def release(self, client: int | None = None) -> None:
        """End ``client``'s teleop (None: anyone's) and send the stop now,
        not at the next tick."""
        self._deadman.release(client)
        if not self._deadman.active:
            self.drive(self._node.clock.now_ns())

    def drive(self, now_ns: int) -> None:
        """Publish the teleop command due now (nothing when nobody drives),
        stamped ``now_ns`` of the node's clock.
        """
        twist = self._deadman.step(time.monotonic_ns())
        self._scene.teleop = self._deadman.active
        if twist is not None:
            command = TwistStamped(
                stamp_ns=now_ns, frame_id=frames.BASE_LINK, twist=twist
            )
            self._node.publish(self._node.keys.cmd_vel, command)

    def poll_alive(self) -> None:
        self._scene.alive = [
            key.rsplit("/", 1)[1]
            for key in self._node.alive()
            if not key.endswith("/console")
        ]
