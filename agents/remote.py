"""A policy behind an openpi policy server (pi0, pi0-FAST, pi0.5 ...) as one of our agents: ``openpi:HOST:PORT``.

The wire protocol is openpi's (``openpi_client.websocket_client_policy``): a websocket; the server
first sends a metadata dict; then every client message is a msgpack-numpy observation dict, answered
by a dict holding ``actions``, an ``(H, 7)`` chunk. The observation is the one of openpi's LIBERO
client (``examples/libero/main.py``):

* ``observation/image``: the agentview frame in openpi's orientation, robosuite's raw (upside-down)
  frame rotated 180 degrees, resized with padding to ``image_size`` (224) by
  ``image_tools.resize_with_pad`` and made uint8 by ``image_tools.convert_to_uint8``;
* ``observation/wrist_image``: the same for the wrist camera;
* ``observation/state``: float32 (8,): end-effector position (3), axis-angle of the end-effector
  quaternion (3, robosuite's ``quat2axisangle``), gripper finger qpos (2), all read from our ``proprio``;
* ``prompt``: the instruction the evaluator feeds (the task's coarse instruction by default).

Orientation: the raw frame rotated 180 degrees is our *upright* frame mirrored left-right
(``upright[:, ::-1]``), which is exactly what the env returns with ``image_flip="horizontal"``.
Rotating an upright frame by 180 degrees would instead give the raw frame mirrored, which is wrong.
:func:`to_openpi_frame` and :func:`from_openpi_frame` convert from and to any ``image_flip``.

Helpers shared with :mod:`agents.serve` (the other direction: our checkpoints behind such a server)
live here too.
"""

from __future__ import annotations

import functools
import time
import warnings
from typing import Any

import numpy as np

from agents.base import ChunkedAgent
from mugil_envs import constants as C
from mugil_envs.frames import flip

__all__ = [
    "CONNECT_DEPRECATION",
    "IMAGE_KEY",
    "MUGIL_PROPRIO_KEY",
    "MUGIL_STATE_KEY",
    "OpenpiAgent",
    "PROMPT_KEY",
    "STATE_KEY",
    "WRIST_KEY",
    "check_chunk",
    "from_openpi_frame",
    "openpi_state",
    "parse_spec",
    "timed_client",
    "to_openpi_frame",
]

IMAGE_KEY = "observation/image"
WRIST_KEY = "observation/wrist_image"
STATE_KEY = "observation/state"
PROMPT_KEY = "prompt"
MUGIL_STATE_KEY = "observation/mugil_state"
"""Our extension: the privileged ``state`` (78,), which openpi's 8-d state cannot give, for state checkpoints."""
MUGIL_PROPRIO_KEY = "observation/mugil_proprio"
"""Our extension: our full ``proprio`` (16,), whose joint positions openpi's 8-d state lacks."""
CONNECT_DEPRECATION = r"connect\(\) must be used as a context manager"
"""websockets' warning about how ``openpi_client`` 0.1.2 connects (harmless: the connection works)."""
OPENPI_FLIP = "horizontal"
"""openpi's frames (raw robosuite rotated 180 degrees) as an ``image_flip`` of our upright frames."""


def to_openpi_frame(frame: np.ndarray, image_flip: str, size: int) -> np.ndarray:
    """An env frame (of orientation ``image_flip``) as openpi's LIBERO client sends it: uint8 ``(size, size, 3)``."""
    from openpi_client import image_tools

    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) frame, got shape {frame.shape}")
    rotated = np.ascontiguousarray(flip(flip(frame, image_flip), OPENPI_FLIP))  # to upright, then to openpi's
    return image_tools.convert_to_uint8(image_tools.resize_with_pad(rotated, size, size))


def from_openpi_frame(frame: np.ndarray, image_flip: str, size: int) -> np.ndarray:
    """An openpi frame as an env of ``image_flip`` and ``camera_size=size`` renders it (resized with padding)."""
    from openpi_client import image_tools

    frame = image_tools.convert_to_uint8(np.asarray(frame))
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"expected a uint8 (H, W, 3) frame, got {frame.dtype} of shape {frame.shape}")
    ours = np.ascontiguousarray(flip(flip(frame, OPENPI_FLIP), image_flip))  # to upright, then to the env's
    return image_tools.resize_with_pad(ours, size, size)


def openpi_state(proprio: np.ndarray) -> np.ndarray:
    """float32 (8,): eef pos (3), eef axis-angle (3), gripper qpos (2) from our ``proprio`` (16,)."""
    from robosuite.utils.transform_utils import quat2axisangle

    proprio = np.asarray(proprio, np.float64)
    if proprio.shape != (C.PROPRIO_DIM,):
        raise ValueError(f"expected proprio of shape ({C.PROPRIO_DIM},), got {proprio.shape}")
    gripper, eef_pos, eef_quat = proprio[7:9], proprio[9:12], proprio[12:16].copy()  # quat2axisangle clips in place
    return np.concatenate([eef_pos, quat2axisangle(eef_quat), gripper]).astype(np.float32)


def check_chunk(reply: Any, where: str) -> np.ndarray:
    """The ``actions`` of a server reply as float32 ``(H, 7)``, or a ``ValueError`` saying what came instead."""
    if not isinstance(reply, dict):
        raise ValueError(f"{where}: expected a reply dict with 'actions', got {type(reply).__name__}")
    if "actions" not in reply:
        error = f"; the server says: {reply['error']}" if "error" in reply else ""
        raise ValueError(f"{where}: the reply has no 'actions' (keys {sorted(map(str, reply))}){error}")
    try:
        chunk = np.asarray(reply["actions"], np.float32)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: 'actions' is not a numeric array: {e}") from e
    if chunk.ndim != 2 or chunk.shape[1] != C.ACTION_DIM or len(chunk) == 0:
        raise ValueError(f"{where}: expected 'actions' of shape (H, {C.ACTION_DIM}), got {chunk.shape}")
    bad = ~np.isfinite(chunk)
    if bad.any():
        rows = sorted({int(r) for r in np.nonzero(bad)[0]})
        raise ValueError(
            f"{where}: expected finite 'actions', got {int(bad.sum())} NaN or inf values (chunk rows {rows})"
        )
    return chunk


def parse_spec(spec: str) -> tuple[str, int]:
    """``openpi:HOST:PORT`` -> ``(host, port)``."""
    prefix, _, address = spec.partition(":")
    host, _, port = address.rpartition(":")
    if prefix != "openpi" or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"expected openpi:HOST:PORT (e.g. openpi:localhost:8000), got {spec!r}")
    return host, int(port)


@functools.cache
def _timed_client_class() -> type:
    from openpi_client import msgpack_numpy
    from openpi_client.base_policy import BasePolicy

    class TimedClientPolicy(BasePolicy):
        """An openpi policy client (openpi-client's ``BasePolicy``) whose ``infer`` waits at most ``timeout`` s.

        The protocol is ``WebsocketClientPolicy``'s (on connect the server sends its metadata;
        ``infer``: pack, send, receive, unpack; a text frame is the server's traceback), built from
        openpi-client's public pieces (``BasePolicy``, ``msgpack_numpy``) and websockets'
        ``recv(timeout)``, which ``WebsocketClientPolicy`` does not offer.
        """

        def __init__(self, host: str, port: int | None = None, timeout: float | None = None):
            import websockets.sync.client

            uri = host if host.startswith("ws") else f"ws://{host}"
            self.uri = f"{uri}:{port}" if port is not None else uri
            self.timeout = timeout
            self.packer = msgpack_numpy.Packer()
            self.connection = websockets.sync.client.connect(self.uri, compression=None, max_size=None)
            self.metadata = msgpack_numpy.unpackb(self.connection.recv(timeout=timeout))

        def get_server_metadata(self) -> dict:
            """What the server sent on connect."""
            return self.metadata

        def infer(self, obs: dict) -> dict:
            """One request; ``TimeoutError`` when no reply comes in time."""
            self.connection.send(self.packer.pack(obs))
            response = self.connection.recv(timeout=self.timeout)
            if isinstance(response, str):
                raise RuntimeError(f"Error in inference server:\n{response}")
            return msgpack_numpy.unpackb(response)

        def reset(self) -> None:
            """Nothing to reset on the client."""

        def close(self) -> None:
            """Close the websocket."""
            self.connection.close()

    return TimedClientPolicy


def timed_client(host: str, port: int | None = None, timeout: float | None = None):
    """A connected ``TimedClientPolicy``: openpi's websocket policy protocol with a reply timeout.

    The class is built on first use, as openpi-client is an optional dependency.
    """
    return _timed_client_class()(host, port, timeout)


class OpenpiAgent(ChunkedAgent):
    """Acts with the policy of an openpi server, speaking its LIBERO client's protocol (module docstring).

    The agent declares ``env_kwargs`` so that the evaluator builds the env openpi's LIBERO client
    uses: both cameras rendered at 256 px (LIBERO's training-data resolution, which openpi resizes to
    224) in openpi's orientation (``image_flip="horizontal"``), so frames need no flip. The evaluator's
    own ``env_kwargs`` may override any of these, so the agent does not trust them: at ``reset(env)``
    it reads the env's ``image_flip`` and converts whatever orientation comes; without an env it
    assumes ``image_flip``. A flag alone would silently send mirrored frames when the two disagree.

    Args:
        host: the server's host (or a ``ws://`` URI).
        port: its port.
        execute_steps: actions of each chunk executed before asking again (openpi's LIBERO client: 5).
        image_size: the side of the frames sent (openpi: 224).
        camera_size: the side the env renders (openpi: 256).
        image_flip: the orientation of the env's frames when ``reset`` gets no env.
        privileged: also send our ``proprio`` and privileged ``state`` (:data:`MUGIL_PROPRIO_KEY`,
            :data:`MUGIL_STATE_KEY`; the env then renders ``obs_mode="rgb+state"``), for a state
            checkpoint behind :mod:`agents.serve`. openpi's own servers ignore extra keys.
        connect_timeout: seconds to keep retrying a refused connection (a server still starting).
        request_timeout: seconds to wait for each reply (``None``: forever). A server that does not
            answer in time, or that closes the connection, is a ``ConnectionError`` naming its address;
            the evaluator's journal keeps the episodes finished before it, so a rerun resumes.
    """

    name = "openpi"

    def __init__(
        self,
        host: str = "localhost",
        port: int = 8000,
        execute_steps: int = 5,
        image_size: int = 224,
        camera_size: int = 256,
        image_flip: str = OPENPI_FLIP,
        privileged: bool = False,
        connect_timeout: float = 30.0,
        request_timeout: float | None = 120.0,
    ):
        super().__init__(execute_steps)
        if image_flip not in C.IMAGE_FLIPS:
            raise ValueError(f"image_flip must be one of {C.IMAGE_FLIPS}, got {image_flip!r}")
        self.host, self.port = host, int(port)
        self.image_size = int(image_size)
        self.image_flip = image_flip
        self.privileged = bool(privileged)
        self.connect_timeout = float(connect_timeout)
        if request_timeout is not None and not float(request_timeout) > 0:
            raise ValueError(f"request_timeout must be > 0 seconds or None, got {request_timeout!r}")
        self.request_timeout = None if request_timeout is None else float(request_timeout)
        self.env_kwargs = {
            "obs_mode": "rgb+state" if privileged else "rgb",
            "cameras": ["agentview", "eye_in_hand"],
            "image_flip": image_flip,
            "camera_size": int(camera_size),
        }
        self.server_metadata: dict[str, Any] | None = None
        self._client = None

    @property
    def address(self) -> str:
        """``host:port`` of the server."""
        return f"{self.host}:{self.port}"

    def reset(self, env: Any = None) -> None:
        """Drop queued actions; read the orientation of ``env``'s frames."""
        super().reset(env)
        found = getattr(getattr(env, "unwrapped", None), "image_flip", None)
        if found in C.IMAGE_FLIPS:
            self.image_flip = found

    def connect(self):
        """The ``WebsocketClientPolicy`` (connected on first use; retries a refused connection for a while)."""
        if self._client is None:
            deadline = time.monotonic() + self.connect_timeout
            while True:
                try:
                    with warnings.catch_warnings():  # openpi_client 0.1.2 connects as websockets >= 14 deprecates
                        warnings.filterwarnings("ignore", CONNECT_DEPRECATION, DeprecationWarning)
                        self._client = timed_client(self.host, self.port, timeout=self.request_timeout)
                    break
                except OSError as e:
                    if time.monotonic() >= deadline:
                        raise ConnectionError(
                            f"{self.name}: no policy server at {self.address} after {self.connect_timeout:.0f} s "
                            f"({e}); start one first (openpi's scripts/serve_policy.py, python -m agents.serve)"
                        ) from e
                    time.sleep(0.5)
            self.server_metadata = self._client.get_server_metadata()
        return self._client

    def observation(self, obs: dict[str, np.ndarray], language: str) -> dict[str, Any]:
        """Our env observation and instruction as openpi's LIBERO observation dict."""
        missing = [k for k in (C.OBS_AGENTVIEW, C.OBS_WRIST, C.OBS_PROPRIO) if k not in obs]
        if self.privileged and C.OBS_STATE not in obs:
            missing.append(C.OBS_STATE)
        if missing:
            raise ValueError(
                f"{self.name}: observation lacks {missing} (build the env with agent.env_kwargs = "
                f"{self.env_kwargs}), got keys {sorted(obs)}"
            )
        element = {
            IMAGE_KEY: to_openpi_frame(obs[C.OBS_AGENTVIEW], self.image_flip, self.image_size),
            WRIST_KEY: to_openpi_frame(obs[C.OBS_WRIST], self.image_flip, self.image_size),
            STATE_KEY: openpi_state(obs[C.OBS_PROPRIO]),
            PROMPT_KEY: str(language),
        }
        if self.privileged:
            element[MUGIL_PROPRIO_KEY] = np.asarray(obs[C.OBS_PROPRIO], np.float32)
            element[MUGIL_STATE_KEY] = np.asarray(obs[C.OBS_STATE], np.float32)
        return element

    def predict_action_chunk(self, obs: dict[str, np.ndarray], language: str) -> np.ndarray:
        """The server's chunk for this observation, float32 ``(H, 7)`` (:class:`ChunkedAgent` clips it)."""
        from websockets.exceptions import ConnectionClosed

        element = self.observation(obs, language)
        client = self.connect()
        try:
            reply = client.infer(element)
        except TimeoutError as e:
            self.close()
            raise ConnectionError(
                f"{self.name}: the policy server at {self.address} sent no reply within "
                f"{self.request_timeout:g} s (request_timeout)"
            ) from e
        except ConnectionClosed as e:
            self._client = None
            raise ConnectionError(
                f"{self.name}: the policy server at {self.address} closed the connection ({e}); is it still running?"
            ) from e
        except RuntimeError as e:  # openpi's convention: the server's traceback as a text frame
            self._client = None
            raise RuntimeError(f"{self.name}: the policy server at {self.address} failed: {e}") from e
        return check_chunk(reply, f"{self.name} server at {self.address}")

    def close(self) -> None:
        """Close the connection (the next chunk reconnects)."""
        if self._client is not None:
            self._client.close()
            self._client = None
