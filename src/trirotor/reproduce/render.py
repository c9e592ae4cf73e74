"""The report as Markdown and as one self-contained HTML page (figures embedded as data URIs)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np

from trirotor.analysis.failure import FailureAnalysis
from trirotor.files import write_text_atomic
from trirotor.reproduce.claims import Claim
from trirotor.reproduce.evidence_types import FailureTable
from trirotor.trajectory import Trajectory
from trirotor.viz import viewer

__all__ = [
    "FAILURE_COLUMNS",
    "SECTIONS",
    "claims_markdown",
    "failure_rows",
    "render_html",
    "render_markdown",
]

SECTIONS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "model": (
        "Model structure and the reaction torque",
        "State counts and relative degrees are read off the numeric model at the spinning hover; "
        "the reaction-torque test removes thrust, gravity and drag, applies random motor "
        "torques and measures the rate of change of the total angular momentum.",
        (),
    ),
    "equilibria": (
        "Equilibria: Eq. 24-26 and Eq. 29",
        "The equilibrium and the spinning relative equilibrium are solved numerically "
        "(Levenberg-Marquardt on the 16-state model), the closed forms are derived with sympy "
        "and compared symbolically with the paper's, in both reaction conventions.",
        (),
    ),
    "theorems": (
        "Theorems 1 and 2: the equilibrium set against the number of inputs",
        "dim E is the nullity of dF/d(x, u) at a true equilibrium (singular values below, "
        "left); Ishikawa-Sampei's necessary condition for LAS is dim E = number of inputs.",
        ("singular_values",),
    ),
    "controllability": (
        "Controllability of the yaw-free model (Eq. 30)",
        "Kalman and PBH ranks of the 14-state yaw-free linearization at the spinning hover, in "
        "scaled variables (singular values above, right).",
        (),
    ),
    "zero-dynamics": (
        "Relative degree and zero dynamics (Eq. 31-42)",
        "The zero dynamics of the position output at the spinning hover, over body drag and "
        "body inertia, with the presets marked; and the paper preset under h1, where the "
        "unstable zero dynamics drive a rotor speed to zero (alpha singular).",
        ("zero_dynamics_map", "h1_paper_airframe"),
    ),
    "h1-h2": (
        "h1 vs h2: basins over initial attitudes (Fig. 3-4)",
        "Each controller and airframe is run from a roll x pitch grid of initial attitudes "
        "about the hover attitude (a sweep, trirotor.sweeps: one batched call, its Zarr store "
        "in data/basin-*.zarr); a run counts as upright when it completes and ends within the "
        "stated tilt of the upright hover attitude. The maps colour each start by its outcome. "
        "Below: the paper's scenario, the spiral target switched from [0, 0, 0] to "
        "[20, 25, 30].",
        ("basins_h1_h2", "fig3_spiral_3d", "fig4_spiral"),
    ),
    "h3": (
        "h3: circle motion (Sec. 4.3, Fig. 5-6)",
        "Tracking error, the body's mean spin rate and the orbit period over the second half "
        "of the run; the movie (movie.mp4) shows the same run.",
        ("fig5_circle", "fig6_circle_3d"),
    ),
    "flies": (
        "What flies on the paper's airframe",
        "The relaxed-hover LQR about the spinning hover and output zeroing with a stabilizing "
        "outer loop, from perturbed starts and on the paper's move.",
        ("relaxed_hover_move", "relaxed_hover_move_3d", "stabilized_oz_move"),
    ),
    "failure": (
        "Rotor failure: what flight remains (trirotor, quadrotor, hexarotor)",
        "Each failure set's rotors are stopped (zero motor torque) and the degraded vehicle's "
        "hovers are searched, at rest and spinning, with no working rotor reversing "
        "(trirotor.analysis.failure, docs/failure.md). Per set: what remains on the working "
        "rotors (a true hover at rest with thrust margin, only a spinning one, or none), the "
        "hovers that exist only at zero margin or with a rotor reversed, the flown hover's spin "
        "rate, thrust tilt from the vertical and margins (smallest thrust over m g; largest "
        "rotor speed and torque over the intact hover's), what stopping the zero-thrust rotors "
        "restores, and the hover the recovery policy flies (at rest before spinning).",
        (),
    ),
}

FAILURE_COLUMNS = (
    "failed",
    "what remains",
    "notes",
    "spin (rad/s)",
    "tilt (deg)",
    "thrust margin (m g)",
    "speed, torque / hover",
    "stopping the zero-thrust rotors",
    "recovery flies",
)


def _remains(a: FailureAnalysis) -> str:
    h = a.flown
    return a.remains + ("" if h is None or a.stabilizable else " (not stabilizable)")


def _recovery(a: FailureAnalysis) -> str:
    r = a.recovery
    if r is None:
        return "nothing"
    rate = r.flown.equilibrium.yaw_rate
    how = "at rest" if r.flown is r.equilibrium else f"spinning at {rate:.4g} rad/s"
    return f"rotors {', '.join(map(str, r.working))} {how} (stopped: {list(r.failed)})"


def failure_rows(table: FailureTable) -> list[tuple[str, ...]]:
    """One row of :data:`FAILURE_COLUMNS` per failure set, formatted from the analysis."""
    rows = []
    for a in table.analyses:
        h, r = a.flown, a.restored
        numbers = (
            ("-",) * 4
            if h is None
            else (
                f"{h.equilibrium.yaw_rate:.4g}",
                f"{np.degrees(h.tilt):.3g}",
                f"{h.thrust_margin:.3g}",
                f"{h.speed_ratio:.3g}, {h.torque_ratio:.3g}",
            )
        )
        stop = [i for i in (r.failed if r else ()) if i not in a.failed]
        restores = (
            "-"
            if r is None
            else f"stop {stop}: {_remains(r)}"
            + ("" if r.flown is None else f", margin {r.flown.thrust_margin:.3g} m g")
        )
        notes = "; ".join(a.notes) or "-"
        rows.append((",".join(map(str, a.failed)), _remains(a), notes, *numbers, restores,
                     _recovery(a)))  # fmt: skip
    return rows


def _markdown_cell(text: object) -> str:
    return str(text).replace("|", "\\|")


def _failure_markdown(tables: tuple[FailureTable, ...]) -> str:
    cell = _markdown_cell
    parts = []
    for t in tables:
        parts += [f"**{t.airframe}**\n", "| " + " | ".join(FAILURE_COLUMNS) + " |"]
        parts.append("|" + "---|" * len(FAILURE_COLUMNS))
        parts += ["| " + " | ".join(map(cell, row)) + " |" for row in failure_rows(t)]
        parts.append("")
    return "\n".join(parts)


def _failure_html(tables: tuple[FailureTable, ...]) -> str:
    esc = html.escape
    head = "".join(f"<th>{esc(c)}</th>" for c in FAILURE_COLUMNS)
    return "".join(
        f'<h3>{esc(t.airframe)}</h3><table class="failure" id="failure-{esc(t.airframe)}">'
        f"<thead><tr>{head}</tr></thead><tbody>"
        + "".join(
            "<tr>" + "".join(f"<td>{esc(c)}</td>" for c in row) + "</tr>" for row in failure_rows(t)
        )
        + "</tbody></table>"
        for t in tables
    )


_VERDICT_CLASS = {
    "confirmed": "confirmed",
    "refuted": "refuted",
    "holds only for some parameters": "partial",
}


def claims_markdown(claims: list[Claim], link_prefix: str = "") -> str:
    """The claims table in Markdown (the README quotes it)."""
    cell = _markdown_cell
    rows = [
        "| paper | claim | computed | verdict | evidence |",
        "|---|---|---|---|---|",
    ]
    rows += [
        f"| {cell(c.where)} | {cell(c.statement)} | {cell(c.computed)} | **{c.verdict}** | "
        f"[{c.evidence}]({link_prefix}#{c.evidence}) |"
        for c in claims
    ]
    return "\n".join(rows) + "\n"


def render_markdown(
    path: Path,
    claims: list[Claim],
    budget: str,
    figures: set[str],
    failure: tuple[FailureTable, ...] = (),
) -> Path:
    """report.md: the claims table, then one section per kind of evidence (the rotor-failure
    section's tables from ``failure``)."""
    parts = [
        "# trirotor: the paper reproduced\n",
        f"Budget: {budget}. Every verdict below is computed from the numbers in "
        "`analysis.json`; figures are in `figures/`, trajectories in `data/`.\n",
        "## Claims\n",
        claims_markdown(claims),
    ]
    for anchor, (title, text, names) in SECTIONS.items():
        parts.append(f'<a id="{anchor}"></a>\n\n## {title}\n\n{text}\n')
        parts += [
            f"- **{c.where}** ({c.verdict}): {c.computed}" for c in claims if c.evidence == anchor
        ]
        parts.append("")
        if anchor == "failure":
            parts.append(_failure_markdown(failure))
        parts += [f"![{f}](figures/{f}.png)\n" for f in names if f in figures]
    return write_text_atomic(path, "\n".join(parts))


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
table { border-collapse: collapse; width: 100%; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.4em; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
.confirmed { background: #e3f6e3; } .refuted { background: #fbe3e3; }
.partial { background: #fff4d6; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
section { margin-top: 2em; }
"""


def _viewers(runs: dict[str, Trajectory]) -> str:
    """One interactive viewer per scenario (the libraries are included once, by the page)."""
    blocks = "".join(
        f'<h3 id="view-{html.escape(name)}">{html.escape(name)}</h3>'
        + viewer.view(traj, names=[name]).block(f"viewer-{name}")
        for name, traj in runs.items()
    )
    return (
        '<section id="viewers"><h2>The flights in 3D</h2><p>Each scenario\'s run (data/*.nc): '
        "drag to orbit, scroll to zoom, scrub or play; <code>trirotor view data/A.nc "
        "data/B.nc</code> overlays runs.</p>"
        f"{blocks}</section>"
    )


def render_html(
    path: Path,
    claims: list[Claim],
    budget: str,
    figures: Path,
    runs: dict[str, Trajectory] | None = None,
    failure: tuple[FailureTable, ...] = (),
) -> Path:
    """report.html: one page, no external resources (figures as base64 PNG data URIs, the
    viewers' libraries inlined once), with an interactive viewer of each of ``runs`` and the
    rotor-failure tables of ``failure``."""
    esc = html.escape
    rows = "\n".join(
        f'<tr class="claim {_VERDICT_CLASS[c.verdict]}" id="claim-{esc(c.id)}">'
        f"<td>{esc(c.where)}</td><td>{esc(c.statement)}</td><td>{esc(c.computed)}</td>"
        f"<td><strong>{esc(c.verdict)}</strong></td>"
        f'<td><a href="#{esc(c.evidence)}">{esc(c.evidence)}</a></td></tr>'
        for c in claims
    )
    sections = []
    for anchor, (title, text, names) in SECTIONS.items():
        items = "".join(
            f"<li><strong>{esc(c.where)}</strong> ({esc(c.verdict)}): {esc(c.computed)}</li>"
            for c in claims
            if c.evidence == anchor
        )
        images = "".join(
            f'<figure><img alt="{esc(n)}" src="data:image/png;base64,'
            f'{base64.b64encode((figures / f"{n}.png").read_bytes()).decode()}">'
            f"<figcaption>{esc(n)}.png</figcaption></figure>"
            for n in names
            if (figures / f"{n}.png").exists()
        )
        sections.append(
            f'<section id="{anchor}"><h2>{esc(title)}</h2><p>{esc(text)}</p>'
            f"<ul>{items}</ul>{_failure_html(failure) if anchor == 'failure' else ''}"
            f"{images}</section>"
        )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>trirotor: the paper reproduced</title><style>{_STYLE}</style>
{viewer.style() if runs else ""}</head>
<body><h1>trirotor: the paper reproduced</h1>
<p>Budget: {esc(budget)}. Every verdict is computed from the numbers in
analysis.json (beside this page); trajectories are in data/, the movie is movie.mp4.</p>
<h2 id="claims">Claims</h2>
<table id="claims-table"><thead><tr><th>paper</th><th>claim</th><th>computed</th>
<th>verdict</th><th>evidence</th></tr></thead>
<tbody>
{rows}
</tbody></table>
{"".join(sections)}
{_viewers(runs) + viewer.scripts() if runs else ""}
</body></html>
"""
    return write_text_atomic(path, page)
