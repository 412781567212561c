"""Serve one of our checkpoints over openpi's policy-server protocol, so openpi clients can drive it.

``python -m agents.serve --checkpoint PATH [--host 127.0.0.1] [--port 8000]`` loads an MDT or MuGIL
checkpoint (:func:`agents.checkpoint.load_agent`) and answers openpi's websocket protocol (the one
``openpi_client.websocket_client_policy.WebsocketClientPolicy`` speaks; see :mod:`agents.remote`):

1. on connect the server sends a metadata dict: ``agent``, ``action_horizon`` (the chunk length),
   ``execute_steps`` (what our own evaluation executes of a chunk), ``env_kwargs`` (the env the
   checkpoint was trained on) and ``observation_keys`` (what each observation must hold);
2. every observation (openpi's LIBERO keys) is mapped back to ours: ``observation/image`` and
   ``observation/wrist_image`` are flipped from openpi's orientation to the checkpoint's (upright)
   and resized with padding to its ``camera_size``; the agent's ``predict_action_chunk(obs, prompt)``
   answers ``{"actions": float32 (H, 7)}``.

openpi's 8-d ``observation/state`` holds neither our privileged 78-d ``state`` nor our joint
positions, so a state checkpoint needs two extra keys, ``observation/mugil_state`` (78,) and
``observation/mugil_proprio`` (16,) (``OpenpiAgent(privileged=True)`` sends both). An observation
that cannot be mapped gets the message as a text frame, which openpi's client raises as its error
(``RuntimeError: Error in inference server: ...``), and the connection stays open; an exception inside
the agent gets openpi's answer, the traceback as a text frame, and the connection is closed. Served
actions are clipped to the action space, [-1, 1]; a reply whose chunk needed it says by how much
(``actions_unclipped_range``).

:func:`serve` runs the server on a background thread; it also serves any openpi-style policy (an
object with ``infer(obs) -> dict``) as it is, without the mapping.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
import traceback
from typing import Any

import numpy as np

from agents.remote import (
    IMAGE_KEY,
    MUGIL_PROPRIO_KEY,
    MUGIL_STATE_KEY,
    PROMPT_KEY,
    STATE_KEY,
    WRIST_KEY,
    from_openpi_frame,
)
from mugil_envs import constants as C
from mugil_envs.errors import add_debug_option, run_main

__all__ = ["AgentPolicy", "ObservationError", "PolicyServer", "main", "serve"]

logger = logging.getLogger(__name__)

CAMERA_OPENPI_KEYS = {"agentview": IMAGE_KEY, "eye_in_hand": WRIST_KEY}
"""Our camera names -> openpi's observation keys."""
INTERNAL_ERROR = 1011
"""The websocket close code openpi's server closes with after an exception."""
DEFAULT_CAMERA_SIZE = 128
"""The env's ``camera_size`` default, for checkpoints whose ``env_kwargs`` name none."""


class ObservationError(ValueError):
    """An observation the served agent cannot read; answered with its message as a text frame."""


class AgentPolicy:
    """One of our agents as an openpi policy: ``infer(openpi observation) -> {"actions": (H, 7)}``."""

    def __init__(self, agent: Any):
        self.agent = agent
        env_kwargs = dict(getattr(agent, "env_kwargs", None) or {})
        self.env_kwargs = env_kwargs
        self.obs_mode = env_kwargs.get("obs_mode", "rgb")
        self.cameras = tuple(env_kwargs.get("cameras", ("agentview",))) if "rgb" in self.obs_mode else ()
        self.camera_size = int(env_kwargs.get("camera_size", DEFAULT_CAMERA_SIZE))
        self.image_flip = env_kwargs.get("image_flip", "none")
        self.needs_state = "state" in self.obs_mode
        unknown = [c for c in self.cameras if c not in CAMERA_OPENPI_KEYS]
        if unknown:
            raise ValueError(f"{agent.name}: cameras {unknown} have no openpi key ({sorted(CAMERA_OPENPI_KEYS)})")

    @property
    def observation_keys(self) -> list[str]:
        """The keys each observation must hold for this agent."""
        keys = [CAMERA_OPENPI_KEYS[c] for c in self.cameras]
        return [*keys, MUGIL_STATE_KEY, MUGIL_PROPRIO_KEY, PROMPT_KEY] if self.needs_state else [*keys, PROMPT_KEY]

    @property
    def metadata(self) -> dict[str, Any]:
        """What the server sends first."""
        config = getattr(getattr(self.agent, "policy", None), "config", None)
        return {
            "agent": self.agent.name,
            "action_horizon": getattr(config, "chunk", None),
            "execute_steps": getattr(self.agent, "execute_steps", None),
            "env_kwargs": self.env_kwargs,
            "observation_keys": self.observation_keys,
        }

    def observation(self, element: Any) -> tuple[dict[str, np.ndarray], str]:
        """An openpi observation dict as our observation and instruction; :class:`ObservationError` if it cannot."""
        if not isinstance(element, dict):
            raise ObservationError(f"expected an observation dict, got {type(element).__name__}")
        missing = [k for k in self.observation_keys if k not in element]
        if missing:
            hint = ""
            if self.needs_state:
                hint = (
                    f" (a state checkpoint: openpi's {STATE_KEY} holds neither our privileged state nor the joint "
                    f"positions; send them as {MUGIL_STATE_KEY} and {MUGIL_PROPRIO_KEY})"
                )
            raise ObservationError(
                f"{self.agent.name}: the observation lacks {missing}{hint}; got keys {sorted(map(str, element))}"
            )
        prompt = element[PROMPT_KEY]
        if not isinstance(prompt, str):
            raise ObservationError(f"{PROMPT_KEY!r} must be a string, got {type(prompt).__name__}")
        obs: dict[str, np.ndarray] = {}
        for camera in self.cameras:
            try:
                frame = from_openpi_frame(element[CAMERA_OPENPI_KEYS[camera]], self.image_flip, self.camera_size)
            except (TypeError, ValueError) as e:
                raise ObservationError(f"{CAMERA_OPENPI_KEYS[camera]!r}: {e}") from e
            obs[C.CAMERA_KEYS[camera]] = frame
        for key, ours, dim in (
            (MUGIL_PROPRIO_KEY, C.OBS_PROPRIO, C.PROPRIO_DIM),
            (MUGIL_STATE_KEY, C.OBS_STATE, C.STATE_DIM),
        ):
            if key in element:
                value = np.array(element[key], np.float32)  # a copy: unpacked arrays are read-only
                if value.shape != (dim,):
                    raise ObservationError(f"{key!r} must have shape ({dim},), got {value.shape}")
                obs[ours] = value
        return obs, prompt

    def infer(self, element: Any) -> dict[str, Any]:
        """The agent's chunk for one openpi observation."""
        obs, prompt = self.observation(element)
        chunk = np.asarray(self.agent.predict_action_chunk(obs, prompt), np.float32)
        clipped = np.clip(chunk, -1.0, 1.0)
        if np.array_equal(clipped, chunk):
            return {"actions": chunk}
        return {"actions": clipped, "actions_unclipped_range": [float(chunk.min()), float(chunk.max())]}

    def reset(self) -> None:
        """Forget the agent's episode."""
        self.agent.reset()


class PolicyServer:
    """A running server (:func:`serve`): ``port``, ``url``, ``stop()``; also a context manager."""

    def __init__(self, policy: Any, host: str, port: int, metadata: dict[str, Any] | None = None):
        from websockets.sync.server import serve as ws_serve

        self.policy = policy
        self.metadata = dict(metadata if metadata is not None else getattr(policy, "metadata", None) or {})
        self._lock = threading.Lock()  # one inference at a time, whatever the number of clients
        self._server = ws_serve(self._handle, host, port, compression=None, max_size=None)
        self.host = host
        self.port = int(self._server.socket.getsockname()[1])
        self._thread = threading.Thread(
            target=self._server.serve_forever, name=f"policy-server-{self.port}", daemon=True
        )
        self._thread.start()

    @property
    def url(self) -> str:
        """The websocket address clients connect to."""
        return f"ws://{self.host}:{self.port}"

    def _handle(self, connection) -> None:
        from openpi_client import msgpack_numpy
        from websockets.exceptions import ConnectionClosed

        packer = msgpack_numpy.Packer()
        try:
            connection.send(packer.pack(self.metadata))
            while True:
                message = connection.recv()
                start = time.monotonic()
                try:
                    if isinstance(message, str):
                        raise ObservationError("expected a binary msgpack observation, got a text frame")
                    element = msgpack_numpy.unpackb(message)
                    with self._lock:
                        reply = self.policy.infer(element)
                    reply = {**reply, "server_timing": {"infer_ms": 1000 * (time.monotonic() - start)}}
                except ObservationError as e:  # a text frame: openpi's client raises it; the connection stays open
                    connection.send(f"observation error: {e}")
                    continue
                except Exception:  # openpi's convention: the traceback as text, then close
                    logger.exception("policy server: inference failed")
                    connection.send(traceback.format_exc())
                    connection.close(INTERNAL_ERROR, "Internal server error. Traceback in previous frame.")
                    return
                connection.send(packer.pack(reply))
        except ConnectionClosed:
            return

    def stop(self) -> None:
        """Close the connections and the listening socket; wait for the thread."""
        self._server.shutdown()
        self._thread.join(timeout=10)

    def wait(self) -> None:
        """Block until the server stops."""
        while self._thread.is_alive():
            self._thread.join(timeout=1.0)

    def __enter__(self) -> PolicyServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(
    agent: Any, host: str = "127.0.0.1", port: int = 8000, metadata: dict[str, Any] | None = None
) -> PolicyServer:
    """Serve ``agent`` on a background thread; ``port=0`` picks a free port (``server.port``).

    ``agent`` is one of ours (``predict_action_chunk``), served through :class:`AgentPolicy`, or an
    openpi-style policy (``infer(obs) -> dict``), served as it is. ``metadata`` replaces the default.
    """
    if callable(getattr(agent, "predict_action_chunk", None)):
        policy = AgentPolicy(agent)
    elif callable(getattr(agent, "infer", None)):
        policy = agent
    else:
        raise ValueError(f"expected an agent (predict_action_chunk) or a policy (infer), got {type(agent).__name__}")
    return PolicyServer(policy, host, port, metadata)


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m agents.serve", description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True, help="an MDT or MuGIL checkpoint (python -m agents.train)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (0.0.0.0: every interface)")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--seed", type=int, default=None, help="seed of the sampling noise (default: torch's global)")
    p.add_argument("--device", default=None, help="cpu | cuda (default cpu)")
    add_debug_option(p)
    args = p.parse_args(argv)
    from agents.checkpoint import load_agent

    logging.basicConfig(level=logging.INFO)
    agent = load_agent(args.checkpoint, seed=args.seed, device=args.device)
    server = serve(agent, args.host, args.port)
    print(f"serving {agent.name} ({args.checkpoint}) on {server.url}; metadata {server.metadata}", flush=True)
    try:
        server.wait()
    except KeyboardInterrupt:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "python -m agents.serve"))
