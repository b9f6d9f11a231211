"""Plots a person would rather look at than read (matplotlib, imported lazily).

Every figure says in its title what it shows and on what terrain, labels its axes with their
units, and has a legend entry or an annotation for every mark it draws (the terrain's
silhouette, thresholds, envelopes, failure markers); long policy names are shortened and
wrapped, never rotated into the panels.
"""

from __future__ import annotations

import os
import re
from typing import Any

import numpy as np

PLOT_FORMATS = ("png", "pdf", "svg")
"""The file types a plot may be written as (by its name's extension): the ones matplotlib writes
with no extra software (``pgf`` needs LaTeX, ``avif`` a Pillow plugin)."""

TERRAIN_COLOUR = "0.86"
"""The grey of a terrain silhouette drawn behind a plot."""
LABEL_WIDTH = 18
"""Characters a line of a policy's label may take before it is wrapped."""


def plot_path(path: str | os.PathLike) -> str:
    """The file that a plot written to ``path`` lands in: as matplotlib does, a name without an
    extension gets ``.png`` (``plots/run`` -> ``plots/run.png``)."""
    path = os.fspath(path)
    if os.path.splitext(path)[1][1:]:
        return path
    return path.rstrip(".") + ".png"


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported lazily: it is an extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str) -> str:
    """Write ``fig`` to :func:`plot_path` of ``path`` and close it; returns the path written.

    A figure made with a layout engine (``layout="constrained"``) keeps it; any other is laid
    out tightly, its legends included."""
    written = plot_path(path)
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(written, dpi=110)
    _pyplot().close(fig)
    return written


# ---------------------------------------------------------------------- words for titles and labels
def _number(text: str) -> str:
    """A spec's number as a reader writes it (``50.0`` -> ``50``)."""
    try:
        value = float(text)
    except ValueError:
        return text
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:g}"


TERRAIN_NAMES = {
    "single_hill": "single hill",
    "two_ramps": "two ramps",
    "two_ramps_thesis": "two ramps and a landing hill",
    "hill_ditch": "hill and ditch",
    "slip_hill": "slip hill",
    "ditch_hill": "ditch then hill",
    "forward_descent": "forward descent",
    "hillside": "hillside",
    "custom": "custom profile",
}
"""How the library's terrains read in a title."""


_PROFILE_WORDS = {
    "rough": "rough profile",
    "features": "rough profile with a feature",
    "ledges": "rough profile with ledges",
    "ledges_long_climbs": "rough profile with ledges and long climbs",
}
_RANDOM_WORDS = {
    "rough": "profiles",
    "random": "terrain",
    "features": "profiles with features",
    "ledges": "profiles with ledges",
    "ledges_long_climbs": "profiles with ledges and long climbs",
}
"""A random generator's words, for one of its profiles and for the profiles it draws."""


def terrain_words(name: Any) -> str:
    """A terrain's name or replay spec in words for a title: ``rough:1850624:0.3`` -> ``rough
    profile, seed 1850624, difficulty 0.3``; ``random:7:0.7`` (the SRR's) -> ``random rough
    terrain, seed 7, difficulty 0.7``; ``two_ramps`` -> ``two ramps``; a CSV path -> ``profile
    from FILE``."""
    name = str(getattr(name, "name", name))
    head, *args = name.split(":")
    args = [_number(a) for a in args]
    if head in _PROFILE_WORDS and args:
        words = [f"{_PROFILE_WORDS[head]}, seed {args[0]}"]
        if len(args) > 1:
            words.append(f"difficulty {args[1]}")
        if len(args) > 2:
            words.append(f"{args[2]} m long")
        return ", ".join(words)
    if head == "random":
        words = ["random rough terrain"]
        if args:
            words.append(f"seed {args[0]}")
        if len(args) > 1:
            words.append(f"difficulty {args[1]}")
        return ", ".join(words)
    if head == "incline":
        words = ["incline"] + ([f"{args[0]} deg"] if args else []) + ([f"{args[1]} m long"] if len(args) > 1 else [])
        return ", ".join(words)
    if head == "flat":
        return "flat ground" + (f", {args[0]} m long" if args else "")
    if head in TERRAIN_NAMES and not args:
        return TERRAIN_NAMES[head]
    if "/" in name or "\\" in name or name.lower().endswith(".csv"):
        return f"profile from {os.path.basename(name)}"
    return name.replace("_", " ")


def _env_defaults(env_id: str) -> dict[str, Any]:
    """The keyword defaults of an env id's constructor ({} where they cannot be read)."""
    try:
        import inspect

        import gymnasium as gym
        from gymnasium.envs.registration import load_env_creator

        from rough_terrain_gym import envs  # noqa: F401

        creator = load_env_creator(gym.spec(env_id).entry_point)
        return {k: p.default for k, p in inspect.signature(creator).parameters.items() if p.default is not p.empty}
    except Exception:  # noqa: BLE001  (a title falls back to fewer words, never fails a plot)
        return {}


def report_terrain_words(report: dict) -> str:
    """The terrains an evaluation report's episodes ran on, in words (``random rough profiles,
    difficulty 0.3``), from its env kwargs and the env's defaults."""
    kwargs = {**_env_defaults(report["env"]), **report.get("env_kwargs", {})}
    terrain = kwargs.get("terrain")
    generators = terrain if isinstance(terrain, (list, tuple)) else [terrain]  # a list: a mix of them
    if generators and all(isinstance(name, str) and name in _RANDOM_WORDS for name in generators):
        kind = " or ".join(dict.fromkeys(_RANDOM_WORDS[name] for name in generators))
        words = f"random rough {kind}"
        difficulty = kwargs.get("difficulty")
        if isinstance(difficulty, (list, tuple)) and len(difficulty) == 2:
            words += f", difficulty {difficulty[0]:g} to {difficulty[1]:g}"
        elif difficulty is not None:
            words += f", difficulty {difficulty:g}"
        return words
    if terrain is None:
        return ""
    return terrain_words(terrain if isinstance(terrain, str) else getattr(terrain, "name", "custom"))


def _wrap(text: str, width: int = LABEL_WIDTH) -> str:
    """``text`` broken into lines of at most ``width`` characters, after a ``/``, ``_``, ``-``,
    ``:`` or ``…`` where it can (a path or run folder has no spaces), mid-word where it must."""
    pieces = [p for p in re.split(r"(?<=[/_\-:…\s])", text) if p]
    lines: list[str] = []
    line = ""
    for piece in pieces:
        while len(piece) > width:  # a piece longer than a line: split it hard
            if line:
                lines.append(line)
                line = ""
            lines.append(piece[:width])
            piece = piece[width:]
        if len(line) + len(piece) > width and line:
            lines.append(line)
            line = ""
        line += piece
    if line:
        lines.append(line)
    return "\n".join(s.strip() for s in lines)


def _is_learned(name: str) -> bool:
    """A trained agent's name (the shipped ``ppo``, ``ALGO:PATH``), not a reference's."""
    from rough_terrain_gym.agents.evaluation import learned_prefix

    return name == "ppo" or learned_prefix(name) is not None


def _shorten(name: str, width: int) -> str:
    """A long ``ppo:PATH`` as ``ppo:…/PARENT/FILE`` (a run folder's name or a model's folder
    and file), wrapped; other names wrapped only."""
    from rough_terrain_gym.agents.evaluation import learned_prefix

    prefix = learned_prefix(name)
    if prefix is not None and len(name) > width:
        parts = [p for p in re.split(r"[/\\]", name[len(prefix) + 1 :]) if p]
        if len(parts) > 2:
            name = f"{prefix}:…/" + "/".join(parts[-2:])
    return _wrap(name, width)


def policy_labels(names: list[str], width: int = LABEL_WIDTH) -> dict[str, str]:
    """Each policy's label for a tick or legend: short names as they are; long ``ppo:PATH``
    names shortened to ``ppo:…/RUN/best.zip`` and wrapped at ``width`` characters a line. Two
    names that would shorten alike keep their whole path (wrapped)."""
    labels = {n: _shorten(n, width) for n in names}
    for n in names:
        if sum(1 for m in names if labels[m] == labels[n]) > 1:
            labels[n] = _wrap(n, width)
    return labels


def _policy_colours(names: list[str], fixed: dict[str, str]) -> dict[str, str]:
    """A colour per policy: ``fixed``'s for the references, the shipped agent's orange for the
    first PPO policy, then distinct colours for any more."""
    spare = iter(["tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:cyan", "tab:green", "black"])
    out = {}
    for name in names:
        out[name] = fixed.get(name) or next(spare, "tab:gray")
    return out


# ---------------------------------------------------------------------- shared pieces
def _ground_behind(ax: Any, profile: Any, xs: np.ndarray, colour: str = TERRAIN_COLOUR, share: float = 0.6) -> Any:
    """The terrain profile shaded behind ``ax`` on its own y axis (returned, labelled "terrain
    height (m)" in grey), scaled to fill the lower ``share`` of the panel."""
    ground = ax.twinx()
    heights = np.asarray(profile.height(xs), dtype=float)
    lo, hi = float(np.min(heights)), float(np.max(heights))
    span = max(hi - lo, 0.5)
    ground.fill_between(xs, heights, lo - span, color=colour, zorder=0, lw=0)
    ground.set_ylim(lo - 0.05 * span, lo + span / share)
    ground.set_ylabel("terrain height (m)", color="0.45")
    ground.tick_params(axis="y", colors="0.45")
    ax.set_zorder(ground.get_zorder() + 1)
    ax.patch.set_visible(False)
    return ground


def _terrain_handle(colour: str = TERRAIN_COLOUR) -> Any:
    """The legend entry of a terrain silhouette."""
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, edgecolor="0.6", label="terrain profile (height: right axis)")


def _envelope(ax: Any, xs: np.ndarray, min_traj: Any, max_traj: Any, label: str) -> None:
    """Shade between the minimum and maximum velocity trajectories where both reach."""
    span = xs <= min(max_traj.x[-1], min_traj.x[-1])
    lo = np.interp(xs[span], min_traj.x, min_traj.v)
    hi = np.interp(xs[span], max_traj.x, max_traj.v)
    ax.fill_between(xs[span], lo, hi, color="tab:green", alpha=0.15, lw=0, label=label)


def _words(failure: Any) -> str:
    """A failure's name as words (``body_contact`` -> ``body contact``)."""
    return str(failure).replace("_", " ")


# ---------------------------------------------------------------------- rtg plan
def plot_trajectories(profile: Any, max_traj: Any, min_traj: Any, path: str) -> str:
    """Figs 39–41: velocity against x for both trajectories over the terrain, the envelope
    between them shaded, airborne stretches marked, and the two actuation histories."""
    plt = _pyplot()
    fig, (ax_v, ax_q) = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    x_all = np.linspace(min(max_traj.x[0], min_traj.x[0]), profile.goal_x, 600)
    _ground_behind(ax_v, profile, x_all)
    if max_traj.x and min_traj.x:
        _envelope(ax_v, x_all, min_traj, max_traj, "envelope: every speed between the two")
    for traj, colour, name in ((max_traj, "tab:red", "maximum"), (min_traj, "tab:blue", "minimum")):
        ax_v.plot(traj.x, traj.v, color=colour, lw=2, label=f"{name}-velocity trajectory")
        flying = np.array(traj.airborne, dtype=bool)
        if flying.any():
            xs = np.array(traj.x[1:])[flying]
            vs = np.array(traj.v[1:])[flying]
            ax_v.plot(xs, vs, "o", color=colour, ms=3, label=f"{name}: a wheel off the ground in the segment")
        if traj.torque:
            ax_q.step(traj.x[:-1], traj.torque, where="post", color=colour, lw=1.5, label=f"{name}-velocity trajectory")
        if not traj.ok and traj.failed_x is not None:
            ax_v.axvline(traj.failed_x, color=colour, ls=":", lw=1.5, label=f"{name} stopped: {_words(traj.failure)}")
    handles, labels = ax_v.get_legend_handles_labels()
    ax_v.legend([*handles, _terrain_handle()], [*labels, _terrain_handle().get_label()], loc="upper left", fontsize=8)
    ax_v.set_ylabel("body speed along x (m/s)")
    ax_v.set_title(
        f"{terrain_words(profile)}: maximum- and minimum-velocity trajectories (depth-first search)", fontsize=11
    )
    ax_v.grid(alpha=0.3)
    ax_q.set_ylabel("wheel torque (N m)")
    ax_q.set_xlabel("x (m)")
    ax_q.set_title("the wheel torque each trajectory holds over each segment", fontsize=9)
    ax_q.legend(loc="lower left", fontsize=8)
    ax_q.grid(alpha=0.3)
    return _save(fig, path)


POINT_MASS_LIMITS = {
    "contact": "contact limit: wheels stay on the ground over crests",
    "sliding": "sliding limit: traction within μ N",
    "tipover": "tip-over limit",
    "engine": "engine: the speed full torque holds (not part of the MVC)",
}
"""How each limit curve of the point-mass model reads in the legend."""


def plot_point_mass(profile: Any, result: Any, path: str, overlays: dict | None = None) -> str:
    """Fig 44: the limit curves, the MVC and the time-optimal profile, over the terrain; with
    ``overlays`` ({label: trajectory}) the nine-DOF maximum trajectories beside it (Fig 45).

    A limit curve that is everywhere above the plotted speeds is left out and named in a note;
    one that coincides with the MVC is said to, since it is drawn on the MVC's band. Where the
    result says what holds its profile (``phase`` and ``active``), a strip along the bottom shows
    it: accelerating or braking at the torque or the friction limit; points on the MVC are marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 6.2))
    names = {**POINT_MASS_LIMITS, "torque": "torque limit: full drive torque less bearing damping, within μ N"}
    _ground_behind(ax, profile, np.asarray(result.x), share=0.75)
    top = max(float(np.max(result.v)) * 1.6, 5.0)
    for traj in (overlays or {}).values():
        top = max(top, float(np.max(traj.v)) * 1.15)
    mvc = np.asarray(result.mvc)
    shown = mvc < top
    ax.plot(result.x, mvc, color="k", lw=6, alpha=0.25, solid_capstyle="butt", label="maximum velocity curve (MVC)")
    off_plot = []
    for name, curve in result.limits.items():
        curve = np.asarray(curve)
        if not np.any(curve < top):
            off_plot.append(name)
            continue
        label = names.get(name, f"{name} limit")
        if name != "engine" and shown.any() and np.allclose(curve[shown], mvc[shown], rtol=0, atol=1e-6):
            label += " (the lowest everywhere: it is the MVC)"
        ax.plot(result.x, curve, lw=1.3, ls="--", label=label)
    ax.plot(
        result.x,
        result.v,
        color="tab:red",
        lw=2.5,
        label=f"point-mass time-optimal profile ({result.t[-1]:.1f} s to the goal)",
    )
    for (label, traj), colour in zip((overlays or {}).items(), ("tab:blue", "tab:purple", "tab:brown")):
        ax.plot(traj.x, traj.v, color=colour, lw=2, label=label)
    phase, active = getattr(result, "phase", None), getattr(result, "active", None)
    if phase is not None and active is not None:
        x = np.asarray(result.x, dtype=float)
        edges = np.concatenate([[x[0]], 0.5 * (x[1:] + x[:-1]), [x[-1]]])
        shades = {
            ("accelerate", "torque"): ("#fdb863", "profile accelerating at full drive torque"),
            ("accelerate", "friction"): ("#b35806", "profile accelerating at the friction limit μ N"),
            ("brake", "torque"): ("#92c5de", "profile braking at full torque"),
            ("brake", "friction"): ("#0571b0", "profile braking at the friction limit μ N"),
        }
        strip = (0.0, 0.035 * top)
        start, labelled = 0, set()
        for k in range(1, x.size + 1):  # one bar per run of points held the same way
            if k < x.size and (phase[k], active[k]) == (phase[start], active[start]):
                continue
            key = (str(phase[start]), str(active[start]))
            if key[0] != "mvc":
                colour, label = shades.get(key, ("0.6", f"profile {key[0]}: {key[1]} limit"))
                label = "_" + label if key in labelled else label  # one legend entry each
                labelled.add(key)
                ax.broken_barh([(edges[start], edges[k] - edges[start])], strip, color=colour, label=label)
            start = k
        on = np.asarray(phase) == "mvc"
        for name in sorted({str(a) for a in np.asarray(active)[on]}):
            where = on & (np.asarray(active) == name)
            label = f"profile on the MVC: the {name} limit holds it"
            ax.plot(x[where], np.asarray(result.v)[where], "o", ms=6, mfc="none", mec="k", mew=1.5, label=label)
    ax.set_ylim(0, top)
    ax.set_xlim(float(result.x[0]), float(result.x[-1]))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("speed (m/s)")
    title = f"{terrain_words(profile)}: the point mass's speed limits and time-optimal profile (Shiller and Gwo)"
    if overlays:
        title += ",\nbeside the nine-DOF vehicle's maximum-velocity trajectories"
    ax.set_title(title, fontsize=11)
    handles, labels = ax.get_legend_handles_labels()
    handles.append(_terrain_handle())
    labels.append(_terrain_handle().get_label())
    if off_plot:  # a note, not a legend entry: there is no line to show
        note = ", ".join(f"{n} limit" for n in off_plot) + f": above {top:.0f} m/s everywhere (not drawn)"
        ax.text(0.99, 0.98, note, transform=ax.transAxes, ha="right", va="top", fontsize=8, color="0.3")
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=2, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    return _save(fig, path)


FAILURE_MARKERS = {"body_contact": "x", "pitch": "^", "stall": "s", "rearward": "<", "numerical": "D"}
"""The marker of each failure in the island scan."""


def _runs(values: list) -> list[tuple[int, int]]:
    """``(start, stop)`` index ranges of consecutive equal values."""
    out = []
    start = 0
    for k in range(1, len(values) + 1):
        if k == len(values) or values[k] != values[start]:
            out.append((start, k))
            start = k
    return out


def plot_island_scan(terrain: str, scan: dict, path: str) -> str:
    """Success or failure of the traverse against take-off speed, islands shaded.

    Each run of neighbouring speeds that fail the same way is labelled once, below it, with
    where on the terrain those attempts ended."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 4.2))
    speeds = np.array(scan["speed"], dtype=float)
    ok = np.array(scan["ok"], dtype=bool)
    failures = [None if good else (f or "failed") for f, good in zip(scan["failure"], ok)]
    reached = np.array(scan.get("x_reached", [np.nan] * len(speeds)), dtype=float)
    half = 0.5 * float(np.median(np.diff(speeds))) if len(speeds) > 1 else 0.25
    for j, band in enumerate(scan["islands"]):
        label = "island of inadmissibility: fails between speeds that succeed" if j == 0 else None
        ax.axvspan(band["from"] - half, band["to"] + half, color="tab:red", alpha=0.13, lw=0, label=label)
    if ok.any():
        ax.scatter(speeds[ok], np.ones(ok.sum()), marker="o", color="tab:green", s=60, label="reaches the goal")
    for failure in dict.fromkeys(f for f in failures if f is not None):
        pick = np.array([f == failure for f in failures])
        marker = FAILURE_MARKERS.get(failure, "X")
        ax.scatter(
            speeds[pick], np.zeros(pick.sum()), marker=marker, color="tab:red", s=60, label=f"fails: {_words(failure)}"
        )
    level, last_centre = 0, -np.inf
    for start, stop in _runs(failures):
        if failures[start] is None:
            continue
        centre = 0.5 * (speeds[start] + speeds[stop - 1])
        # Labels of neighbouring runs take turns at two depths, so that they never overlap.
        level = 1 - level if centre - last_centre < 0.15 * (np.ptp(speeds) + 2 * half) else 0
        last_centre = centre
        where = reached[start:stop]
        if np.all(np.isfinite(where)):
            lo, hi = float(np.min(where)), float(np.max(where))
            at = (
                f"ended at x = {lo:.1f} m"
                if stop - start == 1 or hi - lo < 0.05
                else f"ended at x = {lo:.0f}–{hi:.0f} m"
            )
        else:
            at = ""
        ax.annotate(
            f"{_words(failures[start])}\n{at}".strip(),
            (centre, 0.0),
            textcoords="offset points",
            xytext=(0, -12 - 30 * level),
            ha="center",
            va="top",
            fontsize=8,
            color="darkred",
        )
    ax.set_yticks([0, 1], ["fails", "reaches\nthe goal"])
    ax.set_ylim(-1.25, 1.4)
    ax.set_xlim(speeds.min() - 2 * half, speeds.max() + 2 * half)
    if len(speeds) > 1 and speeds.max() - speeds.min() <= 40:
        ax.set_xticks(np.arange(np.ceil(speeds.min()), np.floor(speeds.max()) + 1, 1.0))
    ax.set_xlabel("take-off speed held (m/s)")
    ax.set_title(f"{terrain_words(terrain)}: does holding each take-off speed reach the goal?", fontsize=11)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=4, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _wheel_speed_offsets(runs: list) -> list[float | None]:
    """Each run's initial wheel vertical speed against the body, less the nominal one (the fit's
    value at zero offset), m/s; None where the stored states cannot tell."""
    try:
        from rough_terrain_gym.envs.traverse.vehicle import BODY_VY, WHEEL_VY

        offsets = np.array([o for o, _t in runs], dtype=float)
        rel = np.array([float(t.states[0][WHEEL_VY[0]] - t.states[0][BODY_VY]) for _o, t in runs])
        if len(runs) < 2 or np.ptp(offsets) == 0:
            return [None] * len(runs)
        _slope, nominal = np.polyfit(offsets, rel, 1)
        return [float(r - nominal) for r in rel]
    except Exception:  # noqa: BLE001  (a label falls back to the offset alone)
        return [None] * len(runs)


def _trajectory_panels(plt: Any, terrain: str, runs: list) -> tuple[Any, Any, Any, list]:
    """A speed panel over a difference panel, sharing x, with ``terrain`` drawn behind the speeds
    up to the runs' furthest x; returns ``(fig, ax_v, ax_d, ground legend handles)``."""
    fig, (ax_v, ax_d) = plt.subplots(
        2, 1, figsize=(11, 8), sharex=True, gridspec_kw={"height_ratios": [3, 2]}, layout="constrained"
    )
    try:
        from rough_terrain_gym.envs.traverse.terrain import make_profile

        profile = make_profile(terrain)
        x_end = max(max(t.x) for _key, t in runs) if runs else profile.goal_x
        _ground_behind(ax_v, profile, np.linspace(0.0, x_end, 600), share=0.75)
        ground = [_terrain_handle()]
    except Exception:  # noqa: BLE001  (a terrain that cannot be rebuilt here is not drawn)
        ground = []
    return fig, ax_v, ax_d, ground


def _finish_trajectory_panels(fig: Any, ax_v: Any, ax_d: Any, ground: list, path: str, legend_loc: str) -> str:
    ax_v.set_ylabel("body speed along x (m/s)")
    ax_d.set_xlabel("x (m)")
    handles, names = ax_v.get_legend_handles_labels()
    ax_v.legend(handles + ground, names + [h.get_label() for h in ground], loc=legend_loc, fontsize=8)
    for ax in (ax_v, ax_d):
        ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_suspension_states(terrain: str, runs: list, path: str) -> str:
    """Fig 28: maximum trajectories from one body state and several suspension states.

    The trajectories differ by centimetres per second, less than a line's width at the scale
    of the whole speed: the lower panel shows each one's difference from the nominal one (the
    run with the wheels unmoved; the runs' mean where there is none) on a common x grid."""
    plt = _pyplot()
    fig, ax_v, ax_d, ground = _trajectory_panels(plt, terrain, runs)
    colours = plt.get_cmap("plasma")(np.linspace(0.0, 0.8, max(len(runs), 1)))
    styles = ["-", "--", "-.", ":"]
    speeds = _wheel_speed_offsets(runs)
    labels = []
    for (offset, _traj), vy in zip(runs, speeds):
        where = "wheels unmoved (nominal)" if abs(offset) < 5e-4 else f"wheels {offset * 100:+.1f} cm"
        labels.append(where + ("" if vy is None or abs(vy) < 5e-3 else f", moving {vy:+.2f} m/s"))
    for k, ((_offset, traj), colour, label) in enumerate(zip(runs, colours, labels)):
        ax_v.plot(traj.x, traj.v, lw=1.5, color=colour, ls=styles[k % len(styles)], label=label)
    if runs:
        lo = max(min(t.x) for _o, t in runs)
        hi = min(max(t.x) for _o, t in runs)
        grid = np.linspace(lo, hi, 1000)
        curves = np.array([np.interp(grid, t.x, t.v) for _o, t in runs])
        nominal = [k for k, (o, _t) in enumerate(runs) if abs(o) < 5e-4]
        reference = curves[nominal[0]] if nominal else curves.mean(axis=0)
        against = "the nominal trajectory" if nominal else f"the mean of the {len(runs)}"
        for k, (curve, colour) in enumerate(zip(curves, colours)):
            if nominal and k == nominal[0]:
                label = "nominal (the reference)"
            else:
                label = f"{labels[k].split(',')[0]}: at most {np.max(np.abs(curve - reference)):.3f} m/s"
            ax_d.plot(grid, curve - reference, lw=1.4, color=colour, ls=styles[k % len(styles)], label=label)
        ax_d.set_title(
            f"each trajectory's speed less {against}: the differences that the upper panel's scale hides",
            fontsize=9,
        )
        ax_d.legend(loc="upper left", fontsize=8, title="largest difference", title_fontsize=8)
        ax_d.set_ylabel(f"speed less {'nominal' if nominal else 'mean'} (m/s)")
    start = f" ({runs[0][1].v[0]:.0f} m/s)" if runs and runs[0][1].v else ""
    ax_v.set_title(
        f"{terrain_words(terrain)}: maximum-velocity trajectories from one body state{start}\n"
        f"and {len(runs)} suspension states (both wheels moved up or down against the body; Fig 28)",
        fontsize=11,
    )
    return _finish_trajectory_panels(fig, ax_v, ax_d, ground, path, "upper left")


# ---------------------------------------------------------------------- rtg evaluate and compare
BAR_METRICS = {
    "SRRReconfig-v0": (
        ("mean_stability_deg", "mean stability margin (deg)"),
        ("episode_min_stability_deg", "an episode's minimum stability margin (deg)"),
    ),
    "HighSpeedTraverse-v0": (
        ("success", "success rate (fraction of episodes)"),
        ("time_s", "time to goal, successes (s)"),
    ),
}


def plot_evaluation(report: dict, plot_dir: str, envelope: bool = True) -> list[str]:
    """``rtg evaluate``'s plots: a bar chart of the key metrics with their 95 % intervals, and
    per-step traces (stability against distance for the SRR; speed against x over the DFS
    envelope for the traverse). Returns the paths written."""
    from pathlib import Path

    out = Path(plot_dir)
    out.mkdir(parents=True, exist_ok=True)
    env_id = report["env"]
    stem = env_id.split("-")[0].lower()
    paths = [str(out / f"{stem}_bars.png")]
    _plot_bars(report, BAR_METRICS.get(env_id, ()), paths[0])
    if report.get("traces"):
        paths.append(str(out / f"{stem}_traces.png"))
        if env_id == "SRRReconfig-v0":
            _plot_stability_traces(report, paths[1])
        else:
            _plot_speed_traces(report, paths[1], envelope)
    return paths


def _episodes_words(report: dict) -> str:
    n, seed = report["episodes"], report["seed"]
    seeds = f"seed {seed}" if n == 1 else f"seeds {seed}–{seed + n - 1}"
    return f"{n} held-out episode{'s' if n != 1 else ''} ({seeds})"


def _plot_bars(report: dict, metrics: tuple, path: str) -> str:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _pyplot()
    names = list(report["policies"])
    labels = policy_labels(names)
    lines = max((labels[n].count("\n") + 1 for n in names), default=1)
    width = max(4.5, 1.0 * len(names) + 1.5)
    fig, axes = plt.subplots(
        1,
        max(len(metrics), 1),
        figsize=(width * max(len(metrics), 1), 4.3 + 0.18 * lines),
        squeeze=False,
        layout="constrained",
    )
    colours = ["tab:orange" if _is_learned(n) else "tab:blue" for n in names]
    xs = np.arange(len(names))
    for ax, (key, label) in zip(axes[0], metrics):
        means, lows, highs = [], [], []
        for name in names:
            st = report["policies"][name]["stats"].get(key, {"n": 0})
            ok = st["n"] > 0
            means.append(st["mean"] if ok else 0.0)
            lows.append(st["mean"] - st["ci95_low"] if ok else 0.0)
            highs.append(st["ci95_high"] - st["mean"] if ok else 0.0)
        ax.bar(xs, means, yerr=[lows, highs], capsize=5, color=colours, alpha=0.85, ecolor="black")
        for i, name in enumerate(names):
            st = report["policies"][name]["stats"].get(key, {"n": 0})
            if st["n"]:
                ax.plot(i, st["iqm"], "D", color="white", mec="black", ms=7)
            else:
                ax.annotate("no data", (i, 0.0), textcoords="offset points", xytext=(0, 4), ha="center", fontsize=8)
        ax.set_xticks(xs, [labels[n] for n in names], rotation=0, fontsize=9)
        ax.set_ylabel(label)
        ax.set_title(re.sub(r"\s*\([^)]*\)$", "", label), fontsize=10)
        if key == "success":
            ax.set_ylim(0, 1.08)
        ax.grid(axis="y", alpha=0.3)
    where = report_terrain_words(report)
    fig.suptitle(f"{report['env']}: {_episodes_words(report)}" + (f", {where}" if where else ""), fontsize=11)
    handles = [
        Patch(color="tab:blue", alpha=0.85, label="reference policy: mean"),
        Patch(color="tab:orange", alpha=0.85, label="learned agent: mean"),
        Line2D([], [], color="black", marker="_", ms=10, lw=1.5, label="whiskers: 95 % bootstrap CI of the mean"),
        Line2D([], [], color="white", marker="D", mec="black", ms=7, lw=0, label="interquartile mean (IQM)"),
    ]
    if not any(_is_learned(n) for n in names):
        handles.pop(1)
    if all(_is_learned(n) for n in names):
        handles.pop(0)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    return _save(fig, path)


SRR_COLOURS = {"fixed": "tab:gray", "cg": "tab:blue"}
TRAVERSE_COLOURS = {
    "full_throttle": "tab:gray",
    "speed_hold": "tab:olive",
    "dfs": "tab:red",
    "point_mass": "tab:purple",
}


def _episode_terrains(report: dict, episodes: int) -> list[str]:
    """The terrain each traced episode ran on, in words (from the env's reset at the episode's
    seed); the report's general description where the env cannot tell."""
    try:
        import gymnasium as gym

        from rough_terrain_gym import envs  # noqa: F401

        env = gym.make(report["env"], **report["env_kwargs"])
        try:
            names = []
            for k in range(episodes):
                _obs, info = env.reset(seed=report["seed"] + k)
                names.append(terrain_words(info.get("terrain", getattr(env.unwrapped, "terrain", "custom"))))
            return names
        finally:
            env.close()
    except Exception:  # noqa: BLE001  (a title falls back to the general description)
        return [report_terrain_words(report)] * episodes


def _plot_stability_traces(report: dict, path: str) -> str:
    plt = _pyplot()
    names = list(report["traces"])
    labels = policy_labels(names, width=40)
    colours = _policy_colours(names, SRR_COLOURS)
    episodes = max(len(v) for v in report["traces"].values())
    terrains = _episode_terrains(report, episodes)
    fig, axes = plt.subplots(
        episodes, 1, figsize=(11, 1.2 + 2.6 * episodes), sharex=True, squeeze=False, layout="constrained"
    )
    for k, ax in enumerate(axes[:, 0]):
        for name, runs in report["traces"].items():
            if k >= len(runs):
                continue
            s = runs[k]["min_stability_deg"]
            dist = 0.1 * np.arange(1, len(s) + 1)  # the env drives 10 cm a step
            ax.plot(dist, s, lw=1.6, color=colours[name], label=labels[name])
            if runs[k].get("failure") and len(s):
                ax.plot(dist[-1], s[-1], "X", color=colours[name], ms=9, mec="black")
                ax.annotate(
                    _words(runs[k]["failure"]), (dist[-1], s[-1]), textcoords="offset points", xytext=(6, 4), fontsize=8
                )
        ax.axhline(0.0, color="tab:red", lw=1.2, ls="--", label="0 deg: tipover threshold")
        ax.set_ylim(bottom=min(ax.get_ylim()[0], -2.0))
        ax.set_ylabel("min stability\nmargin (deg)")
        ax.set_title(f"{terrains[k]} (episode seed {report['seed'] + k})", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("distance driven (m)")
    fig.suptitle(
        f"{report['env']}: the smallest force-angle stability margin at each step, the first {episodes} of the "
        "held-out episodes",
        fontsize=11,
    )
    handles, texts = {}, {}
    for ax in axes[:, 0]:
        for h, t in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(t, h)
            texts.setdefault(t, t)
    fig.legend(list(handles.values()), list(texts), loc="outside lower center", ncol=min(len(handles), 4), fontsize=8)
    return _save(fig, path)


def _plot_speed_traces(report: dict, path: str, envelope: bool) -> str:
    import gymnasium as gym
    from matplotlib.lines import Line2D

    from rough_terrain_gym import envs  # noqa: F401
    from rough_terrain_gym.planners.dfs import DepthFirstPlanner

    plt = _pyplot()
    names = list(report["traces"])
    labels = policy_labels(names, width=40)
    colours = _policy_colours(names, TRAVERSE_COLOURS)
    episodes = max(len(v) for v in report["traces"].values())
    fig, axes = plt.subplots(
        episodes, 1, figsize=(11, 1.4 + 3.2 * episodes), sharex=False, squeeze=False, layout="constrained"
    )
    env = gym.make(report["env"], **report["env_kwargs"])
    failed = False
    for k, ax in enumerate(axes[:, 0]):
        env.reset(seed=report["seed"] + k)
        base = env.unwrapped
        if envelope:
            # From the episode's own start and at the env's control interval, so that the upper
            # edge is the trajectory the dfs policy replays; the lower edge's crawl is planned
            # on a coarser grid (it is hundreds of physics steps a segment).
            start = base.sim.get_state()
            common = {"dt": base.dt, "initial_state": start, "control_steps": base.substeps}
            hi = DepthFirstPlanner(base.params, base.profile, 600, 80, **common).plan("max")
            lo = DepthFirstPlanner(base.params, base.profile, 300, 40, **common).plan("min")
            _envelope(
                ax, np.linspace(0.0, base.profile.goal_x, 400), lo, hi, "DFS envelope: minimum to maximum velocity"
            )
        for name, runs in report["traces"].items():
            if k < len(runs):
                run = runs[k]
                ax.plot(run["x"], run["vx"], lw=1.5, color=colours[name], label=labels[name])
                if not run["success"] and run["x"]:
                    failed = True
                    ax.plot(run["x"][-1], run["vx"][-1], "X", color=colours[name], ms=9, mec="black")
                    ax.annotate(
                        _words(run["failure"] or "stopped"),
                        (run["x"][-1], run["vx"][-1]),
                        textcoords="offset points",
                        xytext=(6, 4),
                        fontsize=8,
                    )
        _ground_behind(ax, base.profile, np.linspace(0.0, base.profile.goal_x, 600), share=0.6)
        ax.axvline(base.profile.goal_x, color="k", lw=1, ls=":")
        ax.set_ylabel("speed along x (m/s)")
        ax.set_xlabel("x (m)")
        ax.set_title(f"{terrain_words(base.profile)} (episode seed {report['seed'] + k})", fontsize=9)
        ax.grid(alpha=0.3)
    env.close()
    fig.suptitle(
        f"{report['env']}: forward speed against position, the first {episodes} of the held-out episodes", fontsize=11
    )
    handles, texts = {}, []
    for ax in axes[:, 0]:
        for h, t in zip(*ax.get_legend_handles_labels()):
            if t not in handles:
                handles[t] = h
                texts.append(t)
    extra = [_terrain_handle(), Line2D([], [], color="k", lw=1, ls=":", label="goal")]
    if failed:
        extra.append(Line2D([], [], color="0.5", marker="X", mec="black", ms=9, lw=0, label="episode ended in failure"))
    fig.legend(
        [*handles.values(), *extra],
        [*texts, *(h.get_label() for h in extra)],
        loc="outside lower center",
        ncol=4,
        fontsize=8,
    )
    return _save(fig, path)


ROBUSTNESS_NAMES = {
    "ppo": "PPO agent (closed loop: acts on what it senses)",
    "dfs_open_loop": "DFS plan for the nominal car and start, replayed open loop",
}


def _case_words(case: str) -> str:
    """A robustness case's label for a tick: ``mu`` as μ, ``+-`` as ±, wrapped."""
    text = case.replace("+-", "±").replace("mu =", "μ =").replace("%", " %")
    head, paren, rest = text.partition(" (")
    return _wrap(head, 24) + (f"\n({rest}" if paren else "")


def plot_robustness(robustness: dict, path: str) -> str:
    """Success rate with its 95 % interval, PPO beside the open-loop DFS replay, per perturbation."""
    from matplotlib.lines import Line2D

    plt = _pyplot()
    cases = list(robustness)
    names = list(robustness[cases[0]])
    width = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=(11, 4.8))
    colours = {"ppo": "tab:orange", "dfs_open_loop": "tab:red"}
    for j, name in enumerate(names):
        xs = np.arange(len(cases)) + (j - (len(names) - 1) / 2) * width
        rates = np.array([robustness[c][name]["success_rate"] for c in cases])
        lows = rates - np.array([robustness[c][name]["success_ci95"][0] for c in cases])
        highs = np.array([robustness[c][name]["success_ci95"][1] for c in cases]) - rates
        label = ROBUSTNESS_NAMES.get(name, name)
        ax.bar(xs, rates, width, yerr=[lows, highs], capsize=4, label=label, color=colours.get(name), alpha=0.85)
        for x, rate in zip(xs, rates):
            ax.annotate(f"{rate:.0%}", (x, 0.02), ha="center", va="bottom", fontsize=8, color="white", weight="bold")
    ax.set_xticks(np.arange(len(cases)), [_case_words(c) for c in cases], fontsize=9)
    ax.set_xlabel("the car or its start, perturbed from the nominal one the DFS plan was made for")
    ax.set_ylabel("success rate (fraction of profiles)")
    ax.set_ylim(0, 1.08)
    try:
        from rough_terrain_gym.agents.compare import TRAVERSE_ENV_KWARGS

        where = report_terrain_words({"env": "HighSpeedTraverse-v0", "env_kwargs": TRAVERSE_ENV_KWARGS})
    except Exception:  # noqa: BLE001
        where = "random rough profiles"
    ax.set_title(f"HighSpeedTraverse-v0, held-out {where}: success of closed-loop PPO and the open-loop DFS plan")
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="black", marker="_", ms=10, lw=1.5))
    labels.append("whiskers: 95 % bootstrap CI")
    ax.legend(handles, labels, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=3, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


# ---------------------------------------------------------------------- rtg reproduce
SRR_STABILITY_PANELS = (
    ("hillside, shoulders+arm", "Fig 17: hillside, shoulders and arm reconfigure"),
    ("hillside, arm only", "Fig 18: hillside, arm only reconfigures"),
    ("forward descent, shoulders+arm", "Fig 19: steepening forward descent, shoulders and arm"),
)
"""The cases of :func:`plot_srr_stability`'s panels (keys of ``rtg reproduce``'s runs) and their titles."""


def plot_srr_stability(kept: dict, path: str) -> str:
    """Thesis Figs 17–19: the minimum stability margin along the path, reconfiguring (CG)
    against the fixed configuration, one panel per case of :data:`SRR_STABILITY_PANELS`.

    ``kept`` maps a case to ``{"cg": [run], "fixed": [run]}``, each run a dict with ``x`` (m),
    ``min_stability_deg`` and ``failure`` (what ``rtg reproduce`` keeps); cases it lacks are
    left out."""
    from matplotlib.lines import Line2D

    plt = _pyplot()
    panels = [(case, title) for case, title in SRR_STABILITY_PANELS if case in kept]
    fig, axes = plt.subplots(
        1, max(len(panels), 1), figsize=(14, 4.8), sharey=True, squeeze=False, layout="constrained"
    )
    failed = False
    for ax, (case, title) in zip(axes[0], panels):
        for policy, style, colour, name in (
            ("cg", "-", "tab:blue", "reconfiguring (CG optimizer)"),
            ("fixed", ":", "tab:orange", "fixed configuration"),
        ):
            if not kept[case].get(policy):
                continue
            run = kept[case][policy][0]
            ax.plot(run["x"], run["min_stability_deg"], style, color=colour, lw=2, label=name)
            if run["failure"]:
                failed = True
                ax.plot(run["x"][-1], run["min_stability_deg"][-1], "X", color="tab:red", ms=10, mec="black")
                ax.annotate(
                    _words(run["failure"]),
                    (run["x"][-1], run["min_stability_deg"][-1]),
                    textcoords="offset points",
                    xytext=(6, 6),
                    color="tab:red",
                )
        ax.axhline(0.0, color="tab:red", lw=1.2, ls="--", label="0 deg: tipover threshold")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("distance along the path (m)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("min force-angle stability margin (deg)")
    fig.suptitle(
        "SRRReconfig-v0 (thesis §2.7): the smallest stability margin along the path, reconfiguring against fixed",
        fontsize=11,
    )
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if failed:
        handles.append(Line2D([], [], color="tab:red", marker="X", mec="black", ms=10, lw=0))
        labels.append("the episode ends: the rover tipped over")
    fig.legend(handles, labels, loc="outside lower center", ncol=len(handles), fontsize=9)
    return _save(fig, path)


def plot_body_speeds(terrain: str, runs: list, path: str) -> str:
    """Fig 29: maximum trajectories from one suspension state and several initial body speeds,
    ``runs`` ``[(start speed m/s, Trajectory)]``. The lower panel is their spread (fastest less
    slowest) on a common x grid, where they converge to a band."""
    plt = _pyplot()
    fig, ax_v, ax_d, ground = _trajectory_panels(plt, terrain, runs)
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, max(len(runs), 1)))
    for (speed, traj), colour in zip(runs, colours):
        end = "" if traj.ok else f", failed at x = {traj.failed_x:.1f} m ({_words(traj.failure)})"
        ax_v.plot(traj.x, traj.v, lw=1.5, color=colour, label=f"from {speed:g} m/s{end}")
    if len(runs) > 1:
        lo = max(min(t.x) for _v, t in runs)
        hi = min(max(t.x) for _v, t in runs)
        grid = np.linspace(lo, hi, 1000)
        curves = np.array([np.interp(grid, t.x, t.v) for _v, t in runs])
        spread = curves.max(axis=0) - curves.min(axis=0)
        ax_d.plot(grid, spread, lw=1.6, color="black")
        ax_d.set_title(
            f"spread of the {len(runs)} (fastest less slowest): {spread[0]:.2f} m/s at x = {grid[0] + 0.0:.0f} m, "
            f"{spread[-1]:.2f} m/s at x = {grid[-1]:.0f} m",
            fontsize=9,
        )
    ax_d.set_ylabel("spread (m/s)")
    ax_v.set_title(
        f"{terrain_words(terrain)}: maximum-velocity trajectories from one suspension state\n"
        f"and {len(runs)} initial body speeds (Fig 29)",
        fontsize=11,
    )
    return _finish_trajectory_panels(fig, ax_v, ax_d, ground, path, "lower right")


# ---------------------------------------------------------------------- rtg plan --between
def plot_between(profile: Any, max_traj: Any, min_traj: Any, between: Any, path: str) -> str:
    """Fig 34 (and Fig 31's island): the profiles between the maximum and minimum trajectories,
    each as the speed it actually held, survivors and failures told apart; below, how far each
    weight w got along the path, as a traversability picture."""
    plt = _pyplot()
    fig, (ax_v, ax_w) = plt.subplots(2, 1, figsize=(11, 8), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    x_all = np.linspace(min(max_traj.x[0], min_traj.x[0]), profile.goal_x, 600)
    _ground_behind(ax_v, profile, x_all)
    _envelope(ax_v, x_all, min_traj, max_traj, "between the two trajectories")
    ax_v.plot(max_traj.x, max_traj.v, color="tab:red", lw=2.2, label="maximum-velocity trajectory")
    ax_v.plot(min_traj.x, min_traj.v, color="tab:blue", lw=2.2, label="minimum-velocity trajectory")
    survived = failed = False
    for run in between.runs:
        colour = "tab:green" if run.ok else "0.3"
        label = None
        if run.ok and not survived:
            label, survived = "profile between them: reaches the goal", True
        elif not run.ok and not failed:
            label, failed = "profile between them: fails (marker: how)", True
        ax_v.plot(run.x, run.v, color=colour, lw=0.9, ls="-" if run.ok else "--", label=label)
        if not run.ok:
            marker = FAILURE_MARKERS.get(run.failure, "X")
            ax_v.plot(run.x[-1], run.v[-1], marker, color="tab:red", ms=7)
    shown = []
    for run in between.runs:
        if not run.ok and run.failure not in shown:
            shown.append(run.failure)
            ax_v.plot(
                [], [], FAILURE_MARKERS.get(run.failure, "X"), color="tab:red", label=f"fails: {_words(run.failure)}"
            )
    handles, labels = ax_v.get_legend_handles_labels()
    ax_v.legend([*handles, _terrain_handle()], [*labels, _terrain_handle().get_label()], loc="upper left", fontsize=8)
    ax_v.set_ylabel("body speed along x (m/s)")
    ax_v.grid(alpha=0.3)
    survivors = sum(run.ok for run in between.runs)
    ax_v.set_title(
        f"{terrain_words(profile)}: {survivors} of {len(between.runs)} speed profiles between the maximum and "
        "minimum trajectories\nreach the goal (v = v_min + w (v_max - v_min), tracked by a speed controller)",
        fontsize=11,
    )
    runs = [between.min_run, *between.runs, between.max_run]
    for run in runs:
        end = float(run.x[-1]) if run.x.size else 0.0
        colour = "tab:green" if run.ok else "tab:red"
        ax_w.plot([x_all[0], min(end, profile.goal_x)], [run.weight, run.weight], color=colour, lw=2.5)
        if not run.ok:
            ax_w.plot(end, run.weight, FAILURE_MARKERS.get(run.failure, "X"), color="tab:red", ms=7)
    ax_w.plot([], [], color="tab:green", lw=2.5, label="reaches the goal")
    ax_w.plot([], [], color="tab:red", lw=2.5, label="fails where the line ends (marker as above)")
    for band in between.islands:
        ax_w.axhspan(
            band["from"] - 0.5 / (len(runs) - 1), band["to"] + 0.5 / (len(runs) - 1), color="tab:red", alpha=0.1
        )
    if between.islands:
        ax_w.plot([], [], color="tab:red", alpha=0.1, lw=8, label="island of inadmissibility: fails between survivors")
    ax_w.set_ylabel("w (0: minimum, 1: maximum)")
    ax_w.set_xlabel("x (m)")
    ax_w.set_ylim(-0.05, 1.05)
    ax_w.set_title("how far along the path each profile got (w = 0 and 1: the trajectories replayed)", fontsize=9)
    ax_w.legend(loc="lower left", fontsize=8)
    ax_w.grid(alpha=0.3)
    return _save(fig, path)


def _car_outline(ax: Any, state: np.ndarray, params: Any, colour: str, label: str | None = None) -> None:
    """The body box and both wheels of the planar car at ``state`` (Fig 33's snapshots)."""
    from matplotlib.patches import Circle, Polygon

    x, y, phi = float(state[0]), float(state[1]), float(state[2])
    c, s = np.cos(phi), np.sin(phi)
    hl, hh = 0.5 * params.body_length, 0.5 * params.body_height
    corners = np.array([(-hl, -hh), (hl, -hh), (hl, hh), (-hl, hh)])
    world = np.column_stack([x + c * corners[:, 0] - s * corners[:, 1], y + s * corners[:, 0] + c * corners[:, 1]])
    ax.add_patch(Polygon(world, closed=True, fill=False, ec=colour, lw=1.2, label=label))
    for offset in (6, 12):  # front, rear wheel centres in the state
        ax.add_patch(Circle((state[offset], state[offset + 1]), params.wheel_radius, fill=False, ec=colour, lw=1.0))


def plot_com_paths(profile: Any, between: Any, path: str) -> str:
    """Figs 32–33: the body's centre-of-mass path over the terrain for the maximum and minimum
    trajectories and for one failing profile between them (one that landed on its rear wheel
    only and pitched over, where there is one), with the car drawn where that profile landed
    and where it failed."""
    plt = _pyplot()
    params = between.params
    failing = [run for run in between.runs if not run.ok]
    island = next((run for run in failing if run.rear_landing_flip), failing[0] if failing else None)
    fig, ax = plt.subplots(figsize=(14, 3.4))
    x_all = np.linspace(float(profile.x[0]), profile.goal_x, 2000)
    ground = np.asarray(profile.height(x_all), dtype=float)
    ax.fill_between(x_all, ground, ground.min() - 1.0, color=TERRAIN_COLOUR, lw=0)
    ax.plot(x_all, ground, color="0.5", lw=1.0, label="terrain profile")
    for run, colour, name in (
        (between.max_run, "tab:red", "maximum trajectory"),
        (between.min_run, "tab:blue", "minimum trajectory"),
        (island, "black", None if island is None else f"profile w = {island.weight:.3f}"),
    ):
        if run is None:
            continue
        end = "" if run.ok else f": fails by {_words(run.failure)} at x = {run.failed_x:.1f} m"
        ax.plot(run.x, run.y, color=colour, lw=1.6, label=f"{name} (centre of mass){end}")
        for landing in run.landings:
            ax.plot(landing.x, np.interp(landing.x, run.x, run.y), "o", color=colour, ms=4)
    ax.plot([], [], "o", color="0.3", ms=4, label="landings after a flight")
    if island is not None:
        if island.landings:
            last = island.landings[-1]
            k = int(np.argmin(np.abs(island.x - last.x)))
            _car_outline(
                ax,
                island.states[k],
                params,
                "0.35",
                label=f"w = {island.weight:.3f} landing: {last.as_json()['wheels']} wheel(s) first",
            )
        _car_outline(ax, island.states[-1], params, "tab:red", label=f"w = {island.weight:.3f} at its failure")
    paths = [run.y for run in (between.max_run, between.min_run, island) if run is not None and run.y.size]
    top = max(float(np.max(y)) for y in paths) if paths else float(ground.max())
    ax.set_xlim(x_all[0], x_all[-1])
    ax.set_ylim(float(ground.min()) - 0.5, top + 1.5)
    ax.set_aspect("equal", adjustable="box")  # true shape: the car drawn to scale
    ax.set_xlabel("x (m)")
    ax.set_ylabel("height (m)")
    ax.set_title(
        f"{terrain_words(profile)}: centre-of-mass paths of the maximum and minimum trajectories and of a profile "
        "between them",
        fontsize=11,
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.5), ncol=2, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    return _save(fig, path)
