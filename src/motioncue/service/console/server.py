"""The console's web side (aiohttp): the page, its websocket of frames, the operator's actions.

- ``GET /``, ``/static/*``: the page (every asset ships in the package: no CDN, no internet).
- ``GET /ws``: a websocket; the server sends ``init`` (geometry, trace history) and then one
  ``frame`` per period (:class:`~.model.ConsoleModel`); the page may send ``{"select_rig": R}``.
- ``POST /api/login`` ``{"user", "password"}`` (a cookie), ``/api/logout``, ``GET /api/me``.
- ``POST /api/estop`` ``{"engage": bool}``: as ``motioncue estop``, with the acknowledgement.
- ``GET /api/washout`` (the keys of the running washout), ``POST /api/washout``
  ``{"key", "value"}`` (a live update; the stage's answer), ``GET /api/washout.yaml`` (save).

Actions need an operator's login and a same-origin request (the ``Origin`` header, when the
browser sends one, must be this server).
"""

from __future__ import annotations

import asyncio
import json
import time
from importlib import resources

from aiohttp import WSMsgType, web

from motioncue.errors import ConfigError
from motioncue.service.console import tuning
from motioncue.service.console.auth import log
from motioncue.service.console.model import ConsoleModel, RigDirectory

COOKIE = "motioncue_console"
ESTOP_TIMEOUT_S = 5.0
STATIC = ("index.html", "console.js", "console.css")


def _asset(name: str) -> bytes:
    return resources.files("motioncue.service.console").joinpath("static", name).read_bytes()


class Console:
    """The running console: the bridge, the model of the selected rig, the connected pages.

    Parameters
    ----------
    bridge : Bridge
        The zenoh side (or a stand-in with the same methods: tests).
    make_model : callable
        ``make_model(rig)`` -> a :class:`~.model.ConsoleModel`.
    operators : Operators
        Who may act.
    rig : str
        The rig shown first.
    frame_hz : float
        Frames per second pushed to each page.
    """

    def __init__(self, bridge, make_model, operators, rig: str = "sim", frame_hz: float = 40.0):
        self.bridge = bridge
        self.make_model = make_model
        self.operators = operators
        self.frame_hz = frame_hz
        self.directory = RigDirectory()
        self.pages: set[web.WebSocketResponse] = set()
        self.frames = 0
        self._select(rig)

    def _select(self, rig: str) -> None:
        self.bridge.select(rig)
        self.model: ConsoleModel = self.make_model(rig)

    def app(self) -> web.Application:
        """The aiohttp application."""
        app = web.Application()
        r = app.router
        r.add_get("/", self.page)
        r.add_get("/static/{name}", self.static)
        r.add_get("/ws", self.websocket)
        r.add_post("/api/login", self.login)
        r.add_post("/api/logout", self.logout)
        r.add_get("/api/me", self.me)
        r.add_post("/api/estop", self.estop)
        r.add_get("/api/washout", self.washout)
        r.add_post("/api/washout", self.washout_set)
        r.add_get("/api/washout.yaml", self.washout_yaml)
        return app

    # ------------------------------------------------------------------ frames
    async def run_frames(self, stop: asyncio.Event) -> None:
        """Poll zenoh and push a frame to every page, ``frame_hz`` times a second, until ``stop``."""
        period = 1.0 / self.frame_hz
        loop = asyncio.get_running_loop()
        deadline = loop.time()
        while not stop.is_set():
            now = time.time()
            self.bridge.poll(self.model, self.directory, now)
            frame = self.model.frame(now, views=bool(self.pages))
            self.frames += 1
            if self.pages:
                frame["rigs"] = self.directory.rigs()
                await self._broadcast(json.dumps(frame))
            deadline += period
            delay = deadline - loop.time()
            if delay < -period:              # fell behind (a busy machine): no burst to catch up
                deadline = loop.time()
                delay = 0.0
            try:
                await asyncio.wait_for(stop.wait(), timeout=max(delay, 0.0))
            except asyncio.TimeoutError:
                pass

    async def _broadcast(self, text: str) -> None:
        """Send ``text`` to every page; a page gone meanwhile is dropped, never an error of the loop."""
        for ws in list(self.pages):
            if ws.closed:
                self.pages.discard(ws)
                continue
            try:
                await ws.send_str(text)
            except (ConnectionError, RuntimeError):
                self.pages.discard(ws)

    async def websocket(self, request: web.Request) -> web.WebSocketResponse:
        """A page's websocket: init, then frames; ``{"select_rig": R}`` switches the rig for every page."""
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        await ws.send_str(json.dumps({**self.model.init(), "rigs": self.directory.rigs()}))
        self.pages.add(ws)
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    want = json.loads(msg.data).get("select_rig")
                except (ValueError, AttributeError):
                    continue
                if isinstance(want, str) and want and want != self.model.rig:
                    try:
                        self._select(want)
                    except ConfigError as exc:
                        await ws.send_str(json.dumps({"type": "error", "error": str(exc)}))
                        continue
                    log(f"rig {want!r} selected")
                    await self._broadcast(json.dumps({**self.model.init(), "rigs": self.directory.rigs()}))
        finally:
            self.pages.discard(ws)
        return ws

    # ------------------------------------------------------------------ pages
    async def page(self, request: web.Request) -> web.Response:
        """The page."""
        return web.Response(body=_asset("index.html"), content_type="text/html", charset="utf-8",
                            headers={"Cache-Control": "no-store"})

    async def static(self, request: web.Request) -> web.Response:
        """The page's script and style sheet (only these names)."""
        name = request.match_info["name"]
        if name not in STATIC:
            raise web.HTTPNotFound()
        kind = {"js": "application/javascript", "css": "text/css", "html": "text/html"}[name.rsplit(".", 1)[1]]
        return web.Response(body=_asset(name), content_type=kind, charset="utf-8")

    # ------------------------------------------------------------------ operators
    def _operator(self, request: web.Request) -> str:
        """The logged-in operator of an action, else 401 / 403 (a request from another origin)."""
        origin = request.headers.get("Origin")
        if origin is not None and origin != f"{request.scheme}://{request.host}":
            raise web.HTTPForbidden(text=json.dumps({"error": f"request from another origin ({origin}) refused"}),
                                    content_type="application/json")
        user = self.operators.user_of(request.cookies.get(COOKIE))
        if user is None:
            raise web.HTTPUnauthorized(text=json.dumps({"error": "log in as an operator first"}),
                                       content_type="application/json")
        return user

    async def login(self, request: web.Request) -> web.Response:
        """Log in: a token in an HttpOnly cookie; 401 for a wrong user or password (logged)."""
        try:
            body = await request.json()
        except ValueError:
            body = {}
        user, password = str(body.get("user", "")), str(body.get("password", ""))
        token = self.operators.login(user, password, request.remote or "?")
        if token is None:
            await asyncio.sleep(0.5)                         # slows guessing down
            return web.json_response({"error": f"login refused for user {user!r}: wrong user or password"},
                                     status=401)
        resp = web.json_response({"user": user})
        resp.set_cookie(COOKIE, token, httponly=True, samesite="Strict", max_age=int(self.operators.ttl_s))
        return resp

    async def logout(self, request: web.Request) -> web.Response:
        """Log out."""
        self.operators.logout(request.cookies.get(COOKIE))
        resp = web.json_response({"user": None})
        resp.del_cookie(COOKIE)
        return resp

    async def me(self, request: web.Request) -> web.Response:
        """Who is logged in on this browser (``user`` null: nobody)."""
        return web.json_response({"user": self.operators.user_of(request.cookies.get(COOKIE))})

    # ------------------------------------------------------------------ actions
    async def estop(self, request: web.Request) -> web.Response:
        """E-stop or release, as ``motioncue estop``: the acknowledgement, or what was seen instead."""
        user = self._operator(request)
        try:
            engage = bool((await request.json()).get("engage", True))
        except ValueError:
            engage = True
        keys = self.bridge.keys
        log(f"operator {user!r}: {'e-stop' if engage else 'release'} requested on rig {keys.rig!r}")
        res = await asyncio.to_thread(self.bridge.estop, engage, ESTOP_TIMEOUT_S)
        msg = res.message(keys)
        log(f"operator {user!r}: {msg}")
        return web.json_response({"engage": engage, "acknowledged": res.acknowledged, "ack_s": res.ack_s,
                                  "mode": None if res.last is None else res.last.mode.name, "message": msg})

    async def _current(self):
        """(configuration, retunes) of the running washout, or (None, why not)."""
        cur = await asyncio.to_thread(self.bridge.washout_current)
        if cur is None:
            return None, f"no washout stage answered on rig {self.bridge.keys.rig!r} (config/washout/current)"
        return tuning.config_of(cur), cur.get("retunes")

    async def washout(self, request: web.Request) -> web.Response:
        """The keys of the running washout: unit, range, default, value, description (as ``config explain``).

        ``available`` false (with ``error``) when no washout stage answers: not an HTTP error, the page retries.
        """
        cfg, retunes = await self._current()
        if cfg is None:
            return web.json_response({"available": False, "error": retunes})
        return web.json_response({"available": True, "algorithm": cfg.algorithm, "retunes": retunes,
                                  "rows": tuning.washout_rows(cfg)})

    async def washout_set(self, request: web.Request) -> web.Response:
        """Change one key live: put on ``config/washout``; the stage's answer (ok, or the validation error)."""
        user = self._operator(request)
        try:
            body = await request.json()
            doc = tuning.update_document(str(body["key"]), str(body["value"]))
        except (ValueError, KeyError, TypeError):
            return web.json_response({"ok": False, "error": "expected {\"key\": ..., \"value\": ...}"}, status=400)
        except ConfigError as exc:
            return web.json_response({"ok": False, "error": str(exc)}, status=400)
        st = await asyncio.to_thread(self.bridge.retune, doc)
        if st is None:
            st = {"ok": False, "error": f"no answer from the washout stage on {self.bridge.keys.config_washout_status}"}
        log(f"operator {user!r}: washout {body['key']} = {body['value']}: "
            + ("applied" if st.get("ok") else f"refused: {st.get('error')}"))
        return web.json_response(st, status=200 if st.get("ok") else 422)

    async def washout_yaml(self, request: web.Request) -> web.Response:
        """The running washout as a partial YAML file (the keys that differ from the defaults), to download."""
        cfg, why = await self._current()
        if cfg is None:
            raise web.HTTPServiceUnavailable(text=why)
        return web.Response(text=tuning.partial_file(cfg), content_type="application/x-yaml", charset="utf-8",
                            headers={"Content-Disposition": f'attachment; filename="washout-{self.model.rig}.yaml"'})
