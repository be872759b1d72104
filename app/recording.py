"""Take it away: a run's 3D scene over time as one HTML file that opens without the server.

The scene of every frame (bodies, video frustum, particles, lit links, trail) is drawn by the
app's own :class:`~app.scene.SceneView` into a private viser server on a free local port, and
viser's scene serializer records each frame's updates with the time between frames. Its
``as_html()`` is one self-contained page (viser's client, built into the package, with the
recording inlined) with its own play / pause / scrub bar; it needs no network and no server.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import viser

from app.runs import Registry, RunData
from app.scene import SceneView
from gpdmgraph.atomic import atomic_path


def recording_path(data_dir: Path, run_id: str) -> Path:
    """Where a run's recording is written (the Coach tab) and served from (the API)."""
    return Path(data_dir) / "exports" / f"{run_id}.recording.html"


def record_run(registry: Registry, run: RunData, out: Path, every: int = 1,
               compare: list[str] | None = None,
               progress: Callable[[int, int], None] | None = None) -> Path:
    """Write the recording of ``run`` (every ``every``-th frame, played at the run's frame
    rate, with the ``compare`` runs beside it) to ``out`` (atomically); returns ``out``."""
    fps = float((run.header.get("settings") or {}).get("fps", 60.0) or 60.0)
    frames = list(range(0, run.n_frames, max(int(every), 1)))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = SceneView(server, registry)
        view.set_run(run.id)
        if compare:
            view.set_compared(compare)
        view.set_view("body")
        serializer = server.get_scene_serializer()
        for i, t in enumerate(frames):
            view.show_frame(t)
            serializer.insert_sleep(max(int(every), 1) / fps)
            if progress is not None:
                progress(i + 1, len(frames))
        page = serializer.as_html()
    finally:
        server.stop()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(page, encoding="utf-8")
    return out
