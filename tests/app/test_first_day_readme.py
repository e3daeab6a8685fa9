"""The markdown around a campaign (issue 28): its README lists only the figures it drew, and the
project README embeds only the shipped campaigns, never a user's own or a ``--baseline`` one."""

from __future__ import annotations

from pathlib import Path

from grassland.app.report.readme import (
    NO_FIGURES,
    README_BEGIN,
    README_END,
    drop_missing_figures,
    embed_in_readme,
    write_results_readme,
)


def _campaign(results: Path, name: str, drawn: tuple[str, ...]) -> Path:
    folder = results / name
    (folder / "figures").mkdir(parents=True)
    for stem in drawn:
        (folder / "figures" / f"{stem}.png").write_bytes(b"png")
    (folder / "README.md").write_text(
        f"## Campaign `{name}`\n\nheadline of {name} [tables/](tables/).\n\n"
        "### Summary per algorithm\n\n| a |\n|---|\n| 1 |\n\n### Figures\n\n"
        "![Convergence](figures/convergence_generations.png)\n\n"
        "![Performance profile](figures/performance_profile.png)\n\n### Files\n\n"
        "| file | content | formats |\n|:-----|:--------|:--------|\n"
        "| `tables/summary` | Summary | [md](tables/summary.md) |\n"
        "| `figures/convergence_generations` | Convergence | [png](figures/convergence_generations"
        ".png) |\n"
        "| `figures/performance_profile` | Profile | [png](figures/performance_profile.png) |\n"
    )
    return folder


def test_a_readme_keeps_only_the_figures_drawn(tmp_path: Path) -> None:
    some = _campaign(tmp_path, "some", ("performance_profile",))
    assert drop_missing_figures(some)
    text = (some / "README.md").read_text()
    assert "convergence_generations" not in text and "\n\n\n" not in text
    assert "![Performance profile](figures/performance_profile.png)\n\n### Files" in text
    assert "| `figures/performance_profile` |" in text and "| `tables/summary` |" in text
    assert not drop_missing_figures(some)  # nothing left to drop: the file is not rewritten
    none = _campaign(tmp_path, "none", ())
    assert drop_missing_figures(none)
    assert f"### Figures\n\n{NO_FIGURES}\n\n### Files" in (none / "README.md").read_text()
    assert not drop_missing_figures(tmp_path / "absent")


def test_the_project_readme_embeds_only_the_shipped_campaigns(tmp_path: Path) -> None:
    results = tmp_path / "results"
    for name in ("small-n8", "mine", "paper+my_algorithm"):
        _campaign(results, name, ("performance_profile", "convergence_generations"))
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n\n{README_BEGIN}\nold\n{README_END}\n\ntail\n")
    assert embed_in_readme(readme, results)
    text = readme.read_text()
    assert "headline of small-n8" in text and "Campaign `small-n8`" in text
    assert "mine" not in text and "my_algorithm" not in text
    assert "(results/small-n8/figures/performance_profile.png)" in text
    # every campaign of the folder is still in README_results.md
    index = write_results_readme(results).read_text()
    assert "headline of mine" in index and "headline of paper+my_algorithm" in index
