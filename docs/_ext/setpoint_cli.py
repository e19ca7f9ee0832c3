"""``.. setpoint-cli::`` — the CLI reference, generated from the argparse parser the
``setpoint`` command itself uses (setpoint.cli.build_parser), so it cannot drift from
the program: one section per command with its description and its --help text."""
from __future__ import annotations

import os

from docutils import nodes
from sphinx.util.docutils import SphinxDirective


class SetpointCli(SphinxDirective):
    has_content = False

    def run(self) -> list[nodes.Node]:
        os.environ["COLUMNS"] = "88"           # argparse wraps at the terminal's width
        from setpoint.cli import COMMANDS, build_parser
        top = build_parser()
        out: list[nodes.Node] = [nodes.literal_block(text=top.format_help())]
        for name in COMMANDS:
            parser = build_parser(name)
            sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
            p = sub.choices[name]
            section = nodes.section(ids=[f"setpoint-{name}"])
            section += nodes.title(text=f"setpoint {name}")
            section += nodes.paragraph(text=COMMANDS[name].capitalize() + ".")
            section += nodes.literal_block(text=p.format_help())
            out.append(section)
        return out


def setup(app):
    app.add_directive("setpoint-cli", SetpointCli)
    return {"parallel_read_safe": True, "version": "1"}
