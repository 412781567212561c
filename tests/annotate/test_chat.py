"""The OpenAI-compatible generator against a chat-completions server on loopback (stdlib http.server)."""

import base64

import numpy as np
import pytest

from mugil_envs.annotate.chat import ChatGenerator, ChatReplyError, parse_reply
from mugil_envs.annotate.factory import make_generator
from mugil_envs.annotate.generator import SegmentRequest
from mugil_envs.annotate.keyframes import KeyframeParams, Kinematics
from mugil_envs.tasks.suites import get_task

TASK = get_task("LIBERO-Object", 0)


def request_with_frames(k: int = 3) -> SegmentRequest:
    t = 30
    q = np.cumsum(np.full((t, 7), 0.02), axis=0)
    ee = np.zeros((t, 3))
    ee[:, 2] = np.linspace(0.3, 0.1, t)
    closed = np.arange(t) >= 10
    kin = Kinematics.from_arrays(q, ee, closed)
    frames = np.random.default_rng(0).integers(0, 255, (k, 8, 8, 3), dtype=np.uint8)
    return SegmentRequest(TASK, np.array([9, 19, 29][:k]), kin, KeyframeParams(), frames)


def test_the_request_carries_the_coarse_instruction_segments_and_keyframe_images(chat_server):
    server = chat_server
    server.reply = '```json\n["reach the soup", "close the gripper on the soup", "carry it"]\n```'
    gen = ChatGenerator(server.url, "gpt-4o", api_key="test-key")
    assert gen.generate(request_with_frames()) == ["reach the soup", "close the gripper on the soup", "carry it"]
    (req,) = server.requests
    assert req["path"] == "/v1/chat/completions" and req["headers"]["Authorization"] == "Bearer test-key"
    body = req["body"]
    assert body["model"] == "gpt-4o" and body["messages"][0]["role"] == "system"
    text, *images = body["messages"][1]["content"]
    assert TASK.language in text["text"] and "Segment 2: steps 10-19, gripper closes at its start" in text["text"]
    assert len(images) == 3 and images[0]["image_url"]["url"].startswith("data:image/png;base64,")
    assert base64.b64decode(images[0]["image_url"]["url"].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_reply_with_the_wrong_number_of_instructions_is_refused(chat_server):
    server = chat_server
    server.reply = '["only one"]'
    with pytest.raises(ChatReplyError, match="3 non-empty strings"):
        make_generator("openai", url=server.url, model="m").generate(request_with_frames())


def test_http_errors_name_the_status(chat_server):
    server = chat_server
    server.status = 500
    with pytest.raises(ChatReplyError, match="kept failing after 1 retries.*500"):
        ChatGenerator(server.url, "m", retries=1, backoff=0.0).generate(request_with_frames())
    assert len(server.requests) == 2
    server.status = 400  # a client error is not retried
    with pytest.raises(ChatReplyError, match="HTTP 400"):
        ChatGenerator(server.url, "m", retries=3, backoff=0.0).generate(request_with_frames())
    assert len(server.requests) == 3


def test_transient_failures_are_retried(chat_server):
    server = chat_server
    server.reply = '["reach", "grasp", "lift"]'
    server.status = [503, 429, 200]
    assert ChatGenerator(server.url, "m", backoff=0.0).generate(request_with_frames()) == ["reach", "grasp", "lift"]
    assert len(server.requests) == 3
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ChatReplyError, match="could not be reached after 2 retries"):
        ChatGenerator(f"http://127.0.0.1:{port}/v1", "m", retries=2, backoff=0.0).generate(request_with_frames())


def test_reply_parsing_and_url_validation():
    assert parse_reply({"choices": [{"message": {"content": '[" a "]'}}]}, 1) == ["a"]
    with pytest.raises(ChatReplyError, match="choices"):
        parse_reply({"error": "x"}, 1)
    with pytest.raises(ChatReplyError, match="JSON list"):
        parse_reply({"choices": [{"message": {"content": "reach, grasp"}}]}, 2)
    with pytest.raises(ValueError, match="http"):
        ChatGenerator("127.0.0.1:8000", "m")
