"""The harness's one percentile definition, its figure-beside-baseline and its table."""

from __future__ import annotations

import numpy as np
import pytest

from bench.harness import Figure, Row, format_table, median, percentiles, ratio


@pytest.mark.parametrize("samples", [[3.0], [1.0, 2.0], [5.0, 1.0, 4.0, 2.0, 3.0], list(range(17))])
@pytest.mark.parametrize("q", [0.0, 0.5, 0.95, 0.99, 1.0])
def test_percentile_is_linear_interpolation_as_numpy_default(samples, q):
    (got,) = percentiles(samples, q)
    assert got == pytest.approx(float(np.percentile(samples, 100 * q)))


def test_p50_of_an_even_count_is_the_median():
    assert median([4.0, 1.0, 3.0, 2.0]) == 2.5
    assert percentiles([10.0, 0.0], 0.5, 1.0) == (5.0, 10.0)


def test_bad_quantile_and_no_samples_are_errors_that_say_so():
    with pytest.raises(ValueError, match="bad quantile 99"):
        percentiles([1.0], 99)
    with pytest.raises(ValueError, match="no samples"):
        percentiles([], 0.5)


def test_a_figure_carries_its_ratio_and_a_zero_baseline_is_refused():
    assert Figure.beside(3.0, 2.0) == Figure(3.0, 2.0, 1.5)
    with pytest.raises(ValueError, match="baseline is 0"):
        ratio(1.0, 0.0)


def test_table_aligns_figures_and_keeps_notes():
    text = format_table(
        [Row("fast", 1.5, 3.0, 0.5, "(a note)"), Row("count", 1200), "note: plain line"],
        "ours", "theirs",
    )  # fmt: skip
    header, fast, count, note = text.splitlines()
    assert header.split() == ["figure", "ours", "theirs", "ratio"]
    assert fast.split() == ["fast", "1.50", "3.00", "0.50", "(a", "note)"]
    assert count.split() == ["count", "1,200"]
    assert len(fast.split("  (")[0]) == len(header)  # the columns line up
    assert note == "note: plain line"
