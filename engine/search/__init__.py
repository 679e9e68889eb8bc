"""Layer 3: exact, explainable, tag-restricted and batched motion-matching search."""

from engine.search.policy import MatchPolicy
from engine.search.request import SearchRequest
from engine.search.result import SearchResult
from engine.search.api import BACKENDS, EXACT_BACKENDS, numba_available, search, search_batch
from engine.search.settings import SearchSettings

__all__ = [
    "BACKENDS",
    "EXACT_BACKENDS",
    "MatchPolicy",
    "SearchRequest",
    "SearchResult",
    "SearchSettings",
    "numba_available",
    "search",
    "search_batch",
]
