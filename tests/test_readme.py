"""The README's two quick-start commands are the ones CI runs and the ones a newcomer copies."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.strip()]


def test_readme_starts_with_two_commands_and_ci_runs_the_test_one() -> None:
    setup_and_demo, tests = quick_start()
    assert setup_and_demo.endswith("agv demo") and "pytest" in tests
    assert tests in (ROOT / ".ci" / "run").read_text().splitlines()
