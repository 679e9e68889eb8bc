"""Stable diagnostic codes of gameplay graphs (semantic phase), documented in docs/diagnostics.md.

Y-codes (YAML reading) live in engine.core.diagnostics, S-codes (structure) in engine.core.pydantic_locate,
M-codes (montages and slots) in engine.montage.validate.
"""

from __future__ import annotations

GRAPH_CODES: dict[str, tuple[str, str]] = {
    # code: (default severity, what it means)
    "G001": ("error", "unknown state (in `from`, `to` or `initial`)"),
    "G002": ("error", "unknown variable (in a guard, `set:`, `set_on_exit:` or `trigger:`)"),
    "G003": ("error", "unknown tag in a tag query or `favour_tags` (checked against the database)"),
    "G004": ("error", "value is not one of the enum's values (default, `set:` or a guard comparison)"),
    "G005": ("warning", "unreachable state: no transition path leads to it from the initial state"),
    "G006": ("warning", "trap state: no transition ever leaves it (mark it `terminal: true` if meant)"),
    "G007": ("error", "nested states without `initial`, or `initial` without nested states"),
    "G008": ("error", "guard does not parse"),
    "G009": ("error", "guard does not type-check"),
    "G010": ("error", "guard uses something the guard language does not allow"),
    "G011": ("error", "tag query does not parse"),
    "G012": ("error", "tag query selects zero frames of the database"),
    "G013": ("warning", "transition can never fire: its guard is always false"),
    "G014": ("warning", "transition can never fire: an earlier transition of its level always fires first"),
    "G015": ("error", "value of the wrong type for its variable (default, `set:`)"),
    "G016": ("error", "duplicate state name (state names are unique across all nesting levels)"),
    "G017": ("error", "`trigger:` names a variable that is not a trigger"),
    "G018": ("error", "transition sources are not all states of the level it is declared in"),
    "G019": ("error", "`on_montage` on a transition whose source plays no montage (it can never fire)"),
    "G020": ("error", "the graph's database cannot be found or loaded"),
    "G021": ("error", "the document is not a graph (empty, or not a mapping)"),
    "G022": ("error", "`{name}` in a tag query is not an enum variable"),
    "G023": ("error", "default outside the variable's range"),
    "G024": ("error", "a trigger is read in a guard (use `trigger:` instead)"),
    "G025": ("error", "unknown feature channel in `weights:` (checked against the database)"),
    "G026": ("error", "reserved variable name (`time_in_state` is built in)"),
    "G027": ("warning", "`on_notify` / `on_notify_end` names a notify that no montage of the graph declares"),
    "G028": ("warning", "a variable named like a character input (`gait`, `stick`, …) holds values the character "
                        "does not accept"),
    "G029": ("warning", "`on_curve` names a curve that no montage of the graph declares"),
    "G030": ("error", "`on_curve` writes a variable that is not a float"),
}


def severity_of(code: str) -> str:
    return GRAPH_CODES[code][0]
