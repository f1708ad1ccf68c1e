"""'Did you mean' and a few names of a long list: how the loader points at the name a file probably meant."""

from __future__ import annotations

from collections.abc import Collection, Iterable


def did_you_mean(word: str, options: Collection[str]) -> str:
    """The closest option as " (did you mean 'x'?)", else nothing."""
    import difflib  # only when a name is wrong

    if len(options) > 2_000:  # difflib compares with each: seconds for a 400,000-point map
        return ""
    near = difflib.get_close_matches(str(word), list(options), n=1)
    return f" (did you mean '{near[0]}'?)" if near else ""


def some(names: Iterable[str], most: int = 10) -> str:
    """A few names of a long list, and how many more."""
    names = list(names)
    shown = ", ".join(map(str, names[:most]))
    return shown + (f" and {len(names) - most:,} more" if len(names) > most else "") if names else "none"
