"""results/README.md: what every result file is, headline numbers, figures, provenance.

The summary protocol
--------------------
Every experiment module ``experiments/<name>.py`` exposes

``run(out_dir: Path, full: bool = False, seed: int = 2016) -> list[Path]``
    runs the experiment and writes its files into ``out_dir``;
``summary(out_dir: Path) -> dict``
    reads back *its own* written files (never re-runs, never keeps state from
    ``run``) and returns a section::

        {"title": "Experiment II - ...",          # the section heading
         "files": {"table1.csv": "what it is"},   # every file it wrote, relative to out_dir
         "headline_md": "markdown text",          # the headline numbers, a few lines
         "figures": ["table1_costs.png"]}         # embedded in that order (also listed in files)

    Optional keys: ``"command"`` (the command that regenerates just this section)
    and ``"order"`` (an int: sections are sorted by it, then by title).
    ``summary`` raises ``FileNotFoundError`` when the experiment has not been run into
    ``out_dir``.

The CLI then calls :func:`write_study_readme` (= :func:`collect_sections` +
:func:`write_readme`). Because the
README is built only from files on disk, it always describes what is in the folder.

Example
-------
>>> import tempfile
>>> d = Path(tempfile.mkdtemp())
>>> _ = (d / "t.csv").write_text("a\\n1\\n")
>>> s = {"title": "Demo", "files": {"t.csv": "a table"}, "headline_md": "a = 1", "figures": []}
>>> write_readme(d, "abc123", 7, "agvfleet experiment demo", [s]).name
'README.md'
"""

from __future__ import annotations

import importlib
import subprocess
from pathlib import Path, PurePosixPath
from types import ModuleType
from typing import Any, Iterable, Sequence

from agvfleet.checks import is_whole

REQUIRED_KEYS = ("title", "files", "headline_md", "figures")
OPTIONAL_KEYS = ("command", "order")


def _check_relative(out_dir: Path, name: Any, where: str) -> str:
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{where}: file name must be a non-empty string, got {name!r}")
    pure = PurePosixPath(name)
    if pure.is_absolute() or ".." in pure.parts or "\\" in name:
        raise ValueError(f"{where}: {name!r} must be a path relative to the results folder (no '..', '/' as separator)")
    if not (out_dir / pure).is_file():
        raise ValueError(f"{where}: {name!r} does not exist in {out_dir}")
    return name


def validate_section(section: Any, out_dir: Path, index: int = 0) -> dict:
    """Check one section against the protocol (see the module docstring); return it."""
    where = f"sections[{index}]"
    if not isinstance(section, dict):
        raise ValueError(f"{where}: must be a dict with {', '.join(REQUIRED_KEYS)}, got {type(section).__name__}")
    for key in REQUIRED_KEYS:
        if key not in section:
            raise ValueError(f"{where}.{key}: missing")
    unknown = set(section) - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS)
    if unknown:
        raise ValueError(f"{where}.{sorted(unknown)[0]}: unknown key (expected {', '.join(REQUIRED_KEYS + OPTIONAL_KEYS)})")
    if not isinstance(section["title"], str) or not section["title"].strip():
        raise ValueError(f"{where}.title: must be a non-empty string, got {section['title']!r}")
    if not isinstance(section["headline_md"], str):
        raise ValueError(f"{where}.headline_md: must be a string, got {type(section['headline_md']).__name__}")
    files = section["files"]
    if not isinstance(files, dict) or not files:
        raise ValueError(f"{where}.files: must be a non-empty dict {{file name: description}}")
    for name, description in files.items():
        _check_relative(out_dir, name, f"{where}.files")
        if not isinstance(description, str) or not description.strip():
            raise ValueError(f"{where}.files[{name!r}]: description must be a non-empty string")
    figures = section["figures"]
    if not isinstance(figures, (list, tuple)):
        raise ValueError(f"{where}.figures: must be a list of file names, got {type(figures).__name__}")
    for name in figures:
        _check_relative(out_dir, name, f"{where}.figures")
    if "order" in section and not is_whole(section["order"]):
        raise ValueError(f"{where}.order: must be an int, got {section['order']!r}")
    if "command" in section and not isinstance(section["command"], str):
        raise ValueError(f"{where}.command: must be a string, got {section['command']!r}")
    return section


def require_files(out_dir: Path, files: Iterable[str], experiment: str) -> None:
    """Raise ``FileNotFoundError`` (which :func:`collect_sections` can skip) unless every file
    of ``files`` is in ``out_dir``: a summary reads only what ``agvfleet experiment NAME`` wrote."""
    for name in files:
        if not (Path(out_dir) / name).is_file():
            raise FileNotFoundError(f"{Path(out_dir) / name} (run `agvfleet experiment {experiment}` first)")


def collect_sections(out_dir: Path, modules: Sequence[ModuleType | str], *, skip_missing: bool = False) -> list[dict]:
    """Call ``summary(out_dir)`` of each experiment module (objects or dotted names).

    With ``skip_missing`` an experiment that was not run into ``out_dir`` (its summary
    raises ``FileNotFoundError``) is left out; otherwise that error propagates.
    """
    sections = []
    for module in modules:
        mod = importlib.import_module(module) if isinstance(module, str) else module
        if not hasattr(mod, "summary"):
            raise ValueError(f"experiment module {mod.__name__} has no summary(out_dir) function")
        try:
            sections.append(mod.summary(Path(out_dir)))
        except FileNotFoundError:
            if not skip_missing:
                raise
    return sections


def current_commit(repo_dir: Path | str = ".") -> str:
    """``git rev-parse HEAD`` of ``repo_dir`` plus ``-dirty`` when the tree has changes.

    Returns ``"unknown (not a git checkout)"`` when git or the repository is not there:
    results made from a tarball should say so rather than fail.
    """
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_dir, capture_output=True, text=True,
                              check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=repo_dir,
                               capture_output=True, text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return head + ("-dirty" if dirty else "")


def _md_cell(text: str) -> str:
    return text.replace("|", r"\|").replace("\n", " ")


def write_readme(out_dir: Path, commit: str, seed: int, command: str, sections: list[dict]) -> Path:
    """Write ``out_dir/README.md`` from experiment sections; return its path.

    Parameters
    ----------
    out_dir : Path
        The results folder; every file a section names must exist in it.
    commit : str
        The source commit the results were made from (see :func:`current_commit`).
    seed : int
        The master seed of the run.
    command : str
        The command line that produced the results.
    sections : list of dict
        One per experiment, as returned by its ``summary(out_dir)`` (module docstring).
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ValueError(f"out_dir: {out_dir} is not a directory")
    if not isinstance(commit, str) or not commit.strip():
        raise ValueError(f"commit: must be a non-empty string, got {commit!r}")
    if not is_whole(seed):
        raise ValueError(f"seed: must be an int, got {seed!r}")
    if not isinstance(command, str) or not command.strip():
        raise ValueError(f"command: must be a non-empty string, got {command!r}")
    if not isinstance(sections, (list, tuple)) or not sections:
        raise ValueError("sections: need at least one experiment section")
    checked = [validate_section(s, out_dir, i) for i, s in enumerate(sections)]
    checked = sorted(checked, key=lambda s: (s.get("order", 0), s["title"]))

    lines = ["# agvfleet results", "",
             "Made by the commands below from the agvfleet sources; regenerate rather than edit.", "",
             f"* command: `{command}`", f"* commit: `{commit}`", f"* seed: `{seed}`", ""]
    if len(checked) > 1:
        lines += ["Contents:", ""]
        lines += [f"{i}. {s['title']}" for i, s in enumerate(checked, start=1)]
        lines.append("")
    for s in checked:
        lines += [f"## {s['title']}", ""]
        if s.get("command"):
            lines += [f"Regenerate: `{s['command']}`", ""]
        if s["headline_md"].strip():
            lines += [s["headline_md"].rstrip(), ""]
        for fig in s["figures"]:
            alt = s["files"].get(fig, PurePosixPath(fig).stem)
            lines += [f"![{_md_cell(alt).replace(']', ')')}]({PurePosixPath(fig).as_posix()})", ""]
        lines += ["| file | what it is |", "|:---|:---|"]
        lines += [f"| [{_md_cell(name)}]({name}) | {_md_cell(desc)} |" for name, desc in s["files"].items()]
        lines.append("")
    path = out_dir / "README.md"
    path.write_text("\n".join(lines))
    return path


def write_study_readme(out_dir: Path, modules: Sequence[ModuleType | str], commit: str, seed: int,
                       command: str) -> Path:
    """Collect every module's ``summary(out_dir)`` and write ``out_dir/README.md``.

    What ``agvfleet experiment all`` calls after the runs; a module that was not run into
    ``out_dir`` raises (the study README must cover the whole study).
    """
    return write_readme(Path(out_dir), commit, seed, command, collect_sections(Path(out_dir), modules))
