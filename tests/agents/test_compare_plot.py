"""The charts of ``aca-gym compare --plot``: rates with Clopper-Pearson intervals, units, a log time axis."""

import numpy as np
import pytest

from aca_gym.agents.plots import COMPARE_CHARTS, compare_chart, plot_compare_charts
from aca_gym.metrics import binomial_upper_bound, clopper_pearson_interval

_DU = {"vz": 0.2, "roll": 0.03, "pitch": 0.05}


def _result():
    rows, results = [], {}
    for name, k, p95 in (("none", 183, None), ("default", 0, 8500.0), ("cp", 2, 600.0)):
        rows.append(
            {
                "shield": name,
                "episodes": 270,
                "collisions": k,
                "du_mean": 0.0 if p95 is None else 0.05,
                "du_p95": 0.0 if p95 is None else 0.3,
                **{f"du_{c}_{s}": 0.0 if p95 is None else v for c, v in _DU.items() for s in ("mean", "p95")},
                "slide_speed": 0.4,
                "decision_us_median": None if p95 is None else 120.0,
                "decision_us_p95": p95,
            }
        )
        results[name] = {"beeline": {"episodes": 30, "successes": 25}}
    return {"rows": rows, "results": results}


def test_clopper_pearson_interval_ends():
    assert clopper_pearson_interval(0, 270) == (0.0, pytest.approx(1 - 0.025 ** (1 / 270)))
    lo, hi = clopper_pearson_interval(270, 270)
    assert lo == pytest.approx(0.025 ** (1 / 270)) and hi == 1.0
    lo, hi = clopper_pearson_interval(183, 270)
    assert lo < 183 / 270 < hi and hi == pytest.approx(binomial_upper_bound(183, 270, 0.975))
    with pytest.raises(ValueError, match="confidence"):
        clopper_pearson_interval(1, 2, 1.0)


def test_collision_chart_plots_the_rate_with_its_interval_not_the_bound():
    import matplotlib.pyplot as plt

    fig = compare_chart(_result(), "collisions")
    ax = fig.axes[0]
    heights = [bar.get_height() for bar in ax.patches]
    assert heights == pytest.approx([183 / 270, 0.0, 2 / 270])  # 0 collisions: no bar (the old chart drew ucb95)
    errorbar = next(c for c in ax.containers if hasattr(c, "has_yerr"))
    caps = errorbar.lines[2][0].get_segments()
    tops = [segment[:, 1].max() for segment in caps]
    assert tops == pytest.approx([clopper_pearson_interval(k, 270)[1] for k in (183, 0, 2)])
    assert "collision rate" in ax.get_ylabel() and ax.get_xlabel() == "shield"
    plt.close(fig)


@pytest.mark.parametrize(
    "stem, unit", [("delta_u", "m/s"), ("slide", "m/s"), ("decision_time", "us"), ("beeline", "/")]
)
def test_every_chart_labels_its_axes_with_units(stem, unit):
    import matplotlib.pyplot as plt

    fig = compare_chart(_result(), stem)
    ax = fig.axes[0]
    assert unit in ax.get_ylabel() and ax.get_xlabel() == "shield"
    assert ax.get_yscale() == ("log" if stem == "decision_time" else "linear")
    plt.close(fig)


def test_plot_compare_charts_writes_one_png_each(tmp_path):
    paths = plot_compare_charts(_result(), tmp_path / "plots")
    assert [p.name for p in paths] == [f"compare_{stem}.png" for stem in COMPARE_CHARTS]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="stem = 'pie'"):
        compare_chart(_result(), "pie")
    assert np.isfinite(clopper_pearson_interval(1, 3)).all()


def test_the_du_chart_plots_each_component_in_its_own_unit():
    """|du| mixes m/s and rad in one norm; the chart shows |du_vz| (m/s), |du_roll| and |du_pitch| (rad)
    apart, each panel from its own row columns (mean and p95 bars per shield)."""
    import matplotlib.pyplot as plt

    fig = compare_chart(_result(), "delta_u")
    assert [ax.get_ylabel() for ax in fig.axes] == ["|du_vz| (m/s)", "|du_roll| (rad)", "|du_pitch| (rad)"]
    for ax, value in zip(fig.axes, _DU.values(), strict=True):
        heights = [bar.get_height() for bar in ax.patches]
        assert heights == pytest.approx([0.0, value, value, 0.0, value, value]), "mean bars, then p95 bars"
        assert ax.get_xlabel() == "shield"
        assert [t.get_text() for t in ax.get_xticklabels()] == ["none", "default", "cp"]
    plt.close(fig)
