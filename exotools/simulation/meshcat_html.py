"""Self-contained Meshcat HTML pages of the model, from Drake's `Meshcat.StaticHtml()`."""

from __future__ import annotations

import logging

import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatParams, MeshcatVisualizer, Rgba
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from exotools.conventions import StateConverter
from exotools.drake_logging import quiet_drake
from exotools.model.loaders import add_to_plant, load_pinocchio


def local_meshcat() -> Meshcat:
    """A Meshcat server bound to localhost only (its "listening at" line muted: the toolbox
    exports recordings, nobody connects)."""
    with quiet_drake(logging.WARNING):
        return Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))


def add_ground(meshcat: Meshcat, size: float = 4.0) -> None:
    """A thin grey slab whose top face is the plane z = 0."""
    meshcat.SetObject("/ground", Box(size, size, 0.01), Rgba(0.75, 0.75, 0.72, 1.0))
    meshcat.SetTransform("/ground", RigidTransform([0.0, 0.0, -0.005]))


def standing_html(urdf: str, q: np.ndarray) -> str:
    """The model at Pinocchio configuration q, as one HTML file that works offline."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    add_to_plant(plant, urdf)
    plant.Finalize()
    meshcat = local_meshcat()
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    converter = StateConverter(plant, load_pinocchio(urdf))
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), converter.q_to_drake(q))
    add_ground(meshcat)
    meshcat.SetCameraPose([1.3, -1.5, 1.1], [0.0, 0.0, 0.7])
    diagram.ForcedPublish(context)
    return meshcat.StaticHtml()


def animation_html(urdf: str, times: np.ndarray, configurations: np.ndarray) -> str:
    """An animation of Pinocchio configurations at the given times, as one offline HTML file."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    add_to_plant(plant, urdf)
    plant.Finalize()
    meshcat = local_meshcat()
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    converter = StateConverter(plant, load_pinocchio(urdf))
    add_ground(meshcat, size=max(4.0, 2.0 * float(np.ptp(configurations[:, 0])) + 2.0))
    meshcat.SetCameraPose([1.6, -2.4, 1.3], [float(configurations[0, 0]), 0.0, 0.6])
    visualizer.StartRecording(set_transforms_while_recording=False)
    for t, q in zip(times, configurations, strict=True):
        context.SetTime(float(t))
        plant.SetPositions(plant_context, converter.q_to_drake(q))
        diagram.ForcedPublish(context)
    visualizer.StopRecording()
    visualizer.PublishRecording()
    return meshcat.StaticHtml()
