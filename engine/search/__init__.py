"""Layer 3: exact, explainable, tag-restricted and batched motion-matching search."""

from engine.search.policy import MatchPolicy
from engine.search.settings import SearchSettings

__all__ = ["MatchPolicy", "SearchSettings"]
