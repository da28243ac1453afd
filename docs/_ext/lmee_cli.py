"""Sphinx directive ``lmee-cli``: the reference of the ``lmee`` command line, generated from the
Typer application (:func:`lmee_hpc.cli.get_app`), so that it cannot drift from the code.

The command tree is walked through ``typer.main.get_command`` (a Click command tree; recent Typer
ships its own copy of Click, so the walk uses only the attributes both share: ``name``, ``help``,
``params``, ``commands``, ``get_help_record``). The text is MyST Markdown, parsed in place.
"""

from __future__ import annotations

import inspect

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _usage(path: list[str], cmd) -> str:
    parts = ["lmee", *path]
    if any(getattr(p, "param_type_name", "") == "option" for p in cmd.params):
        parts.append("[OPTIONS]")
    for p in cmd.params:
        if getattr(p, "param_type_name", "") == "argument":
            name = p.name.upper()
            if getattr(p, "nargs", 1) == -1:
                name += "..."
            parts.append(name if p.required else f"[{name}]")
    if getattr(cmd, "commands", None):
        parts.append("COMMAND [ARGS]...")
    return " ".join(parts)


def _help(cmd) -> str:
    text = inspect.cleandoc(cmd.help or "")
    # Click's \b marks a paragraph not to be re-wrapped: keep it as a literal block.
    out: list[str] = []
    for para in text.split("\n\n"):
        if para.startswith("\b"):
            out.append("```text\n" + para.lstrip("\b\n") + "\n```")
        else:
            out.append(" ".join(para.split()))
    return "\n\n".join(out)


def command_markdown(cmd, path: list[str], level: int) -> list[str]:
    """MyST Markdown for ``cmd`` and, below it, its subcommands."""
    lines = [f"{'#' * level} `{' '.join(['lmee', *path])}`", ""]
    lines += [_help(cmd), ""]
    lines += ["```text", _usage(path, cmd), "```", ""]
    args = [p for p in cmd.params if getattr(p, "param_type_name", "") == "argument"]
    opts = [p for p in cmd.params if getattr(p, "param_type_name", "") == "option"
            and not getattr(p, "hidden", False)]
    if args:
        lines += ["| argument | description |", "|---|---|"]
        for p in args:
            lines.append(f"| `{p.name.upper()}` | {_cell(getattr(p, 'help', '') or '')} |")
        lines.append("")
    if opts:
        ctx = cmd.context_class(cmd, info_name=path[-1])
        lines += ["| option | description |", "|---|---|"]
        for p in opts:
            record = p.get_help_record(ctx)  # what `--help` prints: names, metavar, help, default
            if record:
                lines.append(f"| `{_cell(record[0])}` | {_cell(record[1])} |")
        lines.append("")
    for name, sub in sorted(getattr(cmd, "commands", {}).items()):
        lines += command_markdown(sub, [*path, name], level + 1)
    return lines


def cli_markdown(level: int = 2) -> str:
    """The whole reference: every command of ``lmee``, in the order ``lmee --help`` lists them."""
    import typer.main

    from lmee_hpc.cli import get_app

    root = typer.main.get_command(get_app())
    lines = [_help(root), ""]
    for name, sub in root.commands.items():
        lines += command_markdown(sub, [name], level)
    return "\n".join(lines)


class LmeeCli(SphinxDirective):
    """``{lmee-cli}``: insert the generated command reference here."""

    has_content = False
    option_spec = {"level": int}

    def run(self):
        text = cli_markdown(self.options.get("level", 2))
        container = nodes.section()
        container.document = self.state.document
        self.state.nested_parse(StringList(text.splitlines(), source="lmee --help"),
                                self.content_offset, container, match_titles=True)
        return container.children


def setup(app):
    app.add_directive("lmee-cli", LmeeCli)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
