"""Every verdict the README and docs/ state beside a probability of improvement is the one rule's on it."""
import re
from pathlib import Path

import pytest

from torchrl_mbae.experiments.statistics import verdict

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# "0.94 [0.80, 1.00]": a probability of improvement with its 95 % CI, as every page writes one
PROBABILITY = re.compile(r"(\d\.\d\d) \[(\d\.\d\d), (\d\.\d\d)\]")
WORDS = r"(holds|does not hold|inconclusive|not tested)"
# the verdict right after its probability: "P 0.67 [0.11, 1.00], inconclusive", "P 0.94 [0.80, 1.00]: **holds**"
VERDICT_AFTER = re.compile(r"\)?\s*[:,;]?\s*\**" + WORDS + r"\b")
# or right before the parenthesis that holds it: "**holds** (P 0.94 [0.80, 1.00])", "inconclusive, points for** (P 0.56"
VERDICT_BEFORE = re.compile(r"\b" + WORDS + r"[\w ,]*\**\s*\((?:P\b[^()\[\]\n]*)?$")


def stated_verdicts(text: str) -> list[tuple[str, tuple[float, float, float], str]]:
    """``(the passage, (P, low, high), the verdict word)`` for each probability that a page gives a verdict:
    right after it, or right before the parenthesis that holds it.

    Examples:
        >>> stated_verdicts("the nudge **holds** (P 0.94 [0.80, 1.00]), the rest P 0.56 [0.29, 0.82]: inconclusive")
        [('0.94 [0.80, 1.00]', (0.94, 0.8, 1.0), 'holds'), ('0.56 [0.29, 0.82]', (0.56, 0.29, 0.82), 'inconclusive')]
    """
    found = []
    for match in PROBABILITY.finditer(text):
        probability = tuple(float(value) for value in match.groups())
        after = VERDICT_AFTER.match(text, match.end())
        before = VERDICT_BEFORE.search(text[max(match.start() - 80, 0):match.start()])
        word = after[1] if after else before[1] if before and text.startswith(")", match.end()) else None
        if word is not None:
            found.append((match[0], probability, word))
    return found


def wrong_verdicts(text: str) -> list[str]:
    """Each verdict in ``text`` that is not the rule's (:func:`verdict`) on its probability, as one line."""
    wrong = []
    for passage, probability, word in stated_verdicts(text):
        rule = verdict(probability)
        # "not tested" depends on more than P (a baseline at random actions, too few runs): not checked here
        if word != "not tested" and not rule.startswith(word):
            wrong.append(f"{passage}: the page says {word!r}, the rule {rule!r}")
    return wrong


def test_the_reader_finds_each_verdict_beside_its_probability_and_the_wrong_ones():
    text = ("A **holds** (P 0.94 [0.80, 1.00]). B: P 0.22 [0.00, 0.67], inconclusive.\n\n"
            "C: P 0.10 [0.00, 0.40] for ten seeds, and D does not hold (P 0.30 [0.10, 0.60]) nor E P 0.70 [0.20, 0.90].")
    assert [(passage, word) for passage, _, word in stated_verdicts(text)] == [
        ("0.94 [0.80, 1.00]", "holds"), ("0.22 [0.00, 0.67]", "inconclusive"), ("0.30 [0.10, 0.60]", "does not hold")]
    assert wrong_verdicts(text) == ["0.30 [0.10, 0.60]: the page says 'does not hold', the rule 'inconclusive, points against'"]


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.relative_to(ROOT).as_posix())
def test_every_stated_verdict_is_the_rules(page):
    wrong = wrong_verdicts(page.read_text())
    assert not wrong, f"{page.name}: " + "; ".join(wrong)
