"""language.spelling: which slips are likely, and the speller's choice between readings."""

from __future__ import annotations

import pytest

from language.spelling import LIKELY_SLIP, UNLIKELY_SLIP, Speller, one_edit, slip


@pytest.mark.parametrize(
    ("typed", "word", "likelihood"),
    [
        ("blok", "block", LIKELY_SLIP),  # a letter dropped
        ("bback", "back", LIKELY_SLIP),  # a letter doubled
        ("bcak", "back", LIKELY_SLIP),  # two neighbours swapped
        ("qhere", "where", LIKELY_SLIP),  # q is beside w
        ("there", "where", UNLIKELY_SLIP),  # t is not beside w
        ("bxack", "back", UNLIKELY_SLIP),  # another letter added
        ("back", "back", None),  # no slip at all
        ("bk", "back", None),  # two letters dropped
        ("kcab", "back", None),
    ],
)
def test_slip_likelihoods(typed, word, likelihood):
    assert slip(typed, word) == likelihood
    assert one_edit(typed, word) is (likelihood is not None)


def test_the_likeliest_reading_wins_over_the_commonest():
    speller = Speller({"back": 10, "black": 30, "where": 10, "there": 40})
    assert speller(["bback", "qhere"]) == ["back", "where"]


def test_the_commonest_reading_wins_among_equal_slips():
    assert Speller({"near": 50, "neat": 2}).correct("nea") == "near"


def test_words_it_must_not_touch_are_left_alone():
    speller = Speller({"near": 5, "neat": 5, "ring": 9}, known=lambda w: w == "rinse")
    assert speller.correct("nea") == "nea"  # near and neat tie
    assert speller.correct("rinse") == "rinse"  # a word of its own, outside the corpus
    assert speller.correct("ri") == "ri"  # too short to read as anything
    assert speller.correct("r1ng") == "r1ng"  # not a word
    assert speller.correct("zzzz") == "zzzz"  # nothing near


def test_a_bad_minimum_length_is_refused():
    with pytest.raises(ValueError, match="min_length"):
        Speller({}, min_length=0)
