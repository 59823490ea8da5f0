"""One chat-completions request to an OpenAI-compatible endpoint, for the plug-ins that talk to one (the LLM
parser, :mod:`nsman.models.llm_parser`; the set-of-marks VLM grounder, :mod:`nsman.models.set_of_marks`).

``urllib`` only (no client package); the key, when one is needed, is read from the environment variable
named by ``api_key_env`` and never from a config. Every failure (HTTP status with the server's message,
timeout, unreachable host, a reply that is not JSON or has no message) is an :class:`EndpointError` whose
message names the endpoint and what went wrong.
"""

from __future__ import annotations

import http.client
import json
import os
import urllib.error
import urllib.request
from collections.abc import Mapping
from typing import Any

SNIP = 120  # characters of a bad reply quoted in an error message


class EndpointError(Exception):
    """The endpoint gave no usable reply (HTTP status, timeout, unreachable, not JSON); the message says which."""


def snip(text: str) -> str:
    text = " ".join(str(text).split())
    return repr(text if len(text) <= SNIP else text[:SNIP] + "...")


def http_detail(e: urllib.error.HTTPError) -> str:
    try:
        body = e.read().decode("utf-8", "replace")
    except Exception:  # noqa: BLE001 - the status alone still says what happened
        return str(e.reason)
    try:
        return snip(json.loads(body)["error"]["message"])
    except (ValueError, KeyError, TypeError):
        return snip(body) if body.strip() else str(e.reason)


def chat_completion(url: str, body: Mapping[str, Any], *, timeout: float = 60.0,
                    api_key_env: str | None = "OPENAI_API_KEY", what: str = "endpoint") -> str:
    """The assistant message of one chat-completions request; EndpointError naming any failure."""
    headers = {"Content-Type": "application/json", "Accept": "application/json"}
    key = os.environ.get(api_key_env) if api_key_env else None
    if key:
        headers["Authorization"] = f"Bearer {key}"
    req = urllib.request.Request(url, data=json.dumps(body).encode("utf-8"), headers=headers, method="POST")
    where = f"{what} {url}"
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            raw = resp.read()
    except urllib.error.HTTPError as e:
        hint = f" (no API key: ${api_key_env} is not set)" if e.code in (401, 403) and api_key_env and not key else ""
        raise EndpointError(f"{where} answered HTTP {e.code}: {http_detail(e)}{hint}") from None
    except urllib.error.URLError as e:
        if isinstance(e.reason, TimeoutError):
            raise EndpointError(f"{where} did not answer within {timeout:g} s") from None
        raise EndpointError(f"cannot reach {where}: {e.reason}") from None
    except TimeoutError:
        raise EndpointError(f"{where} did not answer within {timeout:g} s") from None
    except (OSError, http.client.HTTPException) as e:
        raise EndpointError(f"{where} failed: {type(e).__name__}: {e}") from None
    try:
        reply = json.loads(raw.decode("utf-8"))
        content = reply["choices"][0]["message"]["content"]
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise EndpointError(f"{where} sent a reply that is not JSON: {snip(raw.decode('utf-8', 'replace'))}") from None
    except (KeyError, IndexError, TypeError):
        raise EndpointError(f"{where} sent no choices[0].message.content: {snip(raw.decode('utf-8', 'replace'))}") from None
    if isinstance(content, list):  # content parts
        content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
    if not isinstance(content, str):
        raise EndpointError(f"{where} sent a message content that is not text: {snip(json.dumps(content))}")
    return content


__all__ = ["SNIP", "EndpointError", "chat_completion", "http_detail", "snip"]
