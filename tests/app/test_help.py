"""Every verb's --help reads as written: each argument says what it is, and no "%%" reaches the user
(argparse %-formats only a description that names %(prog)s, so a doubled percent sign elsewhere shows)."""

from __future__ import annotations

import argparse

from skytwin.app.cli import build_parser


def _parsers(parser: argparse.ArgumentParser, name: str):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_verbs_help_has_no_doubled_percent_and_no_empty_help():
    found = list(_parsers(build_parser(), "skytwin"))
    assert len(found) > 10
    for name, parser in found:
        assert "%%" not in parser.format_help(), name
        for action in parser._actions:
            assert action.help, f"{name}: {action.option_strings or action.dest} has no help"
