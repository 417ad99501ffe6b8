"""The README stays short and true: every docs page linked, its job example valid, and each
number it quotes from docs/results/ or bench/results/ equal to its source; the docs pages
quote no interval that docs/results/ does not hold."""

from __future__ import annotations

import json
import re

import yaml

from ctxtree.job import parse_job

from conftest import ROOT

README = ROOT / "README.md"
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:,\d{3})*(?:\.\d+)?(?![\w.])")
SOURCE = re.compile(r"\]\(((?:docs/results|bench/results)/[^)]+)\)")
INTERVAL = re.compile(r"-?[\d,]+\.\d+ \[-?[\d,]+\.\d+, -?[\d,]+\.\d+\]")
SEEDS = re.compile(r"\d+ / \d+ of \d+")


def _section(text: str, heading: str) -> str:
    return text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]


def _source_numbers(path) -> list[float]:
    text = path.read_text()
    if path.suffix == ".json":
        out: list[float] = []

        def walk(x) -> None:
            if isinstance(x, bool):
                return
            if isinstance(x, int | float):
                out.append(float(x))
            elif isinstance(x, dict):
                for v in x.values():
                    walk(v)
            elif isinstance(x, list):
                for v in x:
                    walk(v)

        walk(json.loads(text))
        return out
    return [float(m.replace(",", "")) for m in NUMBER.findall(text)]


def _matches(quoted: str, sources: list[float]) -> bool:
    decimals = len(quoted.split(".")[1]) if "." in quoted else 0
    value = float(quoted.replace(",", ""))
    return any(round(x, decimals) == value for x in sources)


def test_readme_is_short_and_links_every_docs_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 220
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f"(docs/{page.name})" in text, f"README does not link docs/{page.name}"
    assert "(docs/results/README.md)" in text and "(bench/README.md)" in text


def test_every_number_the_readme_quotes_from_results_matches_its_source():
    """Each bullet of "Where things stand" that links a result file quotes only what that file
    holds: a table's intervals and seed counts verbatim, a JSON record's numbers at the
    quoted rounding."""
    bullets = _section(README.read_text(), "Where things stand").split("\n- ")[1:]
    checked = 0
    for bullet in bullets:
        sources = SOURCE.findall(bullet)
        assert sources, f"a bullet without its source: {bullet[:60]!r}"
        prose = " ".join(SOURCE.sub("]", bullet).split())  # link paths hold digits too
        if all(p.endswith(".md") for p in sources):
            text = " ".join((ROOT / sources[0]).read_text().split())
            quoted = INTERVAL.findall(prose) + SEEDS.findall(prose)
            assert quoted, f"nothing checkable quoted: {prose[:60]!r}"
            for q in quoted:
                assert q in text, f"{q!r} is not in {sources[0]}"
        else:
            numbers = [n for p in sources for n in _source_numbers(ROOT / p)]
            quoted = NUMBER.findall(prose.replace("500-step", ""))
            for q in quoted:
                assert _matches(q, numbers), f"{q} is not in {sources}"
        checked += len(quoted)
    assert checked >= 6


ANY_INTERVAL = re.compile(r"-?[\d,.]+ \[-?[\d,.]+, -?[\d,.]+\]")


def test_docs_pages_quote_no_interval_the_results_do_not_hold():
    """An interval in a docs page is one of docs/results/' generated ones, never typed in."""
    results = " ".join(
        " ".join(p.read_text().split()) for p in (ROOT / "docs" / "results").rglob("*.md")
    )
    for page in sorted((ROOT / "docs").glob("*.md")):
        text = " ".join(page.read_text().split())
        for quoted in ANY_INTERVAL.findall(text):
            assert quoted in results, f"docs/{page.name} quotes {quoted!r}, not in docs/results/"


def test_the_jobs_reference_is_generated_from_the_schema():
    """docs/jobs.md is what scripts/jobs_reference.py makes of the schema's docstrings now."""
    import subprocess
    import sys

    script = ROOT / "scripts" / "jobs_reference.py"
    done = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    text = (ROOT / "docs" / "jobs.md").read_text()
    for field in ("`judge_against`", "`max_episode_steps`", "`accept_no_effect`", "`seeds`"):
        assert field in text


def test_the_readme_job_example_is_a_valid_job():
    block = README.read_text().split("```yaml\n", 1)[1].split("```", 1)[0]
    job = parse_job(yaml.safe_load(block))
    assert job.name == "dummy-pendulum" and job.contexts.n == 200


def test_docs_say_nothing_about_one_machine_as_if_it_were_every_machine():
    for page in [README, *(ROOT / "docs").glob("*.md")]:
        assert "this machine's disk" not in page.read_text(), page.name
