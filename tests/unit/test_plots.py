"""Figure helpers: the seeds of one configuration are one legend entry in one colour."""

from types import SimpleNamespace

from planners.evaluation.plots import _line_styles


def episode(v_ref, seed):
    spec = SimpleNamespace(policy="ga-mpc", v_ref=v_ref, mu=0.7, seed=seed)
    return SimpleNamespace(spec=spec)


def test_seeds_of_a_configuration_share_colour_and_one_label():
    results = [episode(v, seed) for v in (4.0, 8.0) for seed in (0, 1, 2)]
    styles = _line_styles(results)
    assert [label for _, label in styles] == [
        "ga-mpc v=4 mu=0.7", None, None, "ga-mpc v=8 mu=0.7", None, None]
    assert [colour for colour, _ in styles] == ["C0"] * 3 + ["C1"] * 3
