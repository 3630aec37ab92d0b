"""``.. manipctl-cli::`` -- the CLI reference, generated from argparse.

The directive imports :func:`manipctl.cli.build_parser` at build time and
renders ``manipctl --help`` followed by one section per sub-command with
that sub-command's ``format_help()``, so the reference can never drift from
the parser.  No dependency on sphinx-argparse.

Options
-------
``:prog:``  name shown in the usage lines (default ``manipctl``).
"""

from __future__ import annotations

import argparse
import os

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util.docutils import SphinxDirective

WIDTH = 80


def _plain(parser):
    """Disable colour (Python >= 3.14 argparse) for reproducible text."""
    if hasattr(parser, "color"):
        parser.color = False
    return parser


def subcommands(parser):
    """Return ``[(name, subparser, help)]`` of an ArgumentParser, in order.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The top-level parser.

    Returns
    -------
    list of tuple
    """
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                out.append((name, sub, helps.get(name) or ""))
    return out


def help_text(parser):
    """Return the parser's help at a fixed width.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        Any parser.

    Returns
    -------
    str
    """
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH)
    try:
        return _plain(parser).format_help().rstrip() + "\n"
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


class ManipctlCLI(SphinxDirective):
    """Render the manipctl command line's help, one section a sub-command."""

    has_content = False
    option_spec = {"prog": directives.unchanged}

    def run(self):
        from manipctl.cli import build_parser

        parser = build_parser()
        # Re-read this page whenever any CLI module changes.
        import manipctl
        from pathlib import Path
        for path in sorted(Path(manipctl.__file__).parent.glob("cli*.py")):
            self.env.note_dependency(str(path))
        if "prog" in self.options:
            parser.prog = self.options["prog"]
        result = []
        top = nodes.literal_block(text=help_text(parser))
        top["language"] = "text"
        result.append(top)
        for name, sub, help_ in subcommands(parser):
            section_id = nodes.make_id(f"cli-{name}")
            section = nodes.section(ids=[section_id])
            section += nodes.title(text=f"manipctl {name}")
            if help_:
                section += nodes.paragraph(text=help_)
            block = nodes.literal_block(text=help_text(sub))
            block["language"] = "text"
            section += block
            result.append(section)
        return result


def setup(app):
    app.add_directive("manipctl-cli", ManipctlCLI)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
