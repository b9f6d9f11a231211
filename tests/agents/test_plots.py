"""The plots a reader sees: titles that say what and on what terrain, axes with units, a legend
entry only for what is drawn, readable (unrotated, unsquashed) labels.

Each plotting function gets small synthetic inputs shaped as its callers' (agents/cli.py,
agents/compare.py) and the figure is inspected as it was written: ``pyplot.close`` is held back
while the function saves, so that the drawn figure can be read afterwards.
"""

from __future__ import annotations

import struct

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import Collection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from rough_terrain_gym.agents import plots  # noqa: E402
from rough_terrain_gym.envs.traverse.terrain import make_profile  # noqa: E402
from rough_terrain_gym.envs.traverse.vehicle import BODY_VY, WHEEL_VY, WHEEL_Y  # noqa: E402
from rough_terrain_gym.planners.dfs import Trajectory  # noqa: E402
from rough_terrain_gym.planners.point_mass import PointMassProfile  # noqa: E402

UNIT = ("(m/s)", "(m)", "(deg)", "(s)", "(N m)", "(fraction")
"""A unit in an axis label, as the plots write it."""


# ---------------------------------------------------------------------- capturing and reading figures
@pytest.fixture
def figures(monkeypatch):
    """The figures the plotting functions wrote, kept open (closed after the test)."""
    kept: list = []
    real_close = plt.close

    def hold(fig=None):
        if fig is not None and not isinstance(fig, str):
            kept.append(fig)
        else:
            real_close(fig)

    monkeypatch.setattr(plt, "close", hold)
    yield kept
    for fig in kept:
        real_close(fig)


def _png_size(path) -> tuple[int, int]:
    """(width, height) of a PNG file in pixels; fails unless it is one of sensible size."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    assert 400 <= width <= 3000 and 250 <= height <= 3000, (width, height)
    assert len(data) > 10_000
    return width, height


def _main_axes(fig) -> list:
    """The figure's axes that carry data (not the twin axes of a terrain silhouette)."""
    return [ax for ax in fig.axes if ax.get_ylabel() != "terrain height (m)"]


def _legends(fig) -> list:
    return [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)


def _legend_entries(fig) -> list[tuple[str, object]]:
    out = []
    for legend in _legends(fig):
        out += list(zip([t.get_text() for t in legend.get_texts()], legend.legend_handles))
    return out


def _alpha(artist) -> float:
    a = artist.get_alpha()
    return 1.0 if a is None else float(a)


def _handle_drawn(handle) -> bool:
    """A legend key that a reader can see: a line of some width or a marker, a filled patch."""
    if isinstance(handle, Line2D):
        line = handle.get_linewidth() > 0 and handle.get_linestyle() not in ("None", "", " ", "none")
        marker = handle.get_marker() not in (None, "None", "", " ", "none")
        return (line or marker) and _alpha(handle) > 0 and handle.get_visible()
    if isinstance(handle, (Patch, Collection)):
        return _alpha(handle) > 0 and handle.get_visible()
    return handle is not None


def _labelled_lines(fig) -> dict[str, tuple]:
    """{label: (axes, line)} for each labelled line drawn in an axes."""
    out = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            if not line.get_label().startswith("_"):
                out.setdefault(line.get_label(), (ax, line))
    return out


def _in_view(ax, line) -> bool:
    """Some of the line's points lie inside the axes' limits."""
    x = np.asarray(line.get_xdata(), dtype=float)
    y = np.asarray(line.get_ydata(), dtype=float)
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    return bool(np.any((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)))


def _covered(ax, line) -> bool:
    """A solid line drawn later over the same points, at least as wide: this one cannot be seen."""
    lines = sorted(ax.get_lines(), key=lambda ln: ln.get_zorder())  # stable: draw order
    later = lines[lines.index(line) + 1 :]
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    for other in later:
        ox, oy = np.asarray(other.get_xdata(), float), np.asarray(other.get_ydata(), float)
        if (
            ox.shape == x.shape
            and np.allclose(ox, x)
            and np.allclose(oy, y)
            and other.get_linewidth() >= line.get_linewidth()
            and other.get_linestyle() == "-"
            and _alpha(other) >= 0.9
        ):
            return True
    return False


def assert_legend_entries_visible(fig) -> list[str]:
    """Every legend entry has a visible key, and one naming a line of the plot names one that a
    reader can see: inside the axes' limits and not hidden under another line."""
    entries = _legend_entries(fig)
    assert entries, "no legend"
    lines = _labelled_lines(fig)
    for text, handle in entries:
        assert text.strip(), "a legend entry without text"
        assert _handle_drawn(handle), f"legend entry {text!r} has no visible key"
        if text in lines:
            ax, line = lines[text]
            assert _in_view(ax, line), f"legend entry {text!r}: its line lies outside the axes' limits"
            assert not _covered(ax, line), f"legend entry {text!r}: its line is hidden under another"
    return [t for t, _h in entries]


def assert_axes_labelled(fig) -> None:
    """Every data axes has x and y labels and the y label (or the x one for bars) has a unit."""
    for ax in _main_axes(fig):
        if not ax.get_visible() or not ax.has_data():
            continue
        # Panels that share a y axis share its label too.
        ylabel = " ".join(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax))
        labels = ylabel + " " + ax.get_xlabel()
        assert ylabel.strip(), "an axes without a y label"
        assert any(u in labels for u in UNIT), f"no unit in the axis labels {labels!r}"


def _title_text(fig) -> str:
    parts = [fig._suptitle.get_text() if fig._suptitle is not None else ""]
    parts += [ax.get_title() for ax in fig.axes]
    return " | ".join(p for p in parts if p)


def _extents(fig, artists) -> list:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    return [a.get_window_extent(renderer) for a in artists if a.get_visible() and a.get_text()]


def _overlapping(boxes) -> list[tuple[int, int]]:
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes)) if boxes[i].overlaps(boxes[j])]


def assert_tick_labels_fit(fig) -> None:
    """x tick labels unrotated, not overlapping each other, inside the figure; no data axes
    squashed below a third of the figure's height (per row of panels)."""
    fig.canvas.draw()
    rows = len({round(ax.get_position().y0, 3) for ax in _main_axes(fig)})
    for ax in _main_axes(fig):
        labels = [t for t in ax.get_xticklabels() if t.get_text()]
        for t in labels:
            assert abs(t.get_rotation()) < 1, f"tick label {t.get_text()!r} rotated {t.get_rotation()} deg"
        boxes = _extents(fig, labels)
        assert not _overlapping(boxes), f"tick labels overlap: {[t.get_text() for t in labels]}"
        for box in boxes:
            assert box.x0 >= -1 and box.x1 <= fig.bbox.width + 1 and box.y0 >= -1, "a tick label leaves the figure"
        assert ax.get_position().height >= 0.33 / rows, "an axes squashed by its labels"


# ---------------------------------------------------------------------- synthetic inputs
def _trajectory(x, v, *, ok=True, failure=None, failed_x=None, airborne=None, offset=0.0) -> Trajectory:
    x, v = list(map(float, x)), list(map(float, v))
    k = len(x) - 1
    state = np.zeros(18)
    state[list(WHEEL_Y)] += offset
    state[list(WHEEL_VY)] += 30.0 * offset
    state[BODY_VY] = 0.0
    return Trajectory(
        x=x,
        v=v,
        torque=[600.0 * np.sin(i / 10.0) for i in range(k)],
        airborne=airborne if airborne is not None else [i % 17 == 0 for i in range(k)],
        states=[state.copy() for _ in range(k + 1)],
        ok=ok,
        failure=failure,
        failed_x=failed_x,
    )


def _stats(mean: float, spread: float = 1.0, n: int = 20) -> dict:
    return {"n": n, "mean": mean, "iqm": mean + 0.1, "ci95_low": mean - spread, "ci95_high": mean + spread}


LONG_PPO = "ppo:agents/models/SRRReconfig-v0/best.zip"


def _srr_report(policies=("cg", LONG_PPO), episodes: int = 2) -> dict:
    rng = np.random.default_rng(0)
    report = {
        "env": "SRRReconfig-v0",
        "episodes": 3,
        "seed": 0,
        "env_kwargs": {"reconfigure": "both", "terrain_split": "test"},
        "policies": {},
        "traces": {},
    }
    for j, name in enumerate(policies):
        report["policies"][name] = {
            "stats": {"mean_stability_deg": _stats(20.0 + j), "episode_min_stability_deg": _stats(12.0 + j)}
        }
        report["traces"][name] = [
            {"min_stability_deg": list(20.0 + 5 * rng.standard_normal(100)), "failure": None} for _ in range(episodes)
        ]
    return report


def _traverse_report() -> dict:
    x = np.linspace(0.0, 100.0, 150)
    report = {
        "env": "HighSpeedTraverse-v0",
        "episodes": 20,
        "seed": 0,
        "env_kwargs": {"terrain": "rough", "difficulty": 0.3, "terrain_split": "test"},
        "policies": {},
        "traces": {},
    }
    for j, name in enumerate(("full_throttle", "speed_hold", "dfs", "ppo")):
        report["policies"][name] = {"stats": {"success": _stats(0.9, 0.05), "time_s": _stats(10.0 + j)}}
        fail = name == "full_throttle"
        xs = x[:100] if fail else x
        report["traces"][name] = [
            {
                "x": list(xs),
                "vx": list(5.0 + j + 0.1 * xs),
                "success": not fail,
                "failure": "body_contact" if fail else None,
            }
        ]
    return report


# ---------------------------------------------------------------------- words
def test_terrain_words_spell_out_a_replay_spec():
    assert plots.terrain_words("rough:1850624:0.3") == "rough profile, seed 1850624, difficulty 0.3"
    assert plots.terrain_words("random:7:0.7") == "random rough terrain, seed 7, difficulty 0.7"
    assert plots.terrain_words("two_ramps") == "two ramps"
    assert plots.terrain_words(make_profile("single_hill")) == "single hill"
    assert "50 m" in plots.terrain_words("rough:3:0.5:50")
    assert plots.terrain_words("data/my_profile.csv") == "profile from my_profile.csv"
    assert plots.terrain_words("features:12:0.45") == "rough profile with a feature, seed 12, difficulty 0.45"
    assert plots.terrain_words("ledges:12:0.45") == "rough profile with ledges, seed 12, difficulty 0.45"


def test_report_terrain_words_read_a_difficulty_range():
    report = {"env": "HighSpeedTraverse-v0", "env_kwargs": {"terrain": "features", "difficulty": [0.0, 0.7]}}
    assert plots.report_terrain_words(report) == "random rough profiles with features, difficulty 0 to 0.7"
    report["env_kwargs"] = {"terrain": "rough", "difficulty": 0.3}
    assert plots.report_terrain_words(report) == "random rough profiles, difficulty 0.3"
    report["env_kwargs"] = {"terrain": ["ledges", "rough", "rough"], "difficulty": [0.0, 0.7]}
    assert plots.report_terrain_words(report) == "random rough profiles with ledges or profiles, difficulty 0 to 0.7"


def test_policy_labels_are_short_wrapped_and_still_distinct():
    names = ["cg", LONG_PPO, "ppo:runs/SRRReconfig-v0__ppo__0__20250101-120000/best.zip"]
    labels = plots.policy_labels(names)
    assert labels["cg"] == "cg"
    for name in names[1:]:
        assert labels[name].startswith("ppo:…/")
        assert all(len(line) <= plots.LABEL_WIDTH for line in labels[name].split("\n"))
    assert labels[LONG_PPO].replace("\n", "") == "ppo:…/SRRReconfig-v0/best.zip"
    # Two paths that shorten alike keep enough to tell them apart.
    twins = ["ppo:a/run/best.zip", "ppo:b/run/best.zip"]
    assert len(set(plots.policy_labels(twins, width=12).values())) == 2


# ---------------------------------------------------------------------- rtg evaluate and compare
def test_evaluation_bars_shorten_a_long_policy_name_without_rotating_it(tmp_path, figures):
    report = _srr_report()
    report.pop("traces")
    (path,) = plots.plot_evaluation(report, str(tmp_path))
    _png_size(path)
    fig = figures[-1]
    assert_tick_labels_fit(fig)
    assert_axes_labelled(fig)
    for ax in _main_axes(fig):
        ticks = [t.get_text() for t in ax.get_xticklabels()]
        assert "cg" in ticks
        assert all(len(line) <= 20 for t in ticks for line in t.split("\n")), ticks
    assert "SRRReconfig-v0" in _title_text(fig) and "difficulty 0.7" in _title_text(fig)
    texts = assert_legend_entries_visible(fig)
    assert any("95" in t for t in texts) and any("IQM" in t for t in texts)


def test_stability_traces_name_the_terrain_and_the_tipover_line(tmp_path, figures):
    paths = plots.plot_evaluation(_srr_report(), str(tmp_path))
    assert len(paths) == 2
    _png_size(paths[1])
    fig = figures[-1]
    titles = [ax.get_title() for ax in _main_axes(fig)]
    assert len(titles) == 2
    for k, title in enumerate(titles):
        assert "random rough terrain" in title and "difficulty 0.7" in title and f"episode seed {k}" in title
    assert fig._suptitle is not None and "stability" in fig._suptitle.get_text()
    texts = assert_legend_entries_visible(fig)
    assert any("tipover" in t for t in texts), "the zero line is not explained"
    assert not any("\n" in t or len(t) > 40 for t in texts if t.startswith("ppo")), texts
    assert_axes_labelled(fig)


def test_speed_traces_name_the_profile_and_the_terrain_silhouette(tmp_path, figures):
    paths = plots.plot_evaluation(_traverse_report(), str(tmp_path), envelope=False)
    for path in paths:
        _png_size(path)
    bars, traces = figures[-2], figures[-1]
    assert_tick_labels_fit(bars)
    assert "random rough profiles, difficulty 0.3" in _title_text(bars)
    (panel,) = _main_axes(traces)
    assert panel.get_title().startswith("rough profile, seed ")
    assert "difficulty 0.3" in panel.get_title() and ":" not in panel.get_title().split("(")[0]
    twins = [ax for ax in traces.axes if ax is not panel]
    assert twins and twins[0].get_ylabel() == "terrain height (m)"
    texts = assert_legend_entries_visible(traces)
    assert any("terrain" in t for t in texts), "the terrain silhouette has no legend entry"
    assert any("failure" in t for t in texts), "the failure marker has no legend entry"
    assert_axes_labelled(traces)


def test_robustness_plot_labels_its_cases_and_keeps_the_legend_off_the_bars(tmp_path, figures):
    cases = ["nominal", "friction -20% (mu = 0.56)", "friction +20% (mu = 0.84)", "suspension start +-5 cm"]
    robustness = {
        case: {
            "ppo": {"success_rate": 0.95, "success_ci95": [0.85, 1.0]},
            "dfs_open_loop": {"success_rate": 0.75, "success_ci95": [0.55, 0.95]},
        }
        for case in cases
    }
    path = str(tmp_path / "traverse_robustness.png")
    assert plots.plot_robustness(robustness, path) == path
    _png_size(path)
    fig = figures[-1]
    assert_tick_labels_fit(fig)
    assert_axes_labelled(fig)
    assert assert_legend_entries_visible(fig)
    (ax,) = fig.axes
    assert "HighSpeedTraverse-v0" in ax.get_title()
    fig.canvas.draw()
    legend = _legends(fig)[0].get_window_extent()
    for bar in ax.patches:
        assert not legend.overlaps(bar.get_window_extent()), "the legend covers a bar"


# ---------------------------------------------------------------------- rtg plan
def test_plan_plot_titles_the_terrain_and_keys_its_silhouette(tmp_path, figures):
    profile = make_profile("single_hill")
    x = np.linspace(0.0, 100.0, 101)
    hi = _trajectory(x, 5.0 + 0.15 * x)
    lo = _trajectory(x[:60], 0.2 + 0.0 * x[:60], ok=False, failure="stall", failed_x=59.0)
    path = plots.plot_trajectories(profile, hi, lo, str(tmp_path / "plan"))
    assert path.endswith("plan.png")
    _png_size(path)
    fig = figures[-1]
    assert "single hill" in _title_text(fig)
    texts = assert_legend_entries_visible(fig)
    assert any("terrain" in t for t in texts)
    assert_axes_labelled(fig)


def test_point_mass_plot_shows_every_limit_it_names(tmp_path, figures):
    profile = make_profile("single_hill")
    x = np.arange(0.0, 100.05, 0.1)
    dip = 9.0 + 30.0 * ((x - 35.0) / 10.0) ** 2
    limits = {
        "contact": np.minimum(dip + 1.0, 100.0),
        "sliding": np.minimum(dip, 100.0),  # the lowest everywhere: the MVC itself
        "engine": np.full_like(x, 100.0),  # never below the plot's top
        "tipover": np.minimum(dip + 0.5, 100.0),
    }
    mvc = limits["sliding"].copy()
    v = np.minimum(mvc, 2.0 + np.sqrt(x))
    result = PointMassProfile(x=x, s=x.copy(), mvc=mvc, limits=limits, v=v, t=np.linspace(0.0, 9.6, x.size))
    overlays = {"nine-DOF maximum, slip and flight allowed": _trajectory(x[::10], 1.0 + 0.15 * x[::10])}
    path = plots.plot_point_mass(profile, result, str(tmp_path / "pm.png"), overlays)
    _png_size(path)
    fig = figures[-1]
    assert "single hill" in _title_text(fig)
    texts = assert_legend_entries_visible(fig)
    assert any(t.startswith("sliding limit") for t in texts)
    assert not any(t.startswith("engine") for t in texts), "a legend entry for a line above the plot"
    assert any("terrain" in t for t in texts)
    assert_axes_labelled(fig)


def _scan() -> dict:
    speeds = np.arange(4.0, 25.01, 0.5)
    failure = []
    for v in speeds:
        if v < 4.5 or 14.0 <= v <= 19.0 or 22.0 <= v < 24.0:
            failure.append("body_contact")
        elif v >= 24.0:
            failure.append("pitch")
        else:
            failure.append(None)
    return {
        "speed": [float(v) for v in speeds],
        "ok": [f is None for f in failure],
        "failure": failure,
        "x_reached": [80.0 if f is None else 28.0 + v for f, v in zip(failure, speeds)],
        "islands": [{"from": 14.0, "to": 19.0, "failures": ["body_contact"]}],
    }


def test_island_scan_labels_are_readable_and_the_legend_hides_no_point(tmp_path, figures):
    path = plots.plot_island_scan("two_ramps", _scan(), str(tmp_path / "islands.png"))
    _png_size(path)
    fig = figures[-1]
    (ax,) = fig.axes
    assert "two ramps" in ax.get_title()
    assert "(m/s)" in ax.get_xlabel()
    texts = assert_legend_entries_visible(fig)
    assert any("island" in t for t in texts), "the shading is not explained"
    notes = [t for t in ax.texts if t.get_text()]
    assert notes, "failures are not labelled"
    for note in notes:
        assert abs(note.get_rotation()) < 1 and note.get_fontsize() >= 7.5, note.get_text()
    assert not _overlapping(_extents(fig, notes)), "failure labels overlap"
    # No marker under the legend (points under a legend's frame look faded).
    fig.canvas.draw()
    box = _legends(fig)[0].get_window_extent()
    for collection in ax.collections:
        for px, py in collection.get_offset_transform().transform(collection.get_offsets()):
            assert not box.contains(px, py), "the legend covers a point"


def test_suspension_plot_makes_nearly_equal_trajectories_differ_visibly(tmp_path, figures):
    x = np.linspace(0.0, 100.0, 301)
    offsets = np.linspace(-0.03, 0.03, 5)
    runs = [(float(o), _trajectory(x, 8.0 + 0.13 * x + 0.4 * o * np.sin(x / 7.0), offset=o)) for o in offsets]
    path = plots.plot_suspension_states("single_hill", runs, str(tmp_path / "susp.png"))
    _png_size(path)
    fig = figures[-1]
    assert "single hill" in _title_text(fig)
    assert_axes_labelled(fig)
    texts = assert_legend_entries_visible(fig)
    assert sum("cm" in t or "nominal" in t for t in texts) >= 5
    # Some panel shows the trajectories apart: their spread takes a fifth of its height.
    best = 0.0
    for ax in _main_axes(fig):
        lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 10]
        if len(lines) < 2:
            continue
        grid = np.linspace(1.0, 99.0, 200)
        ys = np.array([np.interp(grid, ln.get_xdata(), ln.get_ydata()) for ln in lines])
        y0, y1 = ax.get_ylim()
        best = max(best, float(np.max(np.ptp(ys, axis=0))) / abs(y1 - y0))
    assert best >= 0.2, f"the trajectories' largest spread is {best:.1%} of a panel's height"


# ---------------------------------------------------------------------- rtg reproduce
def test_srr_stability_plot_explains_the_zero_line_and_the_tipover(tmp_path, figures):
    x = list(0.1 * np.arange(1, 101))
    calm = {"x": x, "min_stability_deg": list(20.0 + 5 * np.cos(np.arange(100) / 9)), "failure": None}
    tipped = {"x": x[:60], "min_stability_deg": list(np.linspace(30.0, -0.3, 60)), "failure": "tipover"}
    kept = {
        "hillside, shoulders+arm": {"cg": [calm], "fixed": [calm]},
        "hillside, arm only": {"cg": [calm], "fixed": [calm]},  # equal: the dotted one shows over the solid
        "forward descent, shoulders+arm": {"cg": [calm], "fixed": [tipped]},
    }
    path = plots.plot_srr_stability(kept, str(tmp_path / "srr_stability.png"))
    _png_size(path)
    fig = figures[-1]
    assert "SRRReconfig-v0" in _title_text(fig)
    assert [ax.get_title().split(":")[0] for ax in fig.axes] == ["Fig 17", "Fig 18", "Fig 19"]
    texts = assert_legend_entries_visible(fig)
    assert any("tipover threshold" in t for t in texts) and any("tipped over" in t for t in texts)
    assert_axes_labelled(fig)
