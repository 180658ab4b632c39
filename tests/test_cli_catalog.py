"""``usv-mj --version``, ``usv-mj scenarios`` and help text without reST markup."""
import re
import tomllib
from pathlib import Path

import pytest

from usv_mj import cli
from usv_mj.cli import catalog_commands
from usv_mj.scenario import bundled

_ROOT = Path(__file__).resolve().parents[1]
_MARKUP = re.compile(r"``|:(mod|func|class|meth|data):`")


def test_version_is_the_distribution_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0
    version = tomllib.loads((_ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert capsys.readouterr().out.strip() == f"usv-mj {version}"


def test_scenarios_lists_every_bundled_scenario_once_with_a_description(capsys):
    assert cli.main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == bundled()
    for line in lines:
        name, description = line.split(maxsplit=1)
        assert len(description) > 20 and not description.startswith(name), line
        assert len(description) <= catalog_commands._WIDTH + 4  # cut at a word, " ..." added


def test_describe_prefers_the_description_key_and_takes_one_sentence():
    text = "# Li et al. (2023), Fig. 7: one law. Another sentence.\nname = 'x'\n"
    assert catalog_commands.describe("x", text) == "Li et al. (2023), Fig. 7: one law."
    assert catalog_commands.describe("x", text, "Given here") == "Given here"
    assert catalog_commands.describe("x", "# x: the same, made real.\n") == "The same, made real."


def _all_help() -> list[str]:
    parser = cli._parser()
    texts = [parser.format_help()]
    for action in parser._subparsers._group_actions:
        texts += [sub.format_help() for sub in action.choices.values()]
    return texts


def test_help_has_no_markup():
    texts = _all_help()
    assert len(texts) > 10
    assert [t.splitlines()[0] for t in texts if _MARKUP.search(t)] == []
