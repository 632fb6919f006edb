"""``LLMPlanner``: System 2 as a (vision-)language model behind an OpenAI-compatible endpoint.

One planning call is a short exchange: the developer prompt (catalog, convention, ruleset) and
the user payload (instruction, scene, image, recall context) go out; the reply is parsed
(code fences stripped), checked against the task-spec schema and validated against the catalog
and scene (:func:`stepstl.spec.validate`, the seed's static task-spec checks). A failing reply
goes back to the model as an assistant message followed by a user message listing every issue,
for at most ``config.max_rounds`` rounds in all; then :class:`~stepstl.errors.PlannerError`.
Every call goes through a :class:`~stepstl.planner.llm.cache.ChatCache`, so an exchange can be
recorded once and replayed offline.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Self

from stepstl.errors import LLMError, PlannerError
from stepstl.planner.base import PlanRequest
from stepstl.planner.llm.cache import ChatCache, canonical_messages, request_payload
from stepstl.planner.llm.client import ChatClient, LLMConfig, OpenAIChatClient
from stepstl.planner.llm.prompt import (
    image_data_url,
    parse_json_reply,
    recall_prompt,
    repair_prompt,
    response_format,
    spec_schema,
    system_prompt,
    user_content,
    user_prompt,
)
from stepstl.spec import Issue, TaskSpec, format_issues, validate
from stepstl.textio import redact

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Round:
    """One request and its reply.

    Attributes:
        index: 1-based round number.
        messages: the messages sent (inline images replaced by their SHA-256 digest).
        reply: the reply's text.
        cached: the reply came from the cache, not the endpoint.
        issues: why the reply was rejected (empty: accepted).
    """

    index: int
    messages: tuple[Mapping[str, Any], ...]
    reply: str
    cached: bool
    issues: tuple[Issue, ...]


@dataclass(frozen=True)
class Exchange:
    """Every round of one call, for debugging (``LLMPlanner.last_exchange``).

    Attributes:
        rounds: the rounds so far, oldest first.
        spec: the accepted value (the task spec), or None when no reply was accepted.
    """

    rounds: tuple[Round, ...]
    spec: Any | None

    @property
    def ok(self) -> bool:
        return self.spec is not None

    def transcript(self) -> str:
        """The rounds as readable text: the last request's messages and every reply."""
        if not self.rounds:
            return "(no rounds)"
        lines: list[str] = []
        for msg in self.rounds[-1].messages:
            content = msg.get("content")
            if isinstance(content, list):
                content = "\n".join(
                    p.get("text", "") if p.get("type") == "text"
                    else f"[image {p.get('image_url', {}).get('url', '')}]" for p in content
                )
            lines.append(f"--- {msg.get('role')} ---\n{content}")
        for r in self.rounds:
            verdict = "accepted" if not r.issues else format_issues(r.issues)
            lines.append(f"=== round {r.index}{' (cached)' if r.cached else ''}: {verdict}")
        return "\n".join(lines)


class LLMPlanner:
    """System 2 over any OpenAI-compatible chat endpoint (OpenAI, vLLM, Ollama, llama.cpp).

    Args:
        config: the endpoint and sampling settings (default: all from the environment).
        cache: a :class:`ChatCache`, a directory (mode ``"auto"``) or None (no cache).
        client: the :class:`ChatClient` to call (default: the ``openai`` SDK, created on the
            first call that needs it).
        env: environment to resolve ``model``/``base_url``/``api_key`` from (default
            ``os.environ``).
        **overrides: :class:`LLMConfig` fields that replace those of ``config``.

    Raises:
        LLMError: no model, or no endpoint (unless every reply comes from a replay cache).
    """

    name = "llm"

    def __init__(self, config: LLMConfig | None = None, *,
                 cache: ChatCache | str | os.PathLike[str] | None = None,
                 client: ChatClient | None = None, env: Mapping[str, str] | None = None,
                 **overrides: Any) -> None:
        if config is not None and not isinstance(config, LLMConfig):
            raise LLMError(f"config must be an LLMConfig, got {type(config).__name__}")
        if cache is None:
            cache = ChatCache(None, "off")
        elif not isinstance(cache, ChatCache):
            cache = ChatCache(cache, "auto")
        self.cache = cache
        replay_only = cache.mode == "replay"
        self.config = (config or LLMConfig()).with_overrides(**overrides).resolve(
            env, endpoint=client is None and not replay_only
        )
        self._client = client
        #: The rounds of the latest :meth:`plan` call (also kept when it raised).
        self.last_exchange: Exchange | None = None

    def __repr__(self) -> str:
        return (f"LLMPlanner(model={self.config.model!r}, base_url={self.config.base_url!r}, "
                f"cache={self.cache!r})")

    @property
    def client(self) -> ChatClient:
        if self._client is None:
            self._client = OpenAIChatClient(self.config)
        return self._client

    def close(self) -> None:
        """Close the endpoint's HTTP connections."""
        close = getattr(self._client, "close", None)
        if callable(close):
            close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- calls ----------------------------------------------------------------------------
    def chat(self, messages: Sequence[Mapping[str, Any]],
             response_format: Mapping[str, Any] | None) -> tuple[str, bool]:
        """One chat call through the cache: ``(reply, came_from_cache)``."""
        cfg = self.config
        payload = request_payload(model=cfg.model, messages=messages,
                                  response_format=response_format,
                                  temperature=cfg.temperature, seed=cfg.seed)
        reply, hit = self.cache.fetch(
            payload, lambda: self.redact(self.client.complete(messages,
                                                              response_format=response_format))
        )
        # Also redacted on the way out of the cache: an entry recorded before redaction
        # existed must not bring a key back into the exchange.
        return self.redact(reply), hit

    def redact(self, text: Any) -> Any:
        """``text`` without the configured API key or anything shaped like a bearer token
        (a reply that echoes the key must not carry it into issues, transcripts, errors or
        the cache). Non-text values pass unchanged."""
        return redact(text, (self.config.api_key or "",)) if isinstance(text, str) else text

    def converse(self, messages: list[dict[str, Any]], response_format: Mapping[str, Any] | None,
                 check: Callable[[str], tuple[Any, list[Issue]]], *, what: str,
                 record: Callable[[Exchange], None] | None = None) -> tuple[Any, Exchange]:
        """Ask, check the reply with ``check(reply) -> (value, issues)``, send issues back.

        Args:
            messages: the first round's messages.
            response_format: the ``response_format`` of every round.
            check: parses and validates one reply.
            what: what is asked for, for the error message.
            record: called with the exchange so far after every round (and before raising).

        Returns:
            ``(value, exchange)`` for the first reply without issues.

        Raises:
            PlannerError: every one of ``config.max_rounds`` replies had issues.
            LLMError: the endpoint failed, or replay mode missed.
        """
        rounds: list[Round] = []
        max_rounds = self.config.max_rounds
        issues: list[Issue] = []
        for index in range(1, max_rounds + 1):
            reply, cached = self.chat(messages, response_format)
            value, issues = check(reply)
            rounds.append(Round(index, tuple(canonical_messages(messages)), reply, cached,
                                tuple(issues)))
            exchange = Exchange(tuple(rounds), None if issues else value)
            if record is not None:
                record(exchange)
            if not issues:
                return value, exchange
            log.debug("round %d of %d: %d issue(s) in the reply", index, max_rounds, len(issues))
            messages = messages + [
                {"role": "assistant", "content": reply or "(empty reply)"},
                {"role": "user", "content": repair_prompt(issues, round=index,
                                                          max_rounds=max_rounds)},
            ]
        raise PlannerError(self.redact(
            f"the LLM planner (model {self.config.model!r}) gave no valid {what} in "
            f"{max_rounds} round{'s' if max_rounds != 1 else ''}; the last reply had these "
            f"issues:\n{format_issues(issues)}\nhint: raise max_rounds, use a stronger model, "
            "or inspect the exchange's transcript() (planner.last_exchange)"
        ))

    # --- planning -------------------------------------------------------------------------
    def messages(self, request: PlanRequest) -> list[dict[str, Any]]:
        """The first round's messages for ``request`` (system, then user)."""
        cfg = self.config
        has_image = request.image is not None
        text = user_prompt(request.instruction, request.scene, has_image=has_image)
        if request.recall is not None:
            text += recall_prompt(request.recall)
        url = image_data_url(request.image) if has_image else None
        return [
            {"role": "system", "content": system_prompt(request.catalog, request.scene,
                                                        structured=cfg.structured)},
            {"role": "user", "content": user_content(text, url, cfg.image_detail)},
        ]

    def response_format(self, request: PlanRequest) -> dict[str, Any] | None:
        """The ``response_format`` sent with ``request`` (per ``config.structured``)."""
        return response_format(self.config.structured, spec_schema(request.catalog, request.scene))

    def plan(self, request: PlanRequest) -> TaskSpec:
        """A validated task spec for ``request`` (see :class:`~stepstl.planner.Planner`).

        Raises:
            PlannerError: no reply validated within ``config.max_rounds`` rounds; the message
                lists the last reply's issues.
            LLMError: the endpoint failed (after its retries), or replay mode missed.
        """
        if not isinstance(request, PlanRequest):
            raise PlannerError(f"plan() takes a PlanRequest, got {type(request).__name__}")
        self.last_exchange = None

        def check(reply: str) -> tuple[TaskSpec | None, list[Issue]]:
            return self.check_reply(reply, request)

        def record(exchange: Exchange) -> None:
            self.last_exchange = exchange

        spec, _ = self.converse(self.messages(request), self.response_format(request), check,
                                what="task specification", record=record)
        return spec

    def check_reply(self, reply: str, request: PlanRequest) -> tuple[TaskSpec | None, list[Issue]]:
        """Parse and validate one reply: ``(spec, [])`` or ``(None, issues)``."""
        value, issue = parse_json_reply(reply)
        if issue is not None:
            return None, [issue]
        if isinstance(value, dict):
            # The instruction is the user's, verbatim; a paraphrase costs no repair round.
            if value.get("instruction") != request.instruction:
                log.debug("replacing the reply's instruction with the request's verbatim text")
            value = {**value, "instruction": request.instruction}
        issues = validate(value, request.catalog, request.scene)
        if issues:
            return None, issues
        return TaskSpec.model_validate(value), []

