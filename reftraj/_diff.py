"""Which keys of two nested settings dicts differ (internal).

Used wherever a stored state is compared with the one at hand before anything changes: a resumed
run's configuration against its checkpoint's, a checkpoint's task identity against the task, a
run folder's ``config.json`` against the command line. The refusal then names the keys.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["added_at_default", "describe_differences", "differences"]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return not differences(a, b)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    try:
        return bool(a == b)
    except Exception:  # e.g. arrays: compare their lists
        return bool(getattr(a, "tolist", lambda: a)() == getattr(b, "tolist", lambda: b)())


def differences(
    old: Mapping[str, Any], new: Mapping[str, Any], ignore: Iterable[str] = (), prefix: str = ""
) -> list[str]:
    """Dotted keys whose values differ between ``old`` and ``new``, sorted.

    A key present in only one of them counts as differing; nested mappings are compared key by
    key (``"env.reward.w5"``); NaN equals NaN. Keys listed in ``ignore`` (dotted, full paths) are
    skipped with everything below them.
    """
    skip = set(ignore)
    out: list[str] = []
    for key in sorted(set(old) | set(new), key=str):
        path = f"{prefix}{key}"
        if path in skip:
            continue
        if key not in old or key not in new:
            out.append(path)
            continue
        a, b = old[key], new[key]
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            out += differences(a, b, skip, prefix=f"{path}.")
        elif not _same(a, b):
            out.append(path)
    return out


def describe_differences(
    old: Mapping[str, Any], new: Mapping[str, Any], keys: list[str], limit: int = 8
) -> str:
    """``"a.b: 1 -> 2, c: x -> y"`` for the first ``limit`` of ``keys`` (old value -> new value)."""

    def get(d: Mapping[str, Any], path: str) -> Any:
        cur: Any = d
        for part in path.split("."):
            if not isinstance(cur, Mapping) or part not in cur:
                return "(absent)"
            cur = cur[part]
        text = repr(cur)
        return text if len(text) <= 60 else text[:57] + "..."

    shown = [f"{k}: {get(old, k)} -> {get(new, k)}" for k in keys[:limit]]
    if len(keys) > limit:
        shown.append(f"... and {len(keys) - limit} more")
    return ", ".join(shown)


def added_at_default(
    old: Mapping[str, Any], new: Mapping[str, Any], dotted: str, default: Mapping[str, Any]
) -> bool:
    """Whether setting ``dotted`` is absent from ``old`` and at its ``default`` in ``new``.

    A state stored by an older reftraj (a checkpoint, a run's ``config.json``) has no key for a
    setting added since; it ran with what is now that setting's default (e.g.
    ``env.action_repeat`` = 1), so it is the same run. ``default`` has the layout of ``new``
    (only the keys it holds are ever tolerated).
    """
    a: Any = old
    b: Any = new
    d: Any = default
    for part in dotted.split("."):
        if not (isinstance(a, Mapping) and isinstance(b, Mapping) and isinstance(d, Mapping)):
            return False
        if part not in d or part not in b:
            return False
        if part not in a:
            return _same(b[part], d[part])
        a, b, d = a[part], b[part], d[part]
    return False
