"""Plots: one look per row across a recipe's figures, and legends that say what they draw."""

from __future__ import annotations

import pytest

from dsmarl.experiments.plots import plot_figure, plot_shield_rates, plot_thresholds


def _drawn(monkeypatch, draw) -> list:
    """The matplotlib figures that `draw()` saves."""
    import dsmarl.experiments.plots as plots

    figures = []
    real_save = plots._save
    monkeypatch.setattr(
        plots, "_save", lambda figure, stem: figures.append(figure) or real_save(figure, stem)
    )
    draw()
    return figures


def _looks(figure) -> dict[str, tuple]:
    """label -> (colour, marker, line style) of every row's line in a figure."""
    looks: dict[str, tuple] = {}
    for axes in figure.axes:
        for line in axes.get_lines():
            if line.get_label() == "phase boundary":
                continue
            look = (line.get_color(), line.get_marker(), line.get_linestyle())
            assert looks.setdefault(line.get_label(), look) == look  # same in every panel
    return looks


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_a_row_looks_the_same_in_every_figure_of_a_recipe(curves, tmp_path, monkeypatch):
    """fig3 draws MADDPG, SAILR, DS; fig4 starts with DS; the reliance figure leaves the plain
    row out. With the recipe's row order, DS-MADDPG keeps one colour and marker in all."""
    order = ["MADDPG", "SAILR-MADDPG", "DS-MADDPG", "only phase 1"]
    fig4 = {"DS-MADDPG": curves["DS-MADDPG"], "only phase 1": curves["MADDPG"]}

    def draw():
        plot_figure(curves, tmp_path / "fig3", row_order=order)
        plot_shield_rates(curves, tmp_path / "fig3-shield", row_order=order)
        plot_figure(fig4, tmp_path / "fig4", row_order=order)

    fig3, fig3_shield, fig4_drawn = (_looks(f) for f in _drawn(monkeypatch, draw))
    assert set(fig3_shield) == {"SAILR-MADDPG", "DS-MADDPG"}  # plain MADDPG has no shield
    for label in ("SAILR-MADDPG", "DS-MADDPG"):
        assert fig3_shield[label] == fig3[label]
    assert fig4_drawn["DS-MADDPG"] == fig3["DS-MADDPG"]
    assert len({look[0] for look in (*fig3.values(), fig4_drawn["only phase 1"])}) == 4


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_without_a_row_order_a_figure_keeps_the_order_it_was_given(curves, tmp_path, monkeypatch):
    """A figure that leaves rows out (no shield) does not shift the others' colours."""

    def draw():
        plot_figure(curves, tmp_path / "fig")
        plot_shield_rates(curves, tmp_path / "shield")

    everything, shielded = (_looks(f) for f in _drawn(monkeypatch, draw))
    assert shielded["DS-MADDPG"] == everything["DS-MADDPG"]
    assert shielded["SAILR-MADDPG"] == everything["SAILR-MADDPG"]


def test_row_styles_tell_many_rows_apart():
    from dsmarl.experiments.plots import row_styles

    styles = row_styles([f"row {i}" for i in range(13)])  # open-choices has 13 rows
    assert len({(s.colour, s.marker) for s in styles.values()}) == 13
    assert styles["row 0"].colour == styles["row 8"].colour  # 8 colours, then the next marker
    assert styles["row 0"].marker != styles["row 8"].marker


@pytest.mark.slow  # draws and saves figures (matplotlib): the full suite runs it
def test_the_legend_says_what_the_bands_are(curves, tmp_path, monkeypatch):
    from dsmarl.experiments.plots import BAND_LABEL

    figures = _drawn(
        monkeypatch,
        lambda: (
            plot_figure(curves, tmp_path / "fig"),
            plot_thresholds(curves, tmp_path / "th"),
            plot_shield_rates(curves, tmp_path / "rates"),
        ),
    )
    assert len(figures) == 3
    for figure in figures:
        (legend,) = figure.legends
        labels = [text.get_text() for text in legend.get_texts()]
        assert BAND_LABEL in labels and BAND_LABEL == "band: min–max over seeds"
        assert labels[-1] == "phase boundary"  # after the rows and the band
