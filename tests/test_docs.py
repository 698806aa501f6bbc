"""The guides' commands parse against the CLI they document, and each guide opens with a command."""

import re
import shlex
from pathlib import Path

import pytest

from conceptact.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
GUIDES = ["README.md", *(f"docs/{n}.md" for n in ("annotate", "train-and-evaluate", "study", "lerobot", "sim"))]


def commands(path: Path) -> list[str]:
    """Every ``conceptact ...`` command in the file's code blocks, continuation lines joined, comments cut."""
    out = []
    for block in re.findall(r"```\n(.*?)```", path.read_text(), re.DOTALL):
        text = re.sub(r"\\\n\s*", " ", block)
        for line in text.splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("conceptact "):
                out.append(line)
    return out


def _parse(command: str):
    """Parse as the CLI would (placeholders such as DATASET stand for a path); only ``train`` takes the
    dotted overrides, and they must read ``--KEY=VALUE``.
    """
    words = ["x" if re.fullmatch(r"[A-Z_]+", w) else w for w in shlex.split(command)[1:]]
    args, extra = build_parser().parse_known_args(words)
    if getattr(args, "accepts_overrides", False):
        extra = [e for e in extra if not re.fullmatch(r"--[a-z_.]+=.+", e)]
    assert not extra, (command, extra)
    return args


@pytest.mark.parametrize("guide", GUIDES)
def test_every_command_in_the_guide_parses(guide):
    found = commands(ROOT / guide)
    assert found or guide == "README.md", f"{guide} has no conceptact command"
    for command in found:
        _parse(command)


@pytest.mark.parametrize("guide", GUIDES[1:])
def test_every_guide_opens_with_a_command(guide):
    text = (ROOT / guide).read_text()
    first_block = text.index("```")
    assert text[:first_block].count("\n\n") <= 1, f"{guide}: more than its title before the first command"
