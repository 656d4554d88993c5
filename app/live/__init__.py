"""The browser app (viser): the session and its modes, the one pipeline from a frame to a
view, the panel, the 3-D scene, the server, and the guard in front of every browser message.

``python -m app`` starts it (:mod:`app.__main__`)."""
