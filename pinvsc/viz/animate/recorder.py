"""A server-less Meshcat "window" that records the scene for a static page.

:class:`meshcat.Visualizer` talks to a "window"; here the window is
:class:`SceneRecorder`, which keeps the scene tree exactly as Meshcat's zmq
server would (``set_object`` / ``set_transform`` / ``set_property`` /
``delete`` / ``set_animation``) and hands it out as the msgpack command
blobs the server's ``static_html()`` embeds, except that the animation is
replayed last, after the objects it moves.
"""

from __future__ import annotations


class SceneRecorder:
    """A server-less stand-in for ``meshcat.visualizer.ViewerWindow``.

    ``meshcat.Visualizer(window=SceneRecorder())`` sends every command here;
    the recorder keeps Meshcat's scene tree (the same bookkeeping as
    ``meshcat.servers.zmqserver.ZMQWebSocketBridge``) and turns it into the
    msgpack command blobs a viewer replays.
    """

    web_url = None

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self._new_tree = SceneTree
        self.tree = SceneTree()
        self.animation: bytes | None = None

    @staticmethod
    def _pack(data: dict) -> bytes:
        import umsgpack

        return umsgpack.packb(data)

    def send(self, command) -> None:
        """Apply one Meshcat command to the recorded scene tree.

        Args:
            command: a ``meshcat.commands`` object (anything with ``lower()``).

        Raises:
            NotImplementedError: a command that needs a live browser
                (``capture_image`` and the like).
        """
        from meshcat.servers.tree import find_node

        data = command.lower()
        cmd = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        if cmd == "set_animation":
            self.animation = self._pack(data)
        elif cmd == "set_object":
            node = find_node(self.tree, path)
            node.object = self._pack(data)
            node.properties = []
        elif cmd == "set_transform":
            find_node(self.tree, path).transform = self._pack(data)
        elif cmd == "set_property":
            find_node(self.tree, path).properties.append(self._pack(data))
        elif cmd == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._new_tree()
        else:  # capture_image and the like need a live browser
            raise NotImplementedError(f"meshcat command {cmd!r} has no meaning in a static file")

    def has_object(self, path: str) -> bool:
        """Whether the node at ``path`` (e.g. ``/meshcat/arm/visuals/link_0``) holds an object."""
        node = self.tree  # a TreeNode is a defaultdict of its children: no find_node (it creates)
        for name in (p for p in path.split("/") if p):
            if name not in node:
                return False
            node = node[name]
        return node.object is not None

    def commands(self) -> list[bytes]:
        """The scene as msgpack blobs, parents before children, animation last."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        if self.animation is not None:
            out.append(self.animation)
        return out

    def close(self) -> None:
        pass
