"""mkdocs hook: the result pages the generators write under leaderboard/ (leaderboard.md and
the scaling study's results.md / cost.md, with their figures; the learnability table, and the
legacy records' leaderboard) become pages of the site at the same paths, so the site shows
exactly what `curious-bench leaderboard` and `curious-bench scaling` wrote from the stores; the
dated notes (pre-registrations, runs) become a nav section, newest first, so every note a page
cites is one click away. Nothing is copied into docs/."""

from __future__ import annotations

import pathlib

from mkdocs.structure.files import File

ROOT = pathlib.Path(__file__).resolve().parents[1]  # the repository (this file is in tools/)
GENERATED = ("leaderboard/*/leaderboard.md", "leaderboard/scaling/*/*.md",
             "leaderboard/*/figures/*.png", "leaderboard/scaling/*/*.png",
             "leaderboard/legacy/*/leaderboard.md", "leaderboard/learnability/README.md",
             # the tables' numbers, p-values included, where the pages cite them
             "leaderboard/*/leaderboard.csv", "leaderboard/*/records.csv",
             "leaderboard/scaling/*/*.csv", "notes/*.md")
NOTES_SECTION = "Notes (dated records)"


def on_config(config):
    notes = sorted((p.relative_to(ROOT).as_posix() for p in ROOT.glob("notes/*.md")),
                   reverse=True)
    config["nav"].append({NOTES_SECTION: notes})
    return config


def on_files(files, config):
    for pattern in GENERATED:
        for path in sorted(ROOT.glob(pattern)):
            files.append(File(str(path.relative_to(ROOT)), src_dir=str(ROOT),
                              dest_dir=config["site_dir"],
                              use_directory_urls=config["use_directory_urls"]))
    return files
