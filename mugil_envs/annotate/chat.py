"""Instruction generation through an OpenAI-compatible chat endpoint (the paper used GPT-4o).

The request follows the paper: the coarse instruction, the keyframes (agentview PNGs as data
URLs) and a text prompt, plus the gripper events and end-effector motion of each segment. The
reply must be a JSON list with one instruction per segment. Requests go through ``requests``
with urllib3's retry policy: a refused connection, HTTP 429 and 5xx replies are retried with
exponential backoff (honouring ``Retry-After``), :data:`RETRIES` times; any server speaking
``POST {url}/chat/completions`` works (OpenAI, vLLM, llama.cpp, Ollama's OpenAI API).
"""

from __future__ import annotations

import base64
import json
import os
import re

from mugil_envs.annotate.generator import SegmentRequest
from mugil_envs.annotate.images import png_bytes

__all__ = ["PROMPT", "RETRIES", "ChatGenerator", "ChatReplyError", "build_messages", "parse_reply"]

RETRIES = 4
"""Retries of a request that failed to connect or got HTTP 429 / 5xx (backoff 0.5, 1, 2, 4 s)."""

PROMPT = (
    "You annotate robot manipulation demonstrations with fine-grained language. A demonstration of the task "
    "below was cut at keyframes into consecutive segments. For every segment write one short imperative "
    "instruction that states the local objective of that segment, in the style of 'move the gripper towards the "
    "black bowl', 'close the gripper to pick up the black bowl', 'move the black bowl above the plate', 'open the "
    "gripper to place the black bowl on the plate'. Give consecutive segments the same instruction when they "
    "serve one subtask. Answer with a JSON list of strings only, exactly one string per segment, in order."
)
"""The system prompt."""


class ChatReplyError(ValueError):
    """The endpoint answered, but not with one instruction per segment."""


def build_messages(request: SegmentRequest) -> list[dict]:
    """The chat messages for ``request``: the prompt, then the task, segments and keyframe images."""
    lines = [f"Task: {request.task.language}", f"Segments: {request.num_segments}"]
    for j in range(request.num_segments):
        e = request.events(j)
        gripper = (
            "closes at its start"
            if e["gripper_event"] == "closes"
            else (
                "opens at its start" if e["gripper_event"] == "opens" else ("closed" if e["closed_at_end"] else "open")
            )
        )
        dx, dy, dz = (100 * e["ee_delta"]).round(1)
        lines.append(
            f"Segment {j + 1}: steps {e['start']}-{e['end']}, gripper {gripper}, "
            f"end effector moves dx={dx} dy={dy} dz={dz} cm; keyframe image {j + 1} shows its last step."
        )
    content: list[dict] = [{"type": "text", "text": "\n".join(lines)}]
    if request.frames is not None:
        for frame in request.frames:
            url = "data:image/png;base64," + base64.b64encode(png_bytes(frame)).decode()
            content.append({"type": "image_url", "image_url": {"url": url}})
    return [{"role": "system", "content": PROMPT}, {"role": "user", "content": content}]


def parse_reply(reply: dict, num_segments: int) -> list[str]:
    """The instructions in a chat-completions reply (a JSON list, optionally in a code fence)."""
    try:
        text = reply["choices"][0]["message"]["content"]
    except (KeyError, IndexError, TypeError) as error:
        raise ChatReplyError(
            f"expected a chat-completions reply with choices[0].message.content, got {reply!r}"
        ) from error
    fenced = re.search(r"```(?:json)?\s*(.*?)```", text, re.S)
    try:
        instructions = json.loads(fenced.group(1) if fenced else text)
    except json.JSONDecodeError as error:
        raise ChatReplyError(f"expected a JSON list of {num_segments} strings, got {text!r}") from error
    if (
        not isinstance(instructions, list)
        or len(instructions) != num_segments
        or not all(isinstance(s, str) and s.strip() for s in instructions)
    ):
        raise ChatReplyError(f"expected a JSON list of {num_segments} non-empty strings, got {instructions!r}")
    return [s.strip() for s in instructions]


class ChatGenerator:
    """Fine instructions from an OpenAI-compatible chat-completions endpoint.

    Args:
        url: the API base, e.g. ``https://api.openai.com/v1`` or ``http://127.0.0.1:8000/v1``.
        model: the model name, e.g. ``gpt-4o``.
        api_key: bearer token; default: the ``OPENAI_API_KEY`` environment variable, if set.
        timeout: seconds per request.
        temperature: sampling temperature (0: as deterministic as the server allows).
        retries: retries of a transient failure (refused connection, HTTP 429 or 5xx).
        backoff: the first retry's wait in seconds; each next one waits twice as long.
    """

    name = "openai"
    uses_frames = True

    def __init__(
        self,
        url: str,
        model: str,
        api_key: str | None = None,
        timeout: float = 120.0,
        temperature: float = 0.0,
        retries: int = RETRIES,
        backoff: float = 0.5,
    ):
        if not url.startswith(("http://", "https://")):
            raise ValueError(f"url must be an http(s) API base such as http://127.0.0.1:8000/v1, got {url!r}")
        self.url = url.rstrip("/") + "/chat/completions"
        self.model = model
        self.api_key = api_key if api_key is not None else os.environ.get("OPENAI_API_KEY")
        self.timeout = timeout
        self.temperature = temperature
        self.retries = retries
        self.session = _session(retries, backoff)

    def generate(self, request: SegmentRequest) -> list[str]:
        """One instruction per segment of ``request``, from the endpoint."""
        body = {"model": self.model, "temperature": self.temperature, "messages": build_messages(request)}
        headers = {"Content-Type": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        import requests

        try:
            response = self.session.post(
                self.url, data=json.dumps(body).encode(), headers=headers, timeout=self.timeout
            )
        except requests.exceptions.RetryError as error:  # still 429 / 5xx after every retry
            raise ChatReplyError(f"{self.url} kept failing after {self.retries} retries: {error}") from error
        except requests.exceptions.ConnectionError as error:
            raise ChatReplyError(f"{self.url} could not be reached after {self.retries} retries: {error}") from error
        if response.status_code >= 400:
            raise ChatReplyError(f"{self.url} answered HTTP {response.status_code}: {response.text[:500]}")
        try:
            reply = response.json()
        except ValueError as error:
            raise ChatReplyError(f"{self.url} did not answer with JSON: {error}") from error
        return parse_reply(reply, request.num_segments)


def _session(retries: int, backoff: float):
    """A ``requests`` session whose POSTs are retried on refused connections and HTTP 429 / 5xx."""
    import requests
    from requests.adapters import HTTPAdapter
    from urllib3.util.retry import Retry

    if not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an int >= 0, got {retries!r}")
    policy = Retry(
        total=retries,
        connect=retries,
        read=0,
        status=retries,
        backoff_factor=backoff,
        status_forcelist=(429, 500, 502, 503, 504),
        allowed_methods=None,
        respect_retry_after_header=True,
        raise_on_status=True,
    )
    session = requests.Session()
    session.mount("http://", HTTPAdapter(max_retries=policy))
    session.mount("https://", HTTPAdapter(max_retries=policy))
    return session
