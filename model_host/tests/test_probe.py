"""tabletalk probe on the shipped checkpoint, a few real episodes: the report's shape, and the
raw-state ceiling it is read against (x and y are inputs there, so R² is 1)."""

from model_host.planner import DEFAULT_CHECKPOINT
from model_host.probe import FAMILIES, probe


def test_the_probe_reports_every_family_against_the_raw_state_ceiling():
    report = probe(str(DEFAULT_CHECKPOINT), episodes=10, objects=3, progress=lambda _: None)
    assert report.phi_state.raw_x_r2 > 0.9 and report.phi_state.raw_y_r2 > 0.9
    assert set(report.families) == set(FAMILIES)
    for family in report.families.values():
        assert family.episodes >= 5
        for share in (family.model_accuracy, family.most_frequent_answer_share,
                      family.hidden_to_answer_accuracy, family.majority_baseline):  # fmt: skip
            assert 0.0 <= share <= 1.0
