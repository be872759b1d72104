"""The package's import arrows: run files and error metrics are a numpy-only leaf."""

from __future__ import annotations

import json
import subprocess
import sys


def _modules_after(statement: str) -> list[str]:
    code = (f"import sys, json\n{statement}\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('gpdmgraph', "
            "'scipy', 'cv2', 'matplotlib', 'app')))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_run_files_and_metrics_import_nothing_heavy():
    loaded = _modules_after("import gpdmgraph.track.run, gpdmgraph.track.evaluate")
    assert "gpdmgraph.track.run" in loaded and "gpdmgraph.track.evaluate" in loaded
    heavy = [m for m in loaded if m.startswith(("gpdmgraph.track.filter", "gpdmgraph.vision",
                                                "gpdmgraph.graph", "gpdmgraph.gp", "scipy",
                                                "cv2", "matplotlib", "app"))]
    assert heavy == []


def test_the_filter_imports_run_files_without_a_cycle():
    # Importing the leaf first, then the filter, then the leaf again works in either order.
    for first in ("gpdmgraph.track.run", "gpdmgraph.track.filter", "gpdmgraph.track.evaluate"):
        loaded = _modules_after(f"import {first}\nimport gpdmgraph.track.filter")
        assert "gpdmgraph.track.stages" in loaded


def test_gpdmgraph_never_imports_app():
    loaded = _modules_after("import gpdmgraph.cli, gpdmgraph.experiments.tracking, "
                            "gpdmgraph.graph, gpdmgraph.track.session")
    assert not [m for m in loaded if m == "app" or m.startswith("app.")]
