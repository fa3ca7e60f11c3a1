"""Standalone HTML replay: meshcat's static export, built with no server process.

:class:`OfflineWindow` stands in for meshcat's ``ViewerWindow``: it keeps the
scene tree exactly as meshcat 0.3.2's server does (``set_object``,
``set_transform``, ``set_property``, ``set_animation``, ``delete``) and writes
the same kind of page as the server's ``get_scene`` (viewer JavaScript inlined),
with two differences that make it play reliably:

* the commands are decoded synchronously (meshcat's page ``fetch``-es each
  command from a data URL, so the order of completion is not guaranteed) and the
  animation is applied last, after every object it animates exists;
* the animation is loaded paused and started once the page has loaded and the scene
  is built, so a mesh-heavy robot does not finish its clip before the page is shown;
* the commands travel as one gzip stream (base64), which the page inflates with the
  browser's ``DecompressionStream`` (Chrome 80+, Firefox 113+, Safari 16.4+): robot
  meshes are XML text, and the UR5 replay shrinks from about 11 MB to about 4 MB.
"""

from __future__ import annotations

import base64
import gzip
import html as _html
import os
import struct
from pathlib import Path
from typing import Any

from ..exceptions import ConfigError, VisualizationError
from .server import _import_meshcat

__all__ = ["OfflineWindow", "pack_commands", "unpack_commands"]


def pack_commands(commands: list[bytes]) -> str:
    """The commands as the page carries them, gzip-compressed and base64-encoded.

    Each command is prefixed by its length (4 bytes, big-endian).
    """
    raw = b"".join(struct.pack(">I", len(c)) + c for c in commands)
    return base64.b64encode(gzip.compress(raw, compresslevel=6, mtime=0)).decode("ascii")


def unpack_commands(text: str) -> list[bytes]:
    """The commands of :func:`pack_commands` (what the page's script decodes)."""
    raw = gzip.decompress(base64.b64decode(text))
    out, i = [], 0
    while i < len(raw):
        (n,) = struct.unpack_from(">I", raw, i)
        out.append(raw[i + 4 : i + 4 + n])
        i += 4 + n
    return out


class OfflineWindow:
    """A meshcat window with no server: records the scene, renders it as one HTML page."""

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        _import_meshcat()
        self.tree = SceneTree()
        self.zmq_url = None
        self.web_url = None
        self._animation: bytes | None = None

    def send(self, command: Any) -> None:
        """Apply one meshcat command to the scene tree (as meshcat's server does)."""
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in str(data.get("path", "")).split("/") if p]
        if kind == "set_animation":
            self._animation = packed
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise VisualizationError(f"the offline meshcat window cannot handle {kind!r}")

    def commands(self) -> list[bytes]:
        """The packed commands that rebuild the scene, animation last."""
        from meshcat.servers.tree import walk

        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self._animation is not None:
            out.append(self._animation)
        return out

    def get_scene(
        self, *, autoplay: bool = True, title: str = "manipquat", legend: str = ""
    ) -> str:
        """The standalone page (what ``Visualizer.static_html()`` returns)."""
        meshcat = _import_meshcat()
        # meshcat.servers.zmqserver.VIEWER_ROOT, without importing the server module
        js_path = os.path.join(os.path.dirname(meshcat.__file__), "viewer", "dist", "main.min.js")
        with open(js_path, encoding="utf-8") as fh:
            main_js = fh.read()
        blob = pack_commands(self.commands())
        play = "true" if autoplay else "false"
        legend_html = f'<div id="manipquat-legend">{_html.escape(legend)}</div>' if legend else ""
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{_html.escape(title)}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #manipquat-legend {{ position: absolute; left: 8px; bottom: 8px; padding: 4px 8px;
    font: 13px sans-serif; color: #222; background: rgba(255,255,255,0.75);
    border-radius: 4px; white-space: pre-line; pointer-events: none; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
{legend_html}
<script>
{main_js}
</script>
<script id="manipquat-scene" type="application/octet-stream">
{blob}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var loaded = new Promise(function (resolve) {{
    if (document.readyState === "complete") resolve();
    else window.addEventListener("load", resolve);
  }});
  if (typeof DecompressionStream === "undefined") {{
    document.body.insertAdjacentText("afterbegin",
      "This browser cannot open the replay (it needs DecompressionStream: " +
      "Chrome 80+, Firefox 113+, Safari 16.4+).");
    return;
  }}
  var b = atob(document.getElementById("manipquat-scene").textContent.trim());
  var packed = new Uint8Array(b.length);
  for (var i = 0; i < b.length; i++) packed[i] = b.charCodeAt(i);
  var stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("gzip"));
  new Response(stream).arrayBuffer().then(function (buf) {{
    var raw = new Uint8Array(buf), view = new DataView(buf), at = 0;
    while (at < raw.length) {{
      var n = view.getUint32(at);
      viewer.handle_command_bytearray(raw.subarray(at + 4, at + 4 + n));
      at += 4 + n;
    }}
    window.manipquatLoaded = true;
    return loaded;
  }}).then(function () {{
    if ({play}) {{
      viewer.animator.reset();
      viewer.animator.play();
    }}
  }});
}})();
</script>
</body>
</html>
"""

    def get_image(self) -> Any:
        """Not available offline (needs a browser)."""
        raise VisualizationError("an offline meshcat window cannot capture images")


def write_html(window: OfflineWindow, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """Write the page of ``window`` to ``path`` (UTF-8); returns the path."""
    p = Path(path)
    try:
        p.write_text(window.get_scene(**kwargs), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot write {str(p)!r}: {exc.strerror or exc}") from None
    return p
