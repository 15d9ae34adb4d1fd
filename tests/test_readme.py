"""README's command synopsis lists every option of every command (help that helps)."""

from __future__ import annotations

import re
from pathlib import Path

import typer

from swarmplan.cli import app

README = Path(__file__).resolve().parents[1] / "README.md"


def _synopsis() -> dict[str, str]:
    """``{command: its synopsis text}`` from the first bash block under "## Command line"."""
    text = README.read_text(encoding="utf-8")
    section = text.split("## Command line", 1)[1]
    block = section.split("```bash", 1)[1].split("```", 1)[0]
    out: dict[str, str] = {}
    name = None
    for line in block.splitlines():
        m = re.match(r"swarmplan ([a-z-]+)", line)
        if m:
            name = m.group(1)
            out[name] = out.get(name, "") + line.split("#", 1)[0]
        elif name and line.startswith(" "):
            out[name] += " " + line.split("#", 1)[0]
    return out


def test_every_option_of_every_command_is_in_the_readme():
    synopsis = _synopsis()
    group = typer.main.get_command(app)
    missing = []
    for name, command in group.commands.items():
        assert name in synopsis, f"README synopsis has no line for `swarmplan {name}`"
        for param in command.params:
            names = [o for o in param.opts + param.secondary_opts if o.startswith("-")]
            if names and not param.hidden and not any(re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])",
                                                                 synopsis[name]) for o in names):
                missing.append(f"{name} {names[0]}")
    assert not missing, f"options missing from README's synopsis: {missing}"


def test_the_synopsis_names_the_default_solver():
    plan = _synopsis()["plan"]
    assert re.search(r"--algorithm auto\|", plan) and "lshade" in plan
