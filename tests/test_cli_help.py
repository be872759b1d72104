"""Every command's --help explains itself: it renders, each option says what it does, and no
format escape (a doubled percent sign) leaks into what users read."""

from __future__ import annotations

import argparse

import pytest

from gpdmgraph.cli import build_parser


def _parsers(parser: argparse.ArgumentParser, name: str = "gpdmgraph"):
    """``parser`` and every subcommand's parser below it, with their command lines."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


PARSERS = dict(_parsers(build_parser()))


def test_every_command_is_reached() -> None:
    assert {"gpdmgraph track", "gpdmgraph experiment tracking", "gpdmgraph serve",
            "gpdmgraph demo", "gpdmgraph train"} <= set(PARSERS)


@pytest.mark.parametrize("command", sorted(PARSERS))
def test_help_renders_without_escapes_and_every_option_is_explained(command: str) -> None:
    parser = PARSERS[command]
    text = parser.format_help()
    assert "%%" not in text and "%(" not in text
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
            continue
        assert action.help, f"{command}: {'/'.join(action.option_strings) or action.dest} " \
                            "has no help"


@pytest.mark.parametrize("command", sorted(PARSERS))
def test_every_option_with_a_default_says_it(command: str) -> None:
    """train's --latent-dim and --seed and experiment tracking's --out did not say theirs (3, 0,
    ./experiments/tracking) while every other option did."""
    for action in PARSERS[command]._actions:
        default = action.default
        if not action.option_strings or action.required or default is None \
                or isinstance(default, bool) or default == argparse.SUPPRESS:
            continue
        assert "default" in action.help, f"{command} {action.option_strings[-1]}: its help " \
                                         f"does not say its default {default!r}"
