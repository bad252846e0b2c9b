"""Corpus I/O: the line-aligned command/formula files, two-column TSV pairs, intent gold.

The human corpus (``../shared/corpus``) holds line-aligned files: line *i* of ``lang.tsv``
is a command and line *i* of ``ltl.tsv`` its formula (``lang_dup.tsv``/``ltl_dup.tsv`` for
the authors' augmentation). Formulas are token strings separated by spaces, in the corpus'
syntax (``~`` negation, sometimes glued to a proposition as in ``~blue_room``).

The corpus writes "go to x and always avoid y" as ``F ( x ) & ~ ( y )`` (original files) or
``F ( x & ~y )`` (augmented files); the *intent gold* rewrites exactly these two patterns to
``F ( x ) & G ( ~ ( y ) )``. Nothing in this module is tied to the shared folder: every path
is an argument. (``atomic_write_bytes`` / ``atomic_write_text`` are re-exported from
:mod:`apmdp._fileio`, where every writer of apmdp takes them.)
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from apmdp._fileio import atomic_write_bytes, atomic_write_text, read_bytes_limited
from apmdp.errors import CorpusError

__all__ = [
    "CORPUS_FILES",
    "MAX_CORPUS_BYTES",
    "Gold",
    "Pair",
    "atomic_write_bytes",
    "atomic_write_text",
    "formula_tokens",
    "intent_gold",
    "normalize_formula",
    "read_corpus",
    "read_lines",
    "read_pairs",
    "read_tagged_pairs",
    "write_pairs",
]

Gold = Literal["intent", "written"]

#: The corpus' file pairs (commands, formulas), by whether they are the augmented set.
CORPUS_FILES: dict[bool, tuple[str, str]] = {
    False: ("lang.tsv", "ltl.tsv"),
    True: ("lang_dup.tsv", "ltl_dup.tsv"),
}

#: Files larger than this are refused (input is data, parsed with size limits).
MAX_CORPUS_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True, slots=True)
class Pair:
    """One command and its formula (a space-separated token string, as written).

    Attributes:
        sentence: the English command.
        formula: the LTL formula as a token string (corpus or Spot syntax).
    """

    sentence: str
    formula: str


def read_lines(path: str | os.PathLike[str]) -> list[str]:
    """Read a UTF-8 text file as a list of lines (without line terminators).

    Args:
        path: the file.

    Returns:
        The lines; a final newline does not make an empty last line.

    Raises:
        CorpusError: the file is missing, too large, not UTF-8, or has a NUL byte.
    """
    p = Path(path)
    data = read_bytes_limited(p, MAX_CORPUS_BYTES, what="corpus file", error=CorpusError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CorpusError(f"corpus file {str(p)!r} is not UTF-8 (byte offset {exc.start})") from exc
    if "\x00" in text:
        raise CorpusError(f"corpus file {str(p)!r} contains a NUL byte: not a text file")
    lines = text.splitlines()
    return [line.rstrip("\r") for line in lines]


def _check_line(path: Path, number: int, line: str, what: str) -> str:
    stripped = line.strip()
    if not stripped:
        raise CorpusError(f"{str(path)!r} line {number}: empty {what}")
    if "\t" in stripped:
        raise CorpusError(
            f"{str(path)!r} line {number}: a tab in a one-column file: {stripped[:60]!r}"
        )
    return stripped


def read_corpus(
    directory: str | os.PathLike[str],
    *,
    augmented: bool = True,
    gold: Gold = "intent",
) -> list[Pair]:
    """Read the line-aligned corpus files of ``directory``.

    Args:
        directory: the folder holding ``lang.tsv``/``ltl.tsv`` (and the ``_dup`` files).
        augmented: read the augmented files (``lang_dup.tsv``, ``ltl_dup.tsv``) instead of
            the original ones.
        gold: ``"intent"`` rewrites the two "avoid" patterns (see :func:`intent_gold`);
            ``"written"`` keeps the formulas as the files hold them.

    Returns:
        The pairs in file order.

    Raises:
        CorpusError: a file is missing or unreadable, the two files have different numbers of
            lines, or a line is empty.
    """
    folder = Path(directory)
    if not folder.is_dir():
        raise CorpusError(f"corpus directory {str(folder)!r} does not exist")
    if gold not in ("intent", "written"):
        raise CorpusError(f"unknown gold {gold!r}: expected 'intent' or 'written'")
    lang_name, ltl_name = CORPUS_FILES[augmented]
    lang_path, ltl_path = folder / lang_name, folder / ltl_name
    sentences = read_lines(lang_path)
    formulas = read_lines(ltl_path)
    if len(sentences) != len(formulas):
        raise CorpusError(
            f"misaligned corpus: {str(lang_path)!r} has {len(sentences)} lines but "
            f"{str(ltl_path)!r} has {len(formulas)}"
        )
    pairs = []
    for i, (s, f) in enumerate(zip(sentences, formulas, strict=True), start=1):
        sentence = _check_line(lang_path, i, s, "command")
        formula = _check_line(ltl_path, i, f, "formula")
        if gold == "intent":
            formula = intent_gold(formula)
        pairs.append(Pair(sentence, formula))
    return pairs


def read_pairs(path: str | os.PathLike[str], *, gold: Gold = "written") -> list[Pair]:
    """Read a two-column TSV file: ``sentence<TAB>formula`` per line.

    Blank lines and lines starting with ``#`` are skipped.

    Args:
        path: the file.
        gold: ``"written"`` (default) keeps the formulas as written; ``"intent"`` rewrites the
            corpus' two "avoid" patterns.

    Returns:
        The pairs in file order.

    Raises:
        CorpusError: a line does not have exactly two non-empty tab-separated columns.
    """
    p = Path(path)
    pairs = []
    for i, line in enumerate(read_lines(p), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        cols = line.split("\t")
        if len(cols) != 2 or not cols[0].strip() or not cols[1].strip():
            raise CorpusError(
                f"{str(p)!r} line {i}: expected 'sentence<TAB>formula', got {len(cols)} "
                f"column(s): {line[:80]!r}"
            )
        formula = cols[1].strip()
        if gold == "intent":
            formula = intent_gold(formula)
        pairs.append(Pair(cols[0].strip(), formula))
    return pairs


def read_tagged_pairs(path: str | os.PathLike[str]) -> list[tuple[Pair, tuple[str, ...]]]:
    """Read a three-column TSV file: ``sentence<TAB>formula<TAB>tags`` per line.

    The format of the hand-written development sets (``benches/data``): tags are
    comma-separated (``seq,avoid,n=3``). Blank lines and lines starting with ``#`` are
    skipped.

    Args:
        path: the file.

    Returns:
        The pairs with their tags, in file order.

    Raises:
        CorpusError: a line does not have three tab-separated columns with a command and a
            formula.
    """
    p = Path(path)
    out = []
    for i, line in enumerate(read_lines(p), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        cols = line.split("\t")
        if len(cols) != 3 or not cols[0].strip() or not cols[1].strip():
            raise CorpusError(
                f"{str(p)!r} line {i}: expected 'sentence<TAB>formula<TAB>tags', got "
                f"{len(cols)} column(s): {line[:80]!r}"
            )
        tags = tuple(t.strip() for t in cols[2].split(",") if t.strip())
        out.append((Pair(cols[0].strip(), cols[1].strip()), tags))
    return out


def write_pairs(path: str | os.PathLike[str], pairs: Iterable[Pair]) -> None:
    """Write pairs as a two-column TSV file, atomically (temporary name, then rename).

    Args:
        path: the destination.
        pairs: the pairs; neither column may contain a tab or a newline.

    Raises:
        CorpusError: a sentence or formula contains a tab or a newline.
    """
    lines = []
    for pair in pairs:
        for text in (pair.sentence, pair.formula):
            if "\t" in text or "\n" in text or "\r" in text:
                raise CorpusError(f"cannot write {text[:60]!r} to a TSV: it has a tab/newline")
        lines.append(f"{pair.sentence}\t{pair.formula}\n")
    atomic_write_text(path, "".join(lines))


_TOKEN = re.compile(r"\(|\)|<->|->|[~!&|]|[A-Za-z_][A-Za-z0-9_]*|\"[^\"]*\"|\S")


def formula_tokens(formula: str, *, split_negation: bool = False) -> list[str]:
    """Split a formula into tokens as written (spaces separate tokens).

    Args:
        formula: the token string.
        split_negation: also split glued negations (``~blue_room`` -> ``~``, ``blue_room``)
            and any other glued tokens.

    Returns:
        The tokens.
    """
    if not split_negation:
        return formula.split()
    return _TOKEN.findall(formula)


def normalize_formula(formula: str) -> str:
    """Normalise a corpus formula's spelling: glued negations split, one space between tokens.

    Args:
        formula: the token string.

    Returns:
        ``~blue_room`` becomes ``~ blue_room``; the formula is otherwise unchanged.
    """
    return " ".join(formula_tokens(formula, split_negation=True))


_PROP = r"[a-z_][a-z0-9_]*"
_WRITTEN_AVOID = (
    re.compile(rf"^F \( ({_PROP}) \) & ~ \( ({_PROP}) \)$"),
    re.compile(rf"^F \( ({_PROP}) & ~({_PROP}) \)$"),
)


def intent_gold(formula: str) -> str:
    """Rewrite the corpus' two written "avoid" patterns to the intended formula.

    ``F ( x ) & ~ ( y )`` and ``F ( x & ~y )`` become ``F ( x ) & G ( ~ ( y ) )``; every other
    formula is returned unchanged (spacing normalised to single spaces).

    Args:
        formula: a corpus formula.

    Returns:
        The intent gold formula.
    """
    text = " ".join(formula.split())
    for pattern in _WRITTEN_AVOID:
        m = pattern.match(text)
        if m:
            return f"F ( {m.group(1)} ) & G ( ~ ( {m.group(2)} ) )"
    return text
