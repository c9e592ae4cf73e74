"""Put a `trirotor reproduce` report into the repository: its claims table into the README,
report.md into docs/report.md and its figures (PNG) into docs/figures/.

    trirotor reproduce && python examples/update_readme.py [REPORT_DIR]   (default trirotor-report)

The claims table replaces the lines between the README's ``<!-- claims:begin -->`` and
``<!-- claims:end -->`` markers.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from trirotor.reproduce.claims import Claim
from trirotor.reproduce.render import claims_markdown

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- claims:begin -->", "<!-- claims:end -->"


def main(
    report: str | Path = "trirotor-report",
    readme: str | Path = ROOT / "README.md",
    docs: str | Path = ROOT / "docs",
) -> list[Path]:
    """Rewrite the README's claims table from ``report``/analysis.json; copy report and figures."""
    report, readme, docs = Path(report), Path(readme), Path(docs)
    analysis = json.loads((report / "analysis.json").read_text(encoding="utf-8"))
    if analysis["budget"] != "full":
        raise ValueError(f"{report}: a --quick report; the README quotes the full run")
    claims = [Claim(**c) for c in analysis["claims"]]
    text = readme.read_text(encoding="utf-8")
    head, sep, rest = text.partition(BEGIN)
    _, sep2, tail = rest.partition(END)
    if not (sep and sep2):
        raise ValueError(f"{readme}: missing the {BEGIN} / {END} markers")
    table = claims_markdown(claims, link_prefix="docs/report.md")
    readme.write_text(f"{head}{BEGIN}\n{table}{END}{tail}", encoding="utf-8")
    (docs / "figures").mkdir(parents=True, exist_ok=True)
    written = [readme, Path(shutil.copy(report / "report.md", docs / "report.md"))]
    for png in sorted((report / "figures").glob("*.png")):
        written.append(Path(shutil.copy(png, docs / "figures" / png.name)))
    return written


if __name__ == "__main__":
    for p in main(*sys.argv[1:2]):
        print(p)
