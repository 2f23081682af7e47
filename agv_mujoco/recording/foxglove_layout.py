"""The Foxglove layout that opens a run log ready to read: a 3D scene (map, shelves, AGV, rays, LiDAR, shortest and
driven paths, camera frustum) beside the camera image and plots of reward, return, epsilon and tau.

Built with foxglove-sdk's `foxglove.layouts`, the official types of Foxglove's layout JSON, so the format is
Foxglove's own rather than a guess.  `layout_for(namespaces, ...)` fits the topics of one log (a transfer log has
two AGV namespaces); `SHIPPED` is the layout for a single-world log, shipped as `foxglove-layout.json` beside this
module (`agv inspect FILE --layout OUT.json` writes the one that fits FILE).  `ros2_layout_for` is the same view of
a ROS 2 profile log: Foxglove reads ROS 2 messages natively, so the 3D panel shows the OccupancyGrid, the markers, scans
and plans in the ``map`` frame; the plots follow the commanded and measured speed, and a raw-messages panel the
JSON step records (a plot cannot look inside a std_msgs/String).
"""

from __future__ import annotations

import json
from collections.abc import Collection, Sequence
from pathlib import Path

import foxglove.layouts as fl

from agv_mujoco.recording import topics
from agv_mujoco.recording.ros2_messages import CAMERA_IMAGE, CAMERA_INFO, MAP, MAP_FRAME, MARKERS, Ros2Names
from agv_mujoco.recording.topics import OBSTACLES

SHIPPED = Path(__file__).with_name("foxglove-layout.json")

MAP_SETTINGS = fl.BaseRendererGridTopicSettings(visible=True, color_mode="rgba-fields", frame_locked=False)
"""The map's cells carry their own colour (`scene.MAP_RGBA`); "rgba-fields" shows it exactly."""


def _three_d(namespaces: Sequence[topics.AgvNamespace], camera: bool,
             present: Collection[str] | None) -> fl.ThreeDeePanel:
    settings: dict[str, fl.BaseRendererTopicSettings] = {
        topics.MAP: MAP_SETTINGS,
        topics.SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        topics.OBSTACLES: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
    }
    for agv in namespaces:
        settings[agv.path] = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
        settings[agv.rays] = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
        settings[agv.lidar] = fl.BaseRendererLaserScanTopicSettings(visible=True, point_size=4, color_mode="flat",
                                                                    flat_color="#ff3030")
    if camera:
        settings[topics.CAMERA] = fl.BaseRendererImageTopicSettings(visible=True,
                                                                    camera_info_topic=topics.CAMERA_CALIBRATION)
    if present is not None:
        settings = {topic: value for topic, value in settings.items() if topic in present}
    return fl.ThreeDeePanel(title="warehouse", config=fl.ThreeDeeConfig(
        fixed_frame=topics.WORLD_FRAME, follow_tf=topics.WORLD_FRAME, follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=True, distance=18.0, phi=50.0, theta_offset=-90.0,
                                            target_offset=(5.0, 5.0, 0.0)),
        topics=settings,
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.25)),
    ))


def _plot(title: str, *series: tuple[str, str]) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=value, label=label, enabled=True) for value, label in series], show_legend=True))


def layout_for(namespaces: Sequence[topics.AgvNamespace] = (topics.ROOT,), camera: bool = True,
               present: Collection[str] | None = None) -> fl.Layout:
    """The layout for a log whose AGVs live under `namespaces`, with the camera panel when it has `/camera`;
    given the topics `present` in the log, it names no other (a policy without LiDAR has no `/agv/lidar`, a fleet
    log no `/rl/...` records to plot)."""
    side: list[fl.SplitItem] = []
    if camera:
        side.append(fl.SplitItem(proportion=1.2, content=fl.ImagePanel(title="camera", config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=topics.CAMERA, calibration_topic=topics.CAMERA_CALIBRATION)))))
    plots = [(topics.STEP, _plot("reward", (f"{topics.STEP}.reward", "reward per step"))),
             (topics.EPISODE, _plot("return", (f"{topics.EPISODE}.return", "episode return"))),
             (topics.STEP, _plot("exploration", (f"{topics.STEP}.epsilon", "epsilon"), (f"{topics.STEP}.tau", "tau")))]
    side += [fl.SplitItem(content=plot) for topic, plot in plots if present is None or topic in present]
    return _beside(_three_d(namespaces, camera, present), side)


def _ros2_three_d(namespaces: Sequence[str], camera: bool, present: Collection[str] | None) -> fl.ThreeDeePanel:
    settings: dict[str, fl.BaseRendererTopicSettings] = {
        MAP: fl.BaseRendererRosOccupancyGridTopicSettings(visible=True, color_mode="map", frame_locked=False),
        MARKERS: fl.BaseRendererRosMarkerTopicSettings(visible=True),
        OBSTACLES: fl.BaseRendererRosMarkerTopicSettings(visible=True),
    }
    for namespace in namespaces:
        names = Ros2Names(namespace)
        settings[names.scan] = fl.BaseRendererLaserScanTopicSettings(visible=True, point_size=4, color_mode="flat",
                                                                     flat_color="#ff3030")
        settings[names.plan] = fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.06)
        for side in ("front", "left", "back", "right"):
            settings[names.range(side)] = fl.BaseRendererLaserScanTopicSettings(
                visible=True, point_size=6, color_mode="flat", flat_color="#ff3030")
    if camera:
        settings[CAMERA_IMAGE] = fl.BaseRendererImageTopicSettings(visible=True, camera_info_topic=CAMERA_INFO)
    if present is not None:
        settings = {topic: value for topic, value in settings.items() if topic in present}
    return fl.ThreeDeePanel(title="warehouse", config=fl.ThreeDeeConfig(
        fixed_frame=MAP_FRAME, follow_tf=MAP_FRAME, follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=True, distance=18.0, phi=50.0, theta_offset=-90.0,
                                            target_offset=(5.0, 5.0, 0.0)),
        topics=settings,
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.25)),
    ))


def ros2_layout_for(namespaces: Sequence[str] = ("",), camera: bool = True,
                    present: Collection[str] | None = None) -> fl.Layout:
    """The layout for a ROS 2 profile log whose AGVs use `namespaces` ("" for a single AGV); given the topics
    `present` in the log, it names no other."""
    first = Ros2Names(namespaces[0])
    side: list[fl.SplitItem] = []
    if camera:
        side.append(fl.SplitItem(proportion=1.2, content=fl.ImagePanel(title="camera", config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=CAMERA_IMAGE, calibration_topic=CAMERA_INFO)))))
    panels = [(first.cmd_vel, _plot("speed", (f"{first.cmd_vel}.linear.x", "commanded (m/s)"),
                                     (f"{first.odom}.twist.twist.linear.x", "measured (m/s)"))),
              (topics.STEP, fl.RawMessagesPanel(title="RL step", config=fl.RawMessagesConfig(
                  topic_path=f"{topics.STEP}.data")))]
    side += [fl.SplitItem(content=panel) for topic, panel in panels if present is None or topic in present]
    return _beside(_ros2_three_d(namespaces, camera, present), side)


def layout_json(layout: fl.Layout) -> str:
    """The layout as Foxglove imports it (Layouts -> Import from file), indented for people to read."""
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"


def _beside(scene: fl.ThreeDeePanel, side: list[fl.SplitItem]) -> fl.Layout:
    """The 3D scene on two thirds of the window and the side panels stacked on the last third (the scene alone
    when the log has none of their topics)."""
    if not side:
        return fl.Layout(content=scene)
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=scene),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=side))]))
