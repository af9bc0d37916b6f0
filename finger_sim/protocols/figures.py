"""PNG figures of the protocols (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..quat import quat_to_mat


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, path):
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def line_plot(path, xs, ys, labels, xlabel, ylabel, title=None, styles=None, logy=False):
    """One figure, several (x, y) curves."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4.0), dpi=110)
    for i, (x, y, lab) in enumerate(zip(xs, ys, labels)):
        ax.plot(x, y, (styles or [None] * len(xs))[i] or "-", label=lab)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if any(labels):
        ax.legend(fontsize=8)
    return _save(plt, fig, path)


def bar_pairs(path, names, a, b, labels, xlabel, title=None):
    """Horizontal bars of two values per name (e.g. estimated and reference), side by side."""
    plt = _plt()
    n = len(names)
    fig, ax = plt.subplots(figsize=(6.0, 1.2 + 0.24 * n), dpi=110)
    y = np.arange(n)
    ax.barh(y - 0.2, a, height=0.4, label=labels[0])
    ax.barh(y + 0.2, b, height=0.4, label=labels[1])
    ax.set_yticks(y)
    ax.set_yticklabels(names, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    if title:
        ax.set_title(title)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


def finger_views(path, model, data, rows, titles):
    """Lateral views (x distal, y dorsal) of the posed bones at the given CSV rows."""
    plt = _plt()
    n = len(rows)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.0), dpi=110, squeeze=False)
    colours = {"pp": "#8c6d46", "mp": "#b08850", "dp": "#c9a56b", "vp_pip": "#4f7fb0", "vp_dip": "#4f7fb0"}
    for ax, r, title in zip(axes[0], rows, titles):
        for b, name in enumerate(model.body_names):
            if name not in colours or model.body_mesh[b] < 0:
                continue
            mesh = model.mesh_user[model.body_mesh[b]]
            if f"{name}_x_mm" in data:
                o = np.array([data[f"{name}_{c}_mm"][r] for c in "xyz"])
                q = np.array([data[f"{name}_q{c}"][r] for c in "wxyz"])
            else:                       # the ground body is not in the CSV: its pose is fixed
                q = model.body_q0[b]
                o = model.body_x0[b] - quat_to_mat(q) @ model.body_com[b]
            v = mesh.vertices @ quat_to_mat(q).T + o
            # pixel markers: the same picture as a scatter of tiny dots in half the time
            ax.plot(v[:, 0], v[:, 1], ",", color=colours[name])
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x mm")
        ax.set_ylabel("y mm (dorsal)")
    return _save(plt, fig, path)
