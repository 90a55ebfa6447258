#!/usr/bin/env python
"""docs/paper-results.md from the `spsim compare` folders of scripts/reproduce_paper.sh.

    python scripts/paper_report.py OUT --seconds S --command CMD

Reads OUT/<test>/compare.csv, puts our figures beside the paper's (section 10),
copies the plots to docs/paper-results/ and links them; then test 1's shapes at any
orientation, OUT/shapes_translation.md (``scripts/shapes_translation.py``).
"""

import argparse
import csv
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
METHODS = ("sp", "pic", "egak")

# test folder -> (title, [(figure, metric column(s), what the paper says)])
TESTS = {
    "test1_cruciform": (
        "Test 1: moving cruciform (60², t = 7.08), fig. 7",
        [
            ("L1 of the cross's fraction", "fraction_l1", 'SP: "exact" (0)'),
            ("mixed cells", "mixed_cells", "exact translation: see `mixed_cells_exact`"),
            ("exact mixed cells", "mixed_cells_exact", ""),
            ("density min", "density_min", "1 (monotone)"),
            ("density max", "density_max", "10 (monotone)"),
        ],
    ),
    "test2_steady_shock": (
        "Test 2: steady shock (100 × 4, t = 10), fig. 8",
        [
            (
                "shock position (first x where ρ < 1.5)",
                "shock_position",
                "40 (exact); SP ≈ EGAK, PIC worse",
            ),
            ("plateau std, 24 ≤ x ≤ 38", "plateau_std", "SP as flat as EGAK"),
            ("overshoot, (max ρ − 2) / 2", "overshoot", ""),
            ("L1 of the density", "density_l1", ""),
        ],
    ),
    "test3_point_explosion": (
        "Test 3: point explosion (rz 100², t = 100), figs. 9–11",
        [
            ("front radius", "front_radius", "Sedov 2.180"),
            ("shell spread (max − min), 0.3–0.85 R", "shell_spread", "SP ≈ EGAK, PIC larger"),
            ("shell std", "shell_std", ""),
        ],
    ),
    "test4_converging_shell": (
        "Test 4: converging shell (rz 110², t = 0.5), fig. 13",
        [
            (
                "largest mean gas density",
                "max_gas_mean_density",
                "SP 16.03, EGAK 16.49; ≈ 25 converged (1D)",
            ),
            ("its time", "time_of_max_gas_mean_density", "SP 0.368, EGAK 0.369"),
            ("particles initial", "particles_initial", ""),
            ("most particles", "particles_max", ""),
            (
                "particles at the largest density",
                "particles_at_max_gas_mean_density",
                "falls as the materials compress",
            ),
        ],
    ),
}
ALWAYS = [("status", "status", ""), ("cycles", "cycles", ""), ("wall s", "wall_seconds", "")]


def read_rows(path: Path) -> dict[str, dict[str, str]]:
    """compare.csv by method (empty when the file is missing)."""
    if not path.is_file():
        return {}
    with open(path, newline="", encoding="utf-8") as file:
        return {row["method"]: row for row in csv.DictReader(file)}


def shown(text: str) -> str:
    """A csv value as a table cell: numbers to 4 significant digits."""
    if text == "":
        return "–"
    try:
        value = float(text)
    except ValueError:
        return text
    return str(int(value)) if value.is_integer() and abs(value) < 1e9 else f"{value:.4g}"


def section(folder: Path, title: str, figures, images: Path) -> list[str]:
    """One test's table, its problems and its plots."""
    rows = read_rows(folder / "compare.csv")
    lines = [f"## {title}", ""]
    if not rows:
        return lines + [f"No results: {folder / 'compare.csv'} is missing.", ""]
    lines += ["| figure | paper | " + " | ".join(METHODS) + " |",
              "|---|---|" + "---|" * len(METHODS)]  # fmt: skip
    for name, column, paper in figures + ALWAYS:
        cells = [shown(rows.get(m, {}).get(column, "")) for m in METHODS]
        lines.append(f"| {name} | {paper} | " + " | ".join(cells) + " |")
    reasons = [f"- {m}: {rows[m]['reason']}" for m in METHODS if rows.get(m, {}).get("reason")]
    lines += ["", *reasons] if reasons else []
    for plot in sorted(folder.glob("*.png")):
        target = images / f"{folder.name}-{plot.name}"
        shutil.copyfile(plot, target)
        lines += ["", f"![{folder.name} {plot.stem}]({images.name}/{target.name})"]
    return lines + [""]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the folder reproduce_paper.sh wrote")
    parser.add_argument("--seconds", type=int, required=True, help="the script's wall time")
    parser.add_argument("--command", required=True, help="the command that was run")
    args = parser.parse_args()
    images = DOCS / "paper-results"
    images.mkdir(parents=True, exist_ok=True)
    minutes, seconds = divmod(args.seconds, 60)
    lines = [
        "# The paper's four tests: our figures beside the paper's",
        "",
        f"Made by `{args.command}` (from the root of a clone) in {minutes} min {seconds} s "
        "wall time on the 2-core development machine; every number below is from the "
        f"`compare.csv` files it wrote under `{args.out}/`, and each test's `compare.md` "
        "there explains every column. The paper (section 10) gives figures for tests 2 and "
        "4 and judges tests 1 and 3 by eye.",
        "",
    ]
    for name, (title, figures) in TESTS.items():
        lines += section(args.out / name, title, figures, images)
    shapes = args.out / "shapes_translation.md"
    lines += [
        "## Test 1 at any orientation: rotated crosses, a disc, an L (60² and 120², t = 7.08)",
        "",
        "Made by `python scripts/shapes_translation.py`: test 1's cross rotated about its "
        "centre, a disc of radius 1.5 and an L with its concave corner rotated by 20°, "
        "each moving at u = (1, 1); the L1 of the shape's fraction against its exact "
        "translation, the mixed cells (fraction in (1e-9, 1 − 1e-9)) with the exact "
        "solution's in brackets, the cells mixed where the exact solution is pure "
        "(smeared) and pure where it is mixed (lost), the density's range over the run. "
        "The paper has no such test; `docs/sp-method.md` discusses the figures.",
        "",
        *(shapes.read_text(encoding="utf-8").splitlines() if shapes.exists()
          else ["(not run: OUT/shapes_translation.md is missing)"]),
        "",
    ]  # fmt: skip
    (DOCS / "paper-results.md").write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {DOCS / 'paper-results.md'}")


if __name__ == "__main__":
    main()
