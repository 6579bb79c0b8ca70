"""Figure for docs/physics.md: the ball and the cushion nose in cross-section at the moment of
contact, with the contact normal of each geometry (params.CUSHION_GEOMETRIES).

    python benchmarks/plot_contact_geometry.py [--out docs/contact_geometry.png]

The section is the vertical plane through the ball's centre normal to the rail (for a jaw: through
the jaw's centre and the ball's). Units are mm; the cushion profile below the nose is schematic.
"""

from __future__ import annotations

import argparse

import numpy as np

from ninepool_ti.physics.params import DEFAULT


def _panel(ax, title, d_edge, normal_from, tilt_label, jaw_r=0.0):
    """One section: nose edge at x = 0, height h; ball centre at x = d_edge, height R; the
    normal drawn from ``normal_from`` (x, z) through the centre."""
    import matplotlib.patches as mp

    R = DEFAULT.ball.R * 1e3
    h = DEFAULT.cushion_height * 1e3
    cx, cz = d_edge, R
    # Cushion: the nose edge at (0, h), face sloping back under it to the cloth.
    ax.add_patch(mp.Polygon([(0, h), (-14, h + 6), (-40, h + 6), (-40, 0), (-9, 0)], fc="#2e7d32"))
    if jaw_r > 0:
        ax.plot([-jaw_r, -jaw_r], [0, h + 6], ls=":", c="k", lw=0.8)
        ax.annotate("jaw centre", (-jaw_r, h), (-jaw_r - 2, h + 12), fontsize=7, ha="right")
    ax.add_patch(mp.Circle((cx, cz), R, fc="#f5f5f5", ec="k", lw=1))
    ax.axhline(0, c="#795548", lw=2)
    ax.plot([cx], [cz], "k+", ms=6)
    ax.plot([0], [h], "ro", ms=4)
    fx, fz = normal_from
    n = np.array([cx - fx, cz - fz]) / np.hypot(cx - fx, cz - fz)
    p = np.array([cx, cz]) - R * n  # the contact point the impact model uses
    ax.plot([fx, cx + 0.6 * R * n[0]], [fz, cz + 0.6 * R * n[1]], c="#1565c0", lw=1.2)
    ax.annotate(
        "",
        (cx + 0.6 * R * n[0], cz + 0.6 * R * n[1]),
        (cx, cz),
        arrowprops=dict(arrowstyle="->", color="#1565c0", lw=1.5),
    )
    ax.plot([p[0]], [p[1]], "o", mfc="none", mec="#1565c0", ms=6)
    ax.plot([cx, cx + 1.3 * R], [cz, cz], c="grey", lw=0.6, ls="--")
    ax.text(cx + 0.1 * R, cz - 0.55 * R, tilt_label, fontsize=7, color="#1565c0")
    ax.plot([0, cx], [-3, -3], c="k", lw=0.6)
    ax.text(cx / 2, -7, f"{d_edge:.2f}", fontsize=7, ha="center")
    ax.set_title(title, fontsize=8)
    ax.set_xlim(-45, 2.5 * R)
    ax.set_ylim(-10, 2 * R + 8)
    ax.set_aspect("equal")
    ax.axis("off")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/contact_geometry.png")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    R = DEFAULT.ball.R * 1e3
    h = DEFAULT.cushion_height * 1e3
    dz = h - R
    rj = 20.95  # pooltool 0.6.0's corner jaw radius (mm)
    d_ex = np.sqrt(R * R - dz * dz)
    fig, axs = plt.subplots(1, 3, figsize=(9.6, 3.0), dpi=90)
    t_pt = np.degrees(np.arctan(dz / R))
    t_ex = np.degrees(np.arcsin(dz / R))
    t_jaw = np.degrees(np.arctan(dz / (R + rj)))
    _panel(axs[0], "rail, pooltool 0.6.0 (default)", R, (0, h), f"tan θ = (h−R)/R\nθ = {t_pt:.2f}°")
    _panel(axs[1], "rail or jaw, exact", d_ex, (0, h), f"sin θ = (h−R)/R\nθ = {t_ex:.2f}°")
    _panel(
        axs[2],
        "corner jaw, pooltool 0.6.0 (default)",
        R,
        (-rj, h),
        f"tan θ = (h−R)/(R+r)\nθ = {t_jaw:.2f}°",
        jaw_r=rj,
    )
    fig.text(
        0.5,
        0.02,
        "red: nose edge (height h); +: ball centre; blue: contact normal and the contact point "
        "R along it; lengths in mm",
        ha="center",
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
