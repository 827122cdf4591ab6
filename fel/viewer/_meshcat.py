"""meshcat, imported in one place for the viewer package.

meshcat 0.3.2 imports its server module (and with it the deprecated ``zmq.eventloop.ioloop``) on ``import meshcat``;
that DeprecationWarning is silenced here, once.
"""

from __future__ import annotations

import warnings

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation, AnimationClip, AnimationTrack
    from meshcat.servers.tree import SceneTree
    from meshcat.servers.zmqserver import ZMQWebSocketBridge
    from meshcat.visualizer import ViewerWindow

__all__ = [
    "Animation",
    "AnimationClip",
    "AnimationTrack",
    "SceneTree",
    "ViewerWindow",
    "ZMQWebSocketBridge",
    "meshcat",
    "mg",
]
