"""Record/replay of chat calls: one JSON file per request, keyed by its canonical content.

The key is the SHA-256 of the canonical JSON (sorted keys, no whitespace) of the model, the
messages with every inline image replaced by the SHA-256 of its bytes, the response format,
the temperature and the seed. Neither the key nor the files hold the endpoint's API key or the
images themselves. Files are written atomically (a temporary file, then ``os.replace``) and an
existing entry with a different reply is never overwritten silently.

Modes:

- ``"off"``: never read or write; every request goes to the endpoint.
- ``"record"``: always call the endpoint and store the reply.
- ``"replay"``: never call; a request without an entry raises :class:`~stepstl.errors.LLMError`.
- ``"auto"``: reuse an entry when there is one, else call and store.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from stepstl.errors import LLMError, one_of
from stepstl.textio import loads_json, read_text, redact

log = logging.getLogger(__name__)

CacheMode = Literal["off", "record", "replay", "auto"]
CACHE_MODES = ("off", "record", "replay", "auto")
_FORMAT = 1


def image_digest(url: str) -> str:
    """``sha256:<hex>`` of a ``data:`` URL's decoded bytes (of the URL text otherwise)."""
    if url.startswith("data:") and ";base64," in url:
        try:
            raw = base64.b64decode(url.split(";base64,", 1)[1], validate=True)
        except (binascii.Error, ValueError):
            raw = url.encode()
    else:
        raw = url.encode()
    return "sha256:" + hashlib.sha256(raw).hexdigest()


def canonical_messages(messages: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``messages`` with every ``image_url`` part's URL replaced by its digest."""
    out = []
    for msg in messages:
        msg = dict(msg)
        content = msg.get("content")
        if isinstance(content, list):
            parts = []
            for part in content:
                part = dict(part)
                if part.get("type") == "image_url" and isinstance(part.get("image_url"), Mapping):
                    image = dict(part["image_url"])
                    image["url"] = image_digest(str(image.get("url", "")))
                    part["image_url"] = image
                parts.append(part)
            msg["content"] = parts
        out.append(msg)
    return out


def request_payload(
    *, model: str, messages: Sequence[Mapping[str, Any]],
    response_format: Mapping[str, Any] | None, temperature: float, seed: int | None,
) -> dict[str, Any]:
    """What identifies a chat request (images as digests, no credentials)."""
    return {
        "model": model, "messages": canonical_messages(messages),
        "response_format": None if response_format is None else dict(response_format),
        "temperature": float(temperature), "seed": seed,
    }


def _redacted(payload: Mapping[str, Any]) -> dict[str, Any]:
    """``payload`` with token-shaped text redacted from every string in it."""
    def walk(value: Any) -> Any:
        if isinstance(value, str):
            return redact(value)
        if isinstance(value, Mapping):
            return {k: walk(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [walk(v) for v in value]
        return value
    return walk(dict(payload))


def request_key(payload: Mapping[str, Any]) -> str:
    """SHA-256 hex digest of the canonical JSON of ``payload``."""
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class ChatCache:
    """A directory of recorded chat replies.

    Args:
        directory: where the entries live (created on the first write); may be None only for
            mode ``"off"``.
        mode: ``"off"``, ``"record"``, ``"replay"`` or ``"auto"`` (see the module docstring).
        overwrite: in ``"record"`` mode, replace an entry whose stored reply differs from the
            new one (default: raise, so a recording is never changed silently).
    """

    def __init__(self, directory: str | os.PathLike[str] | None, mode: CacheMode = "auto", *,
                 overwrite: bool = False) -> None:
        if mode not in CACHE_MODES:
            raise LLMError(f"cache mode must be one of {one_of(CACHE_MODES)}, got {mode!r}")
        if directory is None and mode != "off":
            raise LLMError(f"cache mode {mode!r} needs a directory; pass ChatCache(path, "
                           f"{mode!r}) or use mode 'off'")
        self.directory = None if directory is None else Path(directory)
        self.mode: CacheMode = mode
        self.overwrite = overwrite

    def __repr__(self) -> str:
        return f"ChatCache({str(self.directory)!r}, {self.mode!r})"

    def path(self, key: str) -> Path:
        if self.directory is None:
            raise LLMError("this cache has no directory (mode 'off')")
        return self.directory / f"{key}.json"

    def load(self, key: str) -> str | None:
        """The stored reply for ``key``, or None."""
        if self.mode in ("off", "record"):
            return None
        path = self.path(key)
        if not path.is_file():
            return None
        return self._read(path)["reply"]

    def _read(self, path: Path) -> dict[str, Any]:
        def error(message: str) -> LLMError:
            return LLMError(f"{message}; delete the file and record again")

        what = f"cache entry {str(path)!r}"
        entry = loads_json(read_text(path, what, error), what, error)
        if not isinstance(entry, dict) or not isinstance(entry.get("reply"), str):
            raise LLMError(f"cache entry {str(path)!r} has no 'reply' string; delete it and "
                           "record again")
        return entry

    def store(self, key: str, payload: Mapping[str, Any], reply: str) -> Path | None:
        """Write the entry for ``key`` atomically (no-op in modes ``"off"`` and ``"replay"``).

        Raises:
            LLMError: an entry for ``key`` exists with a different reply (and not
                ``overwrite``).
        """
        if self.mode in ("off", "replay"):
            return None
        path = self.path(key)
        if path.is_file():
            old = self._read(path)
            if old["reply"] == reply:
                return path
            if not self.overwrite:
                raise LLMError(
                    f"cache entry {str(path)!r} already holds a different reply for this "
                    "request (the model is not deterministic at these settings); delete the "
                    "file, record into another directory, or pass ChatCache(..., overwrite=True)"
                )
            log.info("overwriting cache entry %s with a different reply", path)
        # Bearer-token-shaped text in the request or the reply never reaches the disk (the
        # planner also removes its configured key before a reply gets here).
        entry = {"format": _FORMAT, "key": key, "request": _redacted(payload),
                 "reply": redact(reply)}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{key[:16]}.", suffix=".tmp", dir=path.parent)
        except OSError as exc:
            raise LLMError(f"cannot write cache entry {str(path)!r}: {exc.strerror or exc}; "
                           "check that the cache folder is a writable directory") from None
        try:
            with os.fdopen(fd, "w", encoding="utf-8", errors="backslashreplace") as fh:
                json.dump(entry, fh, indent=1, sort_keys=True, ensure_ascii=False)
                fh.write("\n")
            os.replace(tmp, path)
        except OSError as exc:
            Path(tmp).unlink(missing_ok=True)
            raise LLMError(f"cannot write cache entry {str(path)!r}: {exc.strerror or exc}; "
                           "check the free space and permissions of the cache folder") from None
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    def fetch(self, payload: Mapping[str, Any], call: Callable[[], str]) -> tuple[str, bool]:
        """The reply for ``payload``: from the cache, or from ``call()`` (then stored).

        Returns:
            ``(reply, hit)``: ``hit`` is True when the reply came from the cache.

        Raises:
            LLMError: mode ``"replay"`` and no entry for this request.
        """
        if self.mode == "off":
            return call(), False
        key = request_key(payload)
        cached = self.load(key)
        if cached is not None:
            log.debug("chat cache hit %s", key)
            return cached, True
        if self.mode == "replay":
            raise LLMError(
                f"no recorded reply for request {key} in the replay cache {str(self.directory)!r} "
                f"(looked for {str(self.path(key))!r}); record it first with mode 'record' or "
                "'auto', or check that the prompt, model, temperature and seed match the recording"
            )
        reply = call()
        self.store(key, payload, reply)
        return reply, False
