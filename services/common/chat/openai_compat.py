"""OpenAI-compatible chat backend (``POST {base_url}/chat/completions``): GPT-5.2, or a vLLM / SGLang server
with Qwen3-VL. Images go as data URIs; transient failures (429, 5xx, timeouts, dropped connections) are
retried with exponential backoff; answers are cached on disk by a hash of model + messages (so a repeat
costs nothing), unless the cache is off. The API key comes from an environment variable, never a file."""

from __future__ import annotations

import base64
import hashlib
import json
import os
from pathlib import Path

import httpx
from tenacity import RetryError, retry, retry_if_exception, stop_after_attempt, wait_exponential

from services.common.errors import BackendError


class _TransientError(Exception):
    pass


def _mime(data: bytes) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    raise BackendError("images must be PNG or JPEG bytes")


class OpenAICompatible:
    name = "openai"

    def __init__(
        self,
        base_url: str,
        model: str,
        api_key_env: str = "OPENAI_API_KEY",
        timeout: float = 60.0,
        max_attempts: int = 4,
        backoff: float = 1.0,
        cache_dir: str | Path | None = None,
        temperature: float = 0.0,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        self.model = model
        self.api_key = os.environ.get(api_key_env, "")
        self.timeout, self.max_attempts, self.backoff = timeout, max_attempts, backoff
        self.cache_dir = Path(cache_dir) if cache_dir else None
        self.temperature = temperature
        self.requests = 0  # HTTP requests actually sent (cache hits send none)
        self.cache_hits = 0

    def _messages(self, system: str, user: str, images: list[bytes]) -> list[dict]:
        content = [
            {
                "type": "image_url",
                "image_url": {"url": f"data:{_mime(b)};base64,{base64.b64encode(b).decode()}"},
            }
            for b in images
        ]
        content.append({"type": "text", "text": user})
        return [{"role": "system", "content": system}, {"role": "user", "content": content}]

    def _sampled(self, seed: int | None) -> int | None:
        """The seed sent (and cached under): only when answers are sampled."""
        return None if self.temperature <= 0 or seed is None else int(seed)

    def _key(self, messages: list[dict], seed: int | None = None) -> str:
        doc = {"model": self.model, "temperature": self.temperature, "messages": messages}
        if seed is not None:  # greedy answers keep their old key: one cached answer serves every seed
            doc["seed"] = seed
        blob = json.dumps(doc, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def chat(self, system: str, user: str, images: list[bytes] | None = None, seed: int | None = None) -> str:
        """The assistant's text (see :class:`~services.common.chat.base.ChatBackend` for ``seed``)."""
        messages = self._messages(system, user, list(images or []))
        seed = self._sampled(seed)
        key = self._key(messages, seed)
        path = self.cache_dir / f"{key}.json" if self.cache_dir else None
        if path is not None and path.is_file():
            self.cache_hits += 1
            return json.loads(path.read_text())["content"]
        content = self._post(messages, seed)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps({"model": self.model, "content": content}))
            tmp.replace(path)
        return content

    def _post(self, messages: list[dict], seed: int | None = None) -> str:
        headers = {"Authorization": f"Bearer {self.api_key}"} if self.api_key else {}
        body = {"model": self.model, "messages": messages, "temperature": self.temperature}
        if seed is not None:  # OpenAI's, vLLM's and SGLang's per-request sampling seed
            body["seed"] = seed

        @retry(
            retry=retry_if_exception(lambda e: isinstance(e, _TransientError)),
            stop=stop_after_attempt(self.max_attempts),
            wait=wait_exponential(multiplier=self.backoff, max=30 * self.backoff),
            reraise=False,
        )
        def once() -> str:
            self.requests += 1
            try:
                r = httpx.post(
                    f"{self.base_url}/chat/completions", json=body, headers=headers, timeout=self.timeout
                )
            except (httpx.TimeoutException, httpx.TransportError) as exc:
                raise _TransientError(f"{type(exc).__name__}: {exc}") from exc
            if r.status_code == 429 or r.status_code >= 500:
                raise _TransientError(f"HTTP {r.status_code}: {r.text[:200]}")
            if r.status_code >= 400:
                raise BackendError(
                    f"{self.base_url} refused the request: HTTP {r.status_code}: {r.text[:300]}"
                )
            try:
                return r.json()["choices"][0]["message"]["content"]
            except (ValueError, KeyError, IndexError, TypeError) as exc:
                raise BackendError(f"unexpected response shape from {self.base_url}: {r.text[:300]}") from exc

        try:
            return once()
        except RetryError as exc:
            last = exc.last_attempt.exception()
            raise BackendError(f"{self.base_url} failed after {self.max_attempts} attempts: {last}") from None
