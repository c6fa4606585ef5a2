"""A Meshcat server on 127.0.0.1 in a thread of this process, and a ZeroMQ client with
time-outs.

meshcat-python's own server (``meshcat-server``, or ``meshcat.Visualizer()`` with no URL)
is a separate process whose websocket listens on every interface, and its client can
hang (``vis.wait()``) or fail (``vis.close()``). Here the same bridge runs in a thread,
its web server and ZeroMQ socket bound to 127.0.0.1 only: it ends with the process that
started it, and :meth:`LocalMeshcatServer.close` stops it and frees both ports.
"""

from __future__ import annotations

import asyncio
import threading
import warnings

import umsgpack
import zmq

from ..exceptions import ConfigError, DobacError, shown

HOST = "127.0.0.1"


class MeshcatServerError(DobacError):
    """The Meshcat server cannot be started, or does not answer."""


# --------------------------------------------------------------------------- the server


class LocalMeshcatServer:
    """Meshcat's ZeroMQ-to-websocket bridge, in a thread, listening on 127.0.0.1 only.

    ``zmq_url`` and ``web_url`` are set once it listens; :meth:`close` stops it and frees
    both ports. The bridge is meshcat's own (same scene cache, same viewer files).
    """

    def __init__(self, timeout: float = 10.0) -> None:
        self.zmq_url: str = ""
        self.web_url: str = ""
        self.ports: tuple[int, int] = (0, 0)  # (web, zmq)
        self._bridge = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dobac-meshcat-server", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise MeshcatServerError(f"the Meshcat server did not start within {timeout:g} s")
        if self._error is not None:
            raise MeshcatServerError(
                f"the Meshcat server did not start: {self._error}"
            ) from self._error

    @staticmethod
    def _bridge_class():
        import tornado.web

        with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated eventloop
            warnings.simplefilter("ignore", DeprecationWarning)
            from meshcat.servers import zmqserver as zs

        class QuietSocket(zs.WebSocketHandler):
            def open(self):
                self.bridge.websocket_pool.add(self)
                self.bridge.send_scene(self)

            def on_close(self):
                self.bridge.websocket_pool.discard(self)

        class NoIcon(tornado.web.RequestHandler):
            def get(self):
                self.set_status(204)  # no favicon: not a 404 in the browser's console

        class LocalBridge(zs.ZMQWebSocketBridge):
            """The stock bridge, its web server bound to 127.0.0.1 (the stock one binds
            every interface: ``app.listen(port)``), with a ZeroMQ context of its own, so
            that terminating it closes the listening socket before close() returns."""

            def __init__(self, *args, **kwargs):
                self.context = zmq.Context()  # the stock bridge shares one per class
                super().__init__(*args, **kwargs)

            def make_app(self):
                app = tornado.web.Application(
                    [
                        (
                            r"/static/(.*)",
                            zs.StaticFileHandlerNoCache,
                            {"path": zs.VIEWER_ROOT, "default_filename": zs.VIEWER_HTML},
                        ),
                        (r"/", QuietSocket, {"bridge": self}),
                        (r"/favicon.ico", NoIcon),
                    ],
                    log_function=lambda handler: None,
                )
                servers = self.http_servers = []
                listen = app.listen

                def listen_local(port, address=None, **kwargs):
                    server = listen(port, address=HOST, **kwargs)
                    servers.append(server)
                    return server

                app.listen = listen_local
                return app

        return LocalBridge

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        try:
            # meshcat's own port search (from 7000 and 6000), saying on stderr when one is
            # taken; our make_app binds the web server to 127.0.0.1, as ZeroMQ already is.
            bridge = self._bridge_class()(host=HOST)
            self._bridge = bridge
            self.zmq_url, self.web_url = bridge.zmq_url, bridge.web_url
            self.ports = (int(bridge.fileserver_port), int(bridge.zmq_url.rsplit(":", 1)[1]))
        except BaseException as exc:  # noqa: BLE001 - reported to the starting thread
            self._error = exc
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            try:
                bridge.zmq_stream.close()
                bridge.zmq_socket.close(linger=0)
                bridge.context.term()  # returns once ZeroMQ has closed its sockets
            finally:
                loop.close()

    async def _shutdown(self) -> None:
        bridge = self._bridge
        for socket in list(bridge.websocket_pool):
            socket.close()
        bridge.websocket_pool.clear()
        for server in getattr(bridge, "http_servers", []):
            server.stop()
            try:
                await asyncio.wait_for(server.close_all_connections(), 2.0)
            except Exception:  # noqa: BLE001 - a connection that will not close: closing anyway
                pass
        asyncio.get_running_loop().stop()

    @property
    def clients(self) -> int:
        """Browser tabs connected now."""
        if self._bridge is None or not self.running:
            return 0
        return len(self._bridge.websocket_pool)

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def close(self, timeout: float = 5.0) -> None:
        """Close the browser connections, stop listening, end the thread (idempotent)."""
        if self._loop is None or not self._thread.is_alive():
            return
        try:
            asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop)
        except RuntimeError:  # the loop is already closed
            return
        self._thread.join(timeout)


# --------------------------------------------------------------------------- the client


class MeshcatClient:
    """A ZeroMQ REQ socket to a Meshcat server, with time-outs (meshcat's own blocks)."""

    def __init__(self, zmq_url: str, timeout: float) -> None:
        self.zmq_url = zmq_url
        self.timeout_ms = int(1000 * timeout)
        self.context = zmq.Context.instance()
        self.socket = self._connect()

    def _connect(self):
        socket = self.context.socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        socket.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        try:
            socket.connect(self.zmq_url)
        except zmq.ZMQError as exc:
            socket.close(linger=0)
            raise ConfigError("zmq_url", self.zmq_url, f"is not a ZeroMQ address ({exc})") from None
        return socket

    def _request(self, frames: list[bytes]) -> bytes:
        try:
            self.socket.send_multipart(frames)
            return self.socket.recv()
        except zmq.Again:
            self.socket.close(linger=0)
            self.socket = self._connect()  # a REQ socket that timed out cannot be reused
            raise MeshcatServerError(
                f"no Meshcat server answers at {self.zmq_url} (start one with `meshcat-server`, "
                "or leave out the ZeroMQ URL to let dobac-pin start its own)"
            ) from None

    def web_url(self) -> str:
        url = self._request([b"url"]).decode("utf-8")
        # meshcat's client reconnects after asking for the URL (its server's receiver
        # callback can stall otherwise); so do we.
        self.socket.close(linger=0)
        self.socket = self._connect()
        return url

    def send(self, cmd: dict) -> None:
        reply = self._request(
            [cmd["type"].encode(), cmd.get("path", "").encode(), umsgpack.packb(cmd)]
        )
        if reply != b"ok":
            raise MeshcatServerError(
                f"the Meshcat server refused a {cmd['type']}: {shown(reply[:200])}"
            )

    def close(self) -> None:
        self.socket.close(linger=0)
