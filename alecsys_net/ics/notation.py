"""The paper's string notation for rules, e.g. ``01#1#0101 1##0#0101 -> 101010101``.

A rule is written as its two conditions over {0,1,#} and its action over {0,1}, most
significant bit first.  The parser also accepts the three parts run together (3k symbols) or
separated by spaces, commas, '/' or '->'.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from alecsys_net.errors import RuleFormatError

_SEPARATORS = re.compile(r"\s*(?:->|/|,|\s)\s*")


class Rule(NamedTuple):
    """One classifier's genetic material, as bit masks (k bits each)."""

    care1: int
    value1: int
    care2: int
    value2: int
    action: int


def condition_to_str(care: int, value: int, k: int) -> str:
    out = []
    for bit in range(k - 1, -1, -1):
        if not (care >> bit) & 1:
            out.append("#")
        else:
            out.append("1" if (value >> bit) & 1 else "0")
    return "".join(out)


def action_to_str(action: int, k: int) -> str:
    return format(action, f"0{k}b")


def rule_to_str(rule: Rule, k: int) -> str:
    return (f"{condition_to_str(rule.care1, rule.value1, k)} "
            f"{condition_to_str(rule.care2, rule.value2, k)} -> {action_to_str(rule.action, k)}")


def parse_condition(text: str, k: int, where: str = "condition") -> tuple[int, int]:
    """(care, value) of a ternary string of length k."""
    if len(text) != k:
        raise RuleFormatError(f"{where} {text!r} has {len(text)} symbols, expected k={k}")
    care = value = 0
    for pos, symbol in enumerate(text):
        care <<= 1
        value <<= 1
        if symbol == "#":
            continue
        if symbol not in "01":
            raise RuleFormatError(
                f"{where} {text!r}: symbol {symbol!r} at position {pos} is not 0, 1 or #")
        care |= 1
        value |= symbol == "1"
    return care, value


def parse_action(text: str, k: int) -> int:
    if len(text) != k:
        raise RuleFormatError(f"action {text!r} has {len(text)} symbols, expected k={k}")
    bad = [(i, c) for i, c in enumerate(text) if c not in "01"]
    if bad:
        pos, symbol = bad[0]
        raise RuleFormatError(f"action {text!r}: symbol {symbol!r} at position {pos} is not 0 or 1")
    return int(text, 2)


def parse_rule(text: str, k: int) -> Rule:
    """Parse a rule in the paper's notation; errors name the part and the symbol at fault."""
    if not isinstance(text, str):
        raise RuleFormatError(f"a rule must be a string, got {type(text).__name__}")
    stripped = text.strip()
    parts = [p for p in _SEPARATORS.split(stripped) if p]
    if len(parts) == 1 and len(parts[0]) == 3 * k:
        whole = parts[0]
        parts = [whole[:k], whole[k:2 * k], whole[2 * k:]]
    if len(parts) != 3:
        raise RuleFormatError(
            f"rule {text!r}: expected two conditions and an action ({3 * k} symbols for k={k}), "
            f"found {len(parts)} part(s)")
    care1, value1 = parse_condition(parts[0], k, "condition 1")
    care2, value2 = parse_condition(parts[1], k, "condition 2")
    return Rule(care1, value1, care2, value2, parse_action(parts[2], k))
