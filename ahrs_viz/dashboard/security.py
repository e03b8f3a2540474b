"""What a browser may do to the dashboard: watch, and use the controls as they are shown. Nothing else.

viser trusts its clients: a websocket client (not only the page viser serves) can send any message.
:func:`lock_down` puts a check in front of the messages that change something:

- **Control updates** (``GuiUpdateMessage``): only the ``value`` of an enabled control, of the
  control's own type, finite, inside its ``min``/``max``, one of its ``options``, text of bounded
  length. Anything else (``disabled``, ``options``, ``label``..., a dropdown value it does not offer,
  ``"../../etc/passwd"`` as a model name, NaN for a slider) is refused and logged; the control keeps
  its value. Every callback therefore sees only values the page itself could have sent.
- **Uploads** (``FileTransferStartUpload``): only to an upload button, at most
  :data:`MAX_UPLOAD_BYTES`.
- **The share tunnel** (``ShareUrlRequest``): refused and logged. viser opens a public tunnel through
  share.viser.studio for any client that asks, whether or not the share button is shown; ahrs-viz
  never exposes a session to the internet.

Refusals are logged at WARNING level, the first :data:`LOG_FIRST` per client in full, then counted.
"""

from __future__ import annotations

import collections
import inspect
import logging
import math

log = logging.getLogger(__name__)

MAX_TEXT = 1000  # characters of a text control's value
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
LOG_FIRST = 20


class Guard:
    def __init__(self, server) -> None:
        self.server = server
        self.refused: collections.Counter[int] = collections.Counter()  # client id -> refusals

    # -- logging

    def refuse(self, client_id, what: str) -> None:
        self.refused[client_id] += 1
        n = self.refused[client_id]
        if n <= LOG_FIRST:
            log.warning("refused from browser client %s: %s", client_id, what)
        elif n % 1000 == 0:
            log.warning("refused %d messages from browser client %s", n, client_id)

    # -- control updates

    def check_update(self, handle, updates: dict) -> str:
        """Why ``updates`` to ``handle`` are refused, or "" when they are what the page can send."""
        from viser._gui_handles import (
            GuiButtonGroupHandle,
            GuiButtonHandle,
            GuiCheckboxHandle,
            GuiDropdownHandle,
            GuiTextHandle,
            GuiUploadButtonHandle,
        )

        if set(updates) != {"value"}:
            return f"changes {sorted(updates)} (a browser changes only a control's value)"
        if getattr(handle, "disabled", False):
            return "the control is disabled"
        if getattr(handle, "visible", True) is False:
            return "the control is hidden"
        v = updates["value"]
        if isinstance(handle, GuiUploadButtonHandle):
            return "an upload button's value is set by an upload"
        if isinstance(handle, GuiButtonHandle):
            return "" if isinstance(v, bool) else f"{v!r:.80} for a button"
        if isinstance(handle, (GuiDropdownHandle, GuiButtonGroupHandle)):
            options = tuple(getattr(handle, "options", ()))
            return "" if isinstance(v, str) and v in options else f"{v!r:.80} is not one of its options"
        if isinstance(handle, GuiCheckboxHandle):
            return "" if isinstance(v, bool) else f"{v!r:.80} for a checkbox"
        if isinstance(handle, GuiTextHandle):
            if not isinstance(v, str):
                return f"{v!r:.80} for a text field"
            return "" if len(v) <= MAX_TEXT else f"{len(v)} characters (at most {MAX_TEXT})"
        current = handle.value
        if isinstance(current, (int, float)) and not isinstance(current, bool):
            return _number_problem(v, getattr(handle, "min", None), getattr(handle, "max", None))
        if isinstance(current, tuple):
            if not isinstance(v, (list, tuple)) or len(v) != len(current):
                return f"{v!r:.80}: expected {len(current)} values"
            lo, hi = getattr(handle, "min", None), getattr(handle, "max", None)
            for i, x in enumerate(v):
                why = _number_problem(x, _at(lo, i), _at(hi, i))
                if why:
                    return why
            return ""
        return f"{type(handle).__name__} takes no updates here"

    def gui_update_ok(self, client_id, message) -> bool:
        handle = self.server.gui._gui_input_handle_from_uuid.get(message.uuid)
        if handle is None:
            return False
        why = self.check_update(handle, dict(message.updates))
        if why:
            self.refuse(client_id, f"control {getattr(handle, 'label', '?')!r}: {why}")
        return not why

    # -- uploads

    def upload_ok(self, client_id, message) -> bool:
        from viser._gui_handles import GuiUploadButtonHandle

        handle = self.server.gui._gui_input_handle_from_uuid.get(message.source_component_uuid)
        if not isinstance(handle, GuiUploadButtonHandle):
            self.refuse(client_id, "an upload to something that is not an upload button")
            return False
        size = message.size_bytes
        if not isinstance(size, int) or not 0 <= size <= MAX_UPLOAD_BYTES:
            self.refuse(client_id, f"an upload of {size!r} bytes (at most {MAX_UPLOAD_BYTES})")
            return False
        return True

    # -- the share tunnel

    def on_share_request(self, client_id, message) -> None:
        self.refuse(client_id, "a share-tunnel request (ahrs-viz never opens one)")


def _at(bound, i):
    return None if bound is None else bound[i]


def _number_problem(v, lo, hi) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return f"{v!r:.80} is not a number"
    if not math.isfinite(v):
        return f"{v!r} is not finite"
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        return f"{v!r} is outside [{lo}, {hi}]"
    return ""


def _checked(original, check):
    """``original`` (viser calls it plain or awaits it) run only when ``check(client_id, message)``."""
    if inspect.iscoroutinefunction(original):

        async def async_handler(client_id, message):
            if check(client_id, message):
                await original(client_id, message)

        return async_handler

    def handler(client_id, message):
        if check(client_id, message):
            original(client_id, message)

    return handler


def _replace_handler(conn, message_cls, check) -> None:
    handlers = conn._incoming_handlers.get(message_cls, [])
    conn._incoming_handlers[message_cls] = [_checked(h, check) for h in handlers]


def lock_down(server) -> Guard:
    """Install the checks on ``server`` (a :class:`viser.ViserServer`); returns the guard (its
    ``refused`` counts per client)."""
    from viser import _messages

    guard = Guard(server)
    conn = server._websock_server
    _replace_handler(conn, _messages.GuiUpdateMessage, guard.gui_update_ok)
    _replace_handler(conn, _messages.FileTransferStartUpload, guard.upload_ok)
    conn._incoming_handlers[_messages.ShareUrlRequest] = [guard.on_share_request]
    conn._incoming_handlers[_messages.ShareUrlDisconnect] = []

    def no_share_url(*args, **kwargs):
        log.warning("refused to open a share tunnel (ahrs-viz never exposes a session to the internet)")
        return None

    server.request_share_url = no_share_url  # also for code in this process that would ask
    return guard


# --------------------------------------------------------------------------- who may connect (Host, Origin)

LOOPBACK = ("127.0.0.1", "localhost", "::1")
WILDCARD = ("0.0.0.0", "", "::")


def allowed_hosts(bind: str, extra=()) -> frozenset[str]:
    """The names a request's ``Host`` may carry for a server bound to ``bind``: the bound address and
    ``localhost`` always; this machine's names too when bound to a network address; ``extra``
    (``--allow-host``) besides. IP literals are checked apart (see :func:`host_ok`)."""
    import socket

    names = {bind.strip("[]").lower(), "localhost", *(h.lower().rstrip(".") for h in extra if h)}
    if bind in WILDCARD or bind not in LOOPBACK:
        for name in (socket.gethostname(), socket.getfqdn()):
            if name:
                names |= {name.lower(), name.lower().split(".")[0] + ".local"}
    names.discard("")
    return frozenset(names)


def _split_host(value: str) -> str:
    """``Host``/``Origin`` authority without its port, lower case, no trailing dot."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    if value.count(":") == 1:
        value = value.rsplit(":", 1)[0]
    return value.rstrip(".")


def host_ok(host_header: str | None, bind: str, names: frozenset[str]) -> bool:
    """Whether a request with this ``Host`` is for this server, not for a name an attacker pointed
    at it (DNS rebinding). An IP literal cannot be rebound: allowed when it is the bound address, a
    loopback address while bound to loopback, or any address while bound to all (0.0.0.0)."""
    import ipaddress

    if not host_header or len(host_header) > 300:
        return False
    host = _split_host(host_header)
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return host in names
    if bind in WILDCARD:
        return True
    try:
        bound = ipaddress.ip_address(bind.strip("[]"))
    except ValueError:  # bound by a name: its loopback-ness is unknown, only exact names pass
        return bind in LOOPBACK and ip.is_loopback
    return ip == bound or (bound.is_loopback and ip.is_loopback)


def origin_ok(origin: str | None, host_header: str | None) -> bool:
    """A websocket upgrade from a browser carries the page's ``Origin``: it must be this server's own
    page (same host and port as the request's ``Host``). No ``Origin`` (not a browser: a script on
    this machine, which needs no web page to connect) passes; ``null`` (a sandboxed or file page) does not."""
    if origin is None:
        return True
    from urllib.parse import urlsplit

    try:
        u = urlsplit(origin.strip())
        port = u.port
    except ValueError:
        return False
    if u.scheme not in ("http", "https") or not u.hostname or not host_header:
        return False
    default = 80 if u.scheme == "http" else 443
    want = _split_host(host_header), _port_of(host_header, default)
    return (u.hostname.rstrip(".").lower(), port or default) == want


def _port_of(host_header: str, default: int) -> int:
    h = host_header.strip()
    tail = h.rsplit("]", 1)[-1] if h.startswith("[") else (h if h.count(":") == 1 else "")
    if ":" in tail:
        try:
            return int(tail.rsplit(":", 1)[1])
        except ValueError:
            return -1
    return default


class HandshakeGuard:
    """The check in front of every HTTP request and websocket upgrade of one viser server."""

    def __init__(self, bind: str, hosts: frozenset[str]) -> None:
        self.bind = bind
        self.hosts = hosts
        self.refused = 0

    def why_refused(self, headers) -> str:
        host = headers.get("Host")
        if not host_ok(host, self.bind, self.hosts):
            return f"Host {host!r:.80} is not a name this server answers on (see --allow-host)"
        if headers.get("Upgrade", "").lower() == "websocket" and not origin_ok(headers.get("Origin"), host):
            return f"a websocket from the page of another site (Origin {headers.get('Origin')!r:.80})"
        return ""

    def process_request(self, inner):
        """``inner`` (viser's own process_request, or None) behind the check."""
        import http

        from websockets.datastructures import Headers
        from websockets.http11 import Response

        def process(connection, request):
            why = self.why_refused(request.headers)
            if why:
                self.refused += 1
                if self.refused <= LOG_FIRST or self.refused % 1000 == 0:
                    log.warning("refused a request (%d so far): %s", self.refused, why)
                body = b"refused: " + why.encode("ascii", "replace") + b"\n"
                return Response(
                    http.HTTPStatus.FORBIDDEN,
                    "Forbidden",
                    Headers(
                        {
                            "Content-Type": "text/plain; charset=utf-8",
                            "Content-Length": str(len(body)),
                            "Connection": "close",
                        }
                    ),
                    body,
                )
            return None if inner is None else inner(connection, request)

        return process


def guard_handshake(server, bind: str, extra_hosts=()) -> HandshakeGuard:
    """Refuse, on the running :class:`viser.ViserServer` ``server`` bound to ``bind``, every HTTP
    request whose ``Host`` is not one it answers on (:func:`allowed_hosts` of ``bind`` and
    ``extra_hosts``) and every websocket upgrade whose ``Origin`` is another site's: 403, logged.

    Call it right after making the server (viser starts listening in its constructor; it has no
    hook for this, so the check wraps the ``process_request`` of the websockets server underneath).
    Raises RuntimeError when that server cannot be found (a viser whose insides changed): an
    unguarded dashboard must not start silently."""
    import gc

    from websockets.asyncio.server import Server

    ws = server._websock_server
    found = [o for o in gc.get_objects() if isinstance(o, Server) and _closes_over(o.handler, ws)]
    if len(found) != 1:
        raise RuntimeError(f"cannot guard the viser server's handshake ({len(found)} websockets servers found)")
    guard = HandshakeGuard(bind, allowed_hosts(bind, extra_hosts))
    found[0].process_request = guard.process_request(found[0].process_request)
    logger = found[0].logger
    if isinstance(logger, logging.LoggerAdapter):
        logger = logger.logger
    if not any(isinstance(f, MalformedMessages) for f in logger.filters):
        logger.addFilter(MalformedMessages())
    return guard


class MalformedMessages(logging.Filter):
    """A client whose message viser cannot decode is dropped by the websockets library, which logs
    a full traceback each time: here one WARNING line instead, the first LOG_FIRST then one in 1000."""

    def __init__(self) -> None:
        super().__init__()
        self.count = 0

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info
        if record.msg != "connection handler failed" or not exc or exc[2] is None:
            return True
        import traceback

        if not any(f.name in ("deserialize", "_message_consumer") for f in traceback.extract_tb(exc[2])):
            return True  # not a client's message: a real failure keeps its traceback
        self.count += 1
        record.msg = "dropped a browser client that sent a malformed message (%s: %.100s; %d so far)"
        record.args = (exc[0].__name__, str(exc[1]), self.count)
        record.exc_info, record.exc_text = None, None
        record.levelno, record.levelname = logging.WARNING, "WARNING"
        return self.count <= LOG_FIRST or self.count % 1000 == 0


def _closes_over(fn, obj) -> bool:
    for cell in getattr(fn, "__closure__", None) or ():
        try:
            if cell.cell_contents is obj:
                return True
        except ValueError:  # an empty cell
            continue
    return False
