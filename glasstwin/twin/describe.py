"""One readable line per event, for the recording's event log, the review and any reader of a log."""

from __future__ import annotations

from glasstwin.twin.chambers import EVENT_KINDS

_UNITS = (("_s", "s"), ("_mm", "mm"), ("_n", "N"), ("_m_s", "m/s"))


def _field_text(key: str, value) -> str:
    if isinstance(value, float):
        for suffix, unit in _UNITS:
            if key.endswith(suffix):
                return f"{key.removesuffix(suffix)} {value:.4g} {unit}"
        return f"{key} {value:.4g}"
    return f"{key} {value}"


def describe_event(e: dict) -> str:
    """``"  612.4 s  hand 0 put glass 7 in PC1"``: the time, a phrase, then the event's other fields.

    Missing parts (no glass, no hand) drop out rather than showing ``-1`` or ``None``.
    """
    fields = {k: e.get(k) for k in ("glass", "chamber", "hand")}
    kind = EVENT_KINDS.get(e["event"])
    phrase = kind.phrase if kind is not None else e["event"].replace("_", " ")
    missing = [k for k, v in fields.items() if v is None or (k == "glass" and v < 0)]
    for k in missing:  # "hand {hand} reaches into {chamber}" with no hand -> "reaches into PC1"
        phrase = phrase.replace(f" {k} {{{k}}}", "").replace(f"{{{k}}} ", "").replace(f"{{{k}}}", "")
    text = phrase.format(**{k: v for k, v in fields.items() if k not in missing}).strip()
    extra = [_field_text(k, v) for k, v in e.items() if k not in ("t", "event", *fields) and v is not None]
    return f"{float(e['t']):9.1f} s  {text}" + (f"  ({', '.join(extra)})" if extra else "")
