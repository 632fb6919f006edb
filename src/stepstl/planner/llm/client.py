"""The chat endpoint: configuration and a thin client over any OpenAI-compatible server.

Works with OpenAI itself and with local servers that speak ``POST /v1/chat/completions``
(vLLM, Ollama, llama.cpp's ``llama-server``, LM Studio); for those ``api_key`` may be any
non-empty string such as ``"none"``.

The API key lives only in :class:`LLMConfig` (never in its repr) and in the ``openai`` client;
it is never logged, cached or put in an error message. ``openai`` is imported lazily, on the
first call that needs it.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal, Protocol, runtime_checkable

from stepstl.errors import LLMError, one_of, require_package
from stepstl.textio import redact

log = logging.getLogger(__name__)

#: The public OpenAI endpoint, used when an API key is set and no base URL is.
OPENAI_BASE_URL = "https://api.openai.com/v1"

#: Environment variables read by :meth:`LLMConfig.resolve` (explicit arguments win).
ENV_BASE_URL = "OPENAI_BASE_URL"
ENV_API_KEY = "OPENAI_API_KEY"
ENV_MODEL = "STEPSTL_LLM_MODEL"

Structured = Literal["json_schema", "json_object", "none"]
STRUCTURED_MODES = ("json_schema", "json_object", "none")
IMAGE_DETAILS = ("auto", "low", "high")


@dataclass(frozen=True)
class LLMConfig:
    """How to reach the model and how to ask it.

    Attributes:
        model: model name as the server knows it (``gpt-4o``, ``Qwen/Qwen2.5-VL-7B-Instruct``,
            ``llama3.2-vision``); env ``STEPSTL_LLM_MODEL``.
        base_url: the server's OpenAI-compatible root, ending in ``/v1``; env
            ``OPENAI_BASE_URL``; the public OpenAI endpoint when only a key is set.
        api_key: the bearer token; env ``OPENAI_API_KEY``; any string (``"none"``) for local
            servers. Never shown in reprs, logs, caches or errors.
        temperature: sampling temperature (0: as deterministic as the server allows).
        seed: sampling seed, sent when given (servers that support it are then reproducible).
        timeout_s: seconds one HTTP attempt may take in all (connecting, waiting and reading
            the body: a server that trickles bytes is cut off too); each retry gets its own.
        max_retries: retries of one request on connection errors, timeouts, 408/409/429 and
            5xx, with exponential backoff that honours ``Retry-After`` (the ``openai`` client's).
        max_rounds: planning rounds in total, the first answer included: a reply that fails
            parsing or validation is sent back with its issues until this many were tried.
        image_detail: ``"auto"``, ``"low"`` or ``"high"`` for the scene image, or None to omit
            the field (some local servers reject it).
        structured: ``"json_schema"`` (the reply is constrained by the task-spec JSON Schema),
            ``"json_object"`` (any JSON object; the schema goes into the prompt) or ``"none"``
            (plain text, the schema goes into the prompt) for servers without schema support.
        max_tokens: cap on the reply length, or None for the server's default.
    """

    model: str | None = None
    base_url: str | None = None
    api_key: str | None = field(default=None, repr=False)
    temperature: float = 0.0
    seed: int | None = None
    timeout_s: float = 60.0
    max_retries: int = 2
    max_rounds: int = 3
    image_detail: str | None = "auto"
    structured: Structured = "json_schema"
    max_tokens: int | None = None

    def __post_init__(self) -> None:
        if self.structured not in STRUCTURED_MODES:
            raise LLMError(
                f"LLMConfig.structured must be one of {one_of(STRUCTURED_MODES)}, got "
                f"{self.structured!r}; use 'json_object' or 'none' for servers without JSON "
                "Schema support"
            )
        if self.image_detail is not None and self.image_detail not in IMAGE_DETAILS:
            raise LLMError(
                f"LLMConfig.image_detail must be one of {one_of(IMAGE_DETAILS)} or None, got "
                f"{self.image_detail!r}"
            )
        if not isinstance(self.max_rounds, int) or self.max_rounds < 1:
            raise LLMError(f"LLMConfig.max_rounds must be an integer >= 1, got {self.max_rounds!r}")
        if not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise LLMError(
                f"LLMConfig.max_retries must be an integer >= 0, got {self.max_retries!r}"
            )
        if not self.timeout_s > 0:
            raise LLMError(f"LLMConfig.timeout_s must be > 0 seconds, got {self.timeout_s!r}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def with_overrides(self, **overrides: Any) -> LLMConfig:
        """A copy with ``overrides`` applied (unknown names are rejected)."""
        unknown = sorted(set(overrides) - set(self.field_names()))
        if unknown:
            raise LLMError(
                f"unknown LLM option(s) {', '.join(map(repr, unknown))}; expected some of "
                f"{one_of(self.field_names())}"
            )
        return replace(self, **overrides)

    def resolve(self, env: Mapping[str, str] | None = None, *, endpoint: bool = True) -> LLMConfig:
        """Fill ``model``, ``base_url`` and ``api_key`` from ``env`` where not set explicitly.

        Args:
            env: the environment (default ``os.environ``).
            endpoint: whether ``base_url`` and ``api_key`` are needed (False when every reply
                comes from a replay cache).

        Raises:
            LLMError: no model, or no endpoint credentials, naming the variable to set.
        """
        env = os.environ if env is None else env
        model = self.model or env.get(ENV_MODEL) or None
        base_url = self.base_url or env.get(ENV_BASE_URL) or None
        api_key = self.api_key or env.get(ENV_API_KEY) or None
        if not model:
            raise LLMError(
                f"no model set for the LLM planner; pass model=... or set {ENV_MODEL} "
                "(e.g. gpt-4o, or the model name your vLLM/Ollama/llama.cpp server serves)"
            )
        if endpoint:
            if base_url is None and api_key is None:
                raise LLMError(
                    f"no endpoint for the LLM planner: set {ENV_BASE_URL} to your server "
                    f"(e.g. http://localhost:8000/v1 for vLLM) and {ENV_API_KEY} (any string "
                    "such as 'none' for local servers), or pass base_url=... and api_key=..."
                )
            if api_key is None:
                raise LLMError(
                    f"no API key for the LLM endpoint {base_url}; set {ENV_API_KEY} or pass "
                    "api_key=... (local servers such as vLLM, Ollama and llama.cpp accept any "
                    "string, e.g. 'none')"
                )
            if base_url is None:
                base_url = OPENAI_BASE_URL
        return replace(self, model=model, base_url=base_url, api_key=api_key)

    def describe(self) -> dict[str, Any]:
        """The settings without the key, for logs and reports."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "api_key"}
        out["api_key"] = None if self.api_key is None else "(set)"
        return out


@runtime_checkable
class ChatClient(Protocol):
    """One chat-completions call: ``messages`` in, the reply's text out.

    Implementations raise :class:`~stepstl.errors.LLMError` on transport failures.
    """

    def complete(
        self, messages: Sequence[Mapping[str, Any]], *, response_format: Mapping[str, Any] | None
    ) -> str: ...


class OpenAIChatClient:
    """:class:`ChatClient` over the ``openai`` SDK's ``chat.completions.create``.

    Retries (connection errors, timeouts, 429 with ``Retry-After``, 5xx) are the SDK's own,
    ``config.max_retries`` of them with exponential backoff.
    """

    def __init__(self, config: LLMConfig) -> None:
        self.config = config.resolve()
        self._client: Any | None = None
        self._openai: Any | None = None

    def __repr__(self) -> str:
        return f"OpenAIChatClient(model={self.config.model!r}, base_url={self.config.base_url!r})"

    def _sdk(self) -> Any:
        if self._client is None:
            openai = require_package("openai", extra="llm", purpose="the LLM planner")
            self._openai = openai
            self._client = openai.OpenAI(
                base_url=self.config.base_url,
                api_key=self.config.api_key,
                timeout=self.config.timeout_s,
                max_retries=self.config.max_retries,
                http_client=_deadline_http_client(openai, self.config.timeout_s),
            )
        return self._client

    def close(self) -> None:
        """Close the HTTP connections (the client reopens them on the next call)."""
        if self._client is not None:
            self._client.close()
            self._client = None

    def complete(
        self, messages: Sequence[Mapping[str, Any]], *, response_format: Mapping[str, Any] | None
    ) -> str:
        cfg = self.config
        kwargs: dict[str, Any] = {
            "model": cfg.model, "messages": list(messages), "temperature": cfg.temperature,
        }
        if cfg.seed is not None:
            kwargs["seed"] = cfg.seed
        if cfg.max_tokens is not None:
            kwargs["max_tokens"] = cfg.max_tokens
        if response_format is not None:
            kwargs["response_format"] = dict(response_format)
        client = self._sdk()
        log.debug("chat request to %s (model %s, %d messages)", cfg.base_url, cfg.model,
                  len(messages))
        try:
            completion = client.chat.completions.create(**kwargs)
        except self._openai.OpenAIError as exc:
            raise self._error(exc) from None
        except json.JSONDecodeError as exc:  # the SDK parses the body without wrapping this
            raise LLMError(
                f"the chat endpoint {cfg.base_url} (model {cfg.model!r}) answered with a body "
                f"that is not JSON ({exc.msg}); check that base_url points at an "
                "OpenAI-compatible server (it usually ends in /v1)"
            ) from None
        try:
            choice = completion.choices[0]
            content = choice.message.content
        except (AttributeError, IndexError, TypeError) as exc:
            raise LLMError(
                f"the chat endpoint {cfg.base_url} returned a reply without choices[0].message "
                f"({type(exc).__name__}); check that it speaks the OpenAI chat-completions "
                "protocol"
            ) from None
        if content is None:
            refusal = getattr(choice.message, "refusal", None)
            content = ""
            if refusal:
                log.debug("the model refused: %s", self._scrub(str(refusal))[:300])
        elif not isinstance(content, str):
            # Some servers send the JSON object itself instead of its text; its text then goes
            # through the same parsing and validation (a number or list is refused there and
            # goes back to the model).
            log.debug("the reply's content is a %s, not a string", type(content).__name__)
            try:
                content = json.dumps(content)
            except (TypeError, ValueError, RecursionError):
                content = repr(content)[:10_000]
        if getattr(choice, "finish_reason", None) == "length":
            log.debug("the reply was cut off at the token limit")
        return content

    def _error(self, exc: Exception) -> LLMError:
        """An actionable :class:`LLMError` for an SDK exception (key scrubbed)."""
        openai = self._openai
        cfg = self.config
        where = f"the chat endpoint {cfg.base_url} (model {cfg.model!r})"
        tries = f"after {cfg.max_retries} retr{'y' if cfg.max_retries == 1 else 'ies'}"
        detail = self._scrub(str(exc))[:300]
        if isinstance(exc, openai.APITimeoutError):
            msg = (f"{where} did not answer within {cfg.timeout_s:g} s {tries}; check that the "
                   "server is up and the model loaded, or raise timeout_s")
        elif isinstance(exc, openai.APIConnectionError):
            msg = (f"could not connect to {where} {tries}: {detail}; check base_url "
                   f"(or {ENV_BASE_URL}) and that the server is running")
        elif isinstance(exc, openai.RateLimitError):
            msg = (f"{where} kept answering HTTP 429 (rate limited) {tries}; wait and retry, "
                   "lower the request rate, or raise max_retries")
        elif isinstance(exc, openai.AuthenticationError):
            msg = (f"{where} rejected the API key (HTTP 401); check {ENV_API_KEY} or "
                   "api_key=...")
        elif isinstance(exc, openai.PermissionDeniedError):
            msg = f"{where} refused the request (HTTP 403): {detail}; check the key's permissions"
        elif isinstance(exc, openai.NotFoundError):
            msg = (f"{where} answered HTTP 404: {detail}; check that base_url ends in /v1 and "
                   "that the server serves this model")
        elif isinstance(exc, (openai.BadRequestError, openai.UnprocessableEntityError)):
            msg = (f"{where} rejected the request (HTTP {exc.status_code}): {detail}; if the "
                   "server lacks JSON Schema output, set structured='json_object' or 'none'; "
                   "if it lacks images, send no image or set image_detail=None")
        elif isinstance(exc, openai.APIStatusError):
            msg = (f"{where} failed with HTTP {exc.status_code} {tries}: {detail}; check the "
                   "server's log")
        elif isinstance(exc, openai.APIResponseValidationError):
            msg = (f"{where} returned a response that is not an OpenAI chat completion: "
                   f"{detail}; check that it speaks the chat-completions protocol")
        else:
            msg = (f"calling {where} failed ({type(exc).__name__}): {detail}")
        return LLMError(msg)

    def _scrub(self, text: str) -> str:
        return redact(text, (self.config.api_key or "",))


def _deadline_http_client(openai: Any, seconds: float) -> Any:
    """The SDK's default HTTP client, with a total deadline of ``seconds`` per attempt.

    The SDK's ``timeout`` bounds each read, so a server that trickles a byte now and then
    could hold one request for ever; this transport also stops an attempt (as a read timeout,
    which the SDK retries like any other) once ``seconds`` have passed since it was sent,
    checked between the body's chunks. ``None`` (the SDK's own client) if the SDK's HTTP
    library does not look like httpx.
    """
    import importlib
    import time

    default = getattr(openai, "DefaultHttpxClient", None)
    base = next((c for c in getattr(default, "__mro__", ())[1:] if c.__name__ == "Client"), None)
    if base is None:
        return None
    http = importlib.import_module(base.__module__.split(".")[0])
    if not all(hasattr(http, n) for n in ("HTTPTransport", "BaseTransport", "SyncByteStream",
                                          "ReadTimeout")):
        return None

    class DeadlineStream(http.SyncByteStream):
        def __init__(self, inner: Any, deadline: float, request: Any) -> None:
            self.inner, self.deadline, self.request = inner, deadline, request

        def __iter__(self):
            for chunk in self.inner:
                if time.monotonic() > self.deadline:
                    raise http.ReadTimeout(f"the response took longer than {seconds:g} s in "
                                           "total", request=self.request)
                yield chunk

        def close(self) -> None:
            self.inner.close()

    class DeadlineTransport(http.BaseTransport):
        def __init__(self) -> None:
            self.inner = http.HTTPTransport()

        def handle_request(self, request: Any) -> Any:
            deadline = time.monotonic() + seconds
            response = self.inner.handle_request(request)
            response.stream = DeadlineStream(response.stream, deadline, request)
            return response

        def close(self) -> None:
            self.inner.close()

    return default(transport=DeadlineTransport())
