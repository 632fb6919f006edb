"""System 2 as a (vision-)language model behind any OpenAI-compatible chat endpoint.

``LLMPlanner`` builds the prompt from template files (``prompts/*.md``), asks for JSON-schema
structured output, validates the reply and sends issues back (bounded); ``ChatCache`` records
and replays every call; ``llm_consistency_check`` is the optional reviewer of compiled plans.
Importing this package does not import ``openai``; the first call to an endpoint does.
"""

from stepstl.planner.llm.cache import CACHE_MODES, ChatCache, request_key, request_payload
from stepstl.planner.llm.client import ChatClient, LLMConfig, OpenAIChatClient
from stepstl.planner.llm.consistency import llm_consistency_check
from stepstl.planner.llm.planner import Exchange, LLMPlanner, Round

__all__ = [
    "CACHE_MODES", "ChatCache", "ChatClient", "Exchange", "LLMConfig", "LLMPlanner",
    "OpenAIChatClient", "Round", "llm_consistency_check", "request_key", "request_payload",
]
