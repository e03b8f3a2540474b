"""A bare viser websocket client: connects like a browser tab and decodes what the server sends
(used by the dashboard tests and benchmarks/dashboard.py; no browser needed).

viser's wire format: each frame is ``[8 B uncompressed size][8 B compressed size][zstd(msgpack)]``
then aligned binary buffers; the msgpack holds ``{"messages": [{"type": ..., ...}], ...}``.
"""

from __future__ import annotations

import threading
import time

import msgspec.msgpack
import viser
import zstandard
from viser._messages import GuiUpdateMessage, ViewerCameraMessage


def decode(frame: bytes) -> list[dict]:
    n = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + n], max_output_size=1 << 28)
    return msgspec.msgpack.decode(inner)["messages"]


class WireClient:
    """Connects to a viser server in a thread and counts the orientation updates of one node."""

    def __init__(self, url: str, node: str = "/ned/body") -> None:
        self.url = url.replace("http://", "ws://")
        self.node = node
        self.updates = 0  # SetOrientationMessage for ``node``
        self.update_times: list[float] = []
        self.last_wxyz = None
        self.message_types: set[str] = set()
        self.camera_positions: list[tuple] = []  # SetCameraPositionMessage sent to this client
        self.theme: dict | None = None  # the last ThemeConfigurationMessage
        self.bytes = 0
        self.gui: dict[str, dict] = {}  # uuid -> {"type": the creating message's type, "props": current props}
        self.gui_updates: list[tuple[float, str, dict]] = []  # (time, uuid, updates) as received
        self.visible: dict[str, bool] = {}  # scene node -> its last SetSceneNodeVisibilityMessage
        self._stop = threading.Event()
        self._ready = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> WireClient:
        self._thread.start()
        if not self._ready.wait(10):
            raise RuntimeError(f"no connection to {self.url}: {self.error}")
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5)

    def drop(self) -> None:
        """Vanish like a tab on a laptop that lost its network: the TCP connection is cut, no
        websocket close handshake."""
        import socket

        sock = self.ws.socket
        try:
            sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._stop.set()
        self._thread.join(5)

    def send(self, message) -> None:
        """Any viser message, as a (possibly hostile) client would send it."""
        self.ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def set_gui(self, handle, value) -> None:
        """What a browser sends when the user changes a control (or clicks a button group)."""
        msg = GuiUpdateMessage(uuid=handle._impl.uuid, updates={"value": value})
        self.ws.send(msgspec.msgpack.encode(msg.as_serializable_dict()))

    def _run(self) -> None:
        from websockets.sync.client import connect

        try:
            with connect(self.url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None, compression=None) as ws:
                # A browser reports its camera first; viser counts it as a client from then on.
                hello = ViewerCameraMessage(
                    wxyz=(1.0, 0.0, 0.0, 0.0),
                    position=(-2.0, -2.0, 1.0),
                    fov=1.0,
                    near=0.01,
                    far=100.0,
                    image_height=600,
                    image_width=800,
                    look_at=(0.0, 0.0, 0.0),
                    up_direction=(0.0, 0.0, 1.0),
                )
                ws.send(msgspec.msgpack.encode(hello.as_serializable_dict()))  # client -> server: plain msgpack
                self.ws = ws
                self._ready.set()
                while not self._stop.is_set():
                    try:
                        frame = ws.recv(timeout=0.2)
                    except TimeoutError:
                        continue
                    self.bytes += len(frame)
                    now = time.monotonic()
                    for m in decode(frame):
                        self.message_types.add(m["type"])
                        if m["type"] == "SetOrientationMessage" and m.get("name") == self.node:
                            self.updates += 1
                            self.update_times.append(now)
                            self.last_wxyz = tuple(m["wxyz"])
                        elif m["type"] == "SetCameraPositionMessage":
                            self.camera_positions.append(tuple(m["position"]))
                        elif m["type"] == "ThemeConfigurationMessage":
                            self.theme = m
                        elif m["type"] == "GuiUpdateMessage" and m.get("uuid") in self.gui:
                            self.gui[m["uuid"]]["props"].update(m.get("updates") or {})
                            self.gui_updates.append((now, m["uuid"], dict(m.get("updates") or {})))
                        elif m["type"] == "GuiRemoveMessage":
                            self.gui.pop(m.get("uuid"), None)
                        elif m["type"].startswith("Gui") and "uuid" in m and isinstance(m.get("props"), dict):
                            self.gui[m["uuid"]] = {"type": m["type"], "props": dict(m["props"])}
                        elif m["type"] == "SetSceneNodeVisibilityMessage":
                            self.visible[m["name"]] = bool(m["visible"])
        except BaseException as e:  # reported by __enter__ or the test
            self.error = e
            self._ready.set()
