"""The operator's console (``motioncue console``): a web page fed from zenoh (docs/console.md).

- :mod:`.model`: the transport-free core: decoded messages in, the page's frame JSON out
  (forward kinematics of the measured and commanded legs, rates, clamp counters, traces).
- :mod:`.auth`: operator logins (a ``user:password`` file) and their session tokens.
- :mod:`.tuning`: live washout tuning: the keys of the running washout, updates, partial files.
- :mod:`.bridge`: the zenoh side (subscribers polled at the frame rate, e-stop, washout puts).
- :mod:`.server`: the web side (aiohttp: the page, its websocket, the operator's actions).
"""
