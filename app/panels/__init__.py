"""The GUI panels beside the 3D scene: the playback bar on top and one panel per tab.

Each panel builds its controls on one tab's ``client.gui``, and has its own ``set_run(run)``
(the selected run changed) and ``on_frame(t)`` (the time cursor moved) handlers, called by
:class:`app.gui.Gui`, which owns the run selector and the tabs. What the panels share (the
scene, the registry, the annotation store, the jobs) comes in one :class:`Context`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import viser
from viser import _messages as viser_messages

from app.runs import Registry
from app.scene import SceneView
from app.store import AnnotationStore

ExportStarter = Callable[[str], str]
"""Starts the overlay export of a run id in the background, returns the job id."""


@dataclass
class Context:
    """What every panel of one tab works with."""

    target: viser.ViserServer | viser.ClientHandle
    scene: SceneView
    registry: Registry
    store: AnnotationStore
    jobs: object | None = None
    start_export: ExportStarter | None = None
    api_url: str = ""
    """The REST server's address (download links point there, not at viser's port)."""
    stop: threading.Event = field(default_factory=threading.Event)
    """Set when the tab closes: background loops of its panels end."""

    @property
    def gui(self):
        return self.target.gui


def run_javascript(client: viser.ClientHandle, source: str) -> None:
    """Run a script in one tab's page (viser's own message for it, which viser uses to load
    plotly; ``ClientHandle`` has no public method for it in the pinned viser version)."""
    client._websock_connection.queue_message(viser_messages.RunJavascriptMessage(source=source))
