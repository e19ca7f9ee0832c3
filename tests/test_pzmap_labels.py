"""The pole–zero map's labels (report/figures.pzmap): each distinct root labelled once
("×2" when repeated), no two labels overlapping, none on another root's marker — the
ROV's pole at 0, slow pole at −0.125 and complex pair at −0.115 ± 0.171j crowd
together near the origin, where the labels used to be stacked onto each other."""

from __future__ import annotations

from types import SimpleNamespace

import pytest


def _labels(roots_p, roots_z):
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from setpoint.report import figures
    captured = {}
    real_save = figures.save

    def keep(fig, name, caption, **kw):       # look at the figure before it is closed
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        ax = fig.axes[0]
        captured["boxes"] = [(t.get_text(), t.get_window_extent(r)) for t in ax.texts]
        captured["marks"] = [ax.transData.transform((v.real, v.imag))
                             for v in list(roots_p) + list(roots_z)]
        return real_save(fig, name, caption, **kw)
    figures.save = keep
    try:
        figures.pzmap(SimpleNamespace(poles=tuple(roots_p), zeros=tuple(roots_z)), "pz", "x")
    finally:
        figures.save = real_save
        plt.close("all")
    return captured


@pytest.mark.parametrize("poles, zeros", [
    # the ROV's G(s) (tests/seed-reference.md)
    ([0j, -0.124749 + 0j, -0.115 - 0.170884j, -0.115 + 0.170884j], [-1.50976 + 0j, 1.37331 + 0j]),
    # a double pole, a zero at the origin and a pole just beside it
    ([-1 + 0j, -1 + 0j, -0.02 + 0j], [0j]),
    # three lightly damped pairs and zeros between them
    ([-0.19 + 6.41j, -0.19 - 6.41j, -0.25 + 4.09j, -0.25 - 4.09j, -0.12 + 1.36j,
      -0.12 - 1.36j], [-0.23 + 3.95j, -0.23 - 3.95j, 0j, -0.31 + 0j])])
@pytest.mark.slow
def test_root_labels_overlap_no_label_and_no_marker(poles, zeros):
    got = _labels(poles, zeros)
    texts = [t for t, _ in got["boxes"]]
    distinct = {(round(v.real, 9), round(v.imag, 9)) for v in poles + zeros}
    assert len(texts) == len(distinct)
    if len(poles) != len({(v.real, v.imag) for v in poles}):
        assert any("(×2)" in t for t in texts)
    boxes = [b for _, b in got["boxes"]]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), (texts, a, b)
        for x, y in got["marks"]:
            assert not (a.x0 < x < a.x1 and a.y0 < y < a.y1), (texts, a, (x, y))
