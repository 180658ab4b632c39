"""``usv-mj scenarios``: the bundled scenarios, one line each (name and what it is)."""
from __future__ import annotations

import re

_WIDTH = 100  # characters of a description before it is cut at a word


def add_subcommands(subparsers) -> None:
    """Register ``scenarios`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("scenarios", help="list the bundled scenarios (name and description)")
    p.set_defaults(func=cmd_scenarios)


def describe(name: str, text: str, description: str = "") -> str:
    """One line: the scenario's ``description`` key, else the first sentence of its leading comment."""
    if not description:
        comment = []
        for line in text.splitlines():
            if not line.startswith("#"):
                break
            comment.append(line.lstrip("#").strip())
        description = " ".join(comment)
        description = re.sub(rf"^{re.escape(name)}:\s*", "", description)
        match = re.search(r"(?<!\bal)(?<!\be\.g)(?<!\bi\.e)(?<!\bsec)(?<!\bFigs)(?<!\bFig)\.(\s|$)", description)
        description = description[:match.start() + 1] if match else description
    description = " ".join(description.split())
    description = description[:1].upper() + description[1:]
    if len(description) > _WIDTH:
        description = description[:_WIDTH].rsplit(" ", 1)[0] + " ..."
    return description


def cmd_scenarios(args) -> int:
    from usv_mj.scenario import SCENARIOS_DIR, ScenarioError, bundled, load
    names = bundled()
    width = max(map(len, names), default=0)
    for name in names:
        try:
            given = load(name).description
        except ScenarioError:
            given = ""
        text = (SCENARIOS_DIR / f"{name}.toml").read_text(encoding="utf-8")
        print(f"{name:<{width}}  {describe(name, text, given)}")
    return 0
