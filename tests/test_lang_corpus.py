"""Corpus I/O: line-aligned files, TSV pairs, intent gold."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from apmdp.errors import CorpusError, OutputFileError
from apmdp.lang.corpus import (
    Pair,
    formula_tokens,
    intent_gold,
    normalize_formula,
    read_corpus,
    read_pairs,
    write_pairs,
)

SHARED = Path(os.environ.get("APMDP_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
CORPUS = SHARED / "corpus"
needs_corpus = pytest.mark.skipif(
    not (CORPUS / "lang.tsv").is_file(), reason=f"corpus not found at {CORPUS} (set APMDP_SHARED)"
)


def _write(folder: Path, lang: list[str], ltl: list[str], *, dup: bool = False) -> None:
    suffix = "_dup" if dup else ""
    (folder / f"lang{suffix}.tsv").write_text("".join(s + "\n" for s in lang))
    (folder / f"ltl{suffix}.tsv").write_text("".join(s + "\n" for s in ltl))


def test_intent_gold_rewrites_exactly_the_two_avoid_patterns() -> None:
    want = "F ( kitchen ) & G ( ~ ( hall ) )"
    assert intent_gold("F ( kitchen ) & ~ ( hall )") == want
    assert intent_gold("F ( kitchen & ~hall )") == want
    # other shapes are untouched (spacing normalised)
    for f in ("F ( kitchen & F ( hall ) )", "~ ( hall ) U ( kitchen )", "F ( a )  &  G ( b )"):
        assert intent_gold(f) == " ".join(f.split())
    assert intent_gold("F ( kitchen & ~ ( hall ) )") == "F ( kitchen & ~ ( hall ) )"


def test_formula_tokens_and_normalisation() -> None:
    assert formula_tokens("F ( a & ~b )") == ["F", "(", "a", "&", "~b", ")"]
    assert formula_tokens("F(a&~b)", split_negation=True) == ["F", "(", "a", "&", "~", "b", ")"]
    assert normalize_formula("F ( a & ~b )") == "F ( a & ~ b )"


def test_read_corpus_aligned_and_gold(tmp_path: Path) -> None:
    _write(
        tmp_path,
        ["go to the kitchen .", "reach the hall"],
        ["F ( kitchen ) & ~ ( hall )", "F ( hall )"],
    )
    written = read_corpus(tmp_path, augmented=False, gold="written")
    intent = read_corpus(tmp_path, augmented=False)
    assert written[0] == Pair("go to the kitchen .", "F ( kitchen ) & ~ ( hall )")
    assert intent[0].formula == "F ( kitchen ) & G ( ~ ( hall ) )"
    assert written[1] == intent[1]


def test_misaligned_corpus_names_both_files(tmp_path: Path) -> None:
    _write(tmp_path, ["a", "b", "c"], ["F ( x )", "F ( y )"], dup=True)
    with pytest.raises(CorpusError, match=r"lang_dup\.tsv.* 3 lines.*ltl_dup\.tsv.* 2"):
        read_corpus(tmp_path)


def test_corpus_errors(tmp_path: Path) -> None:
    with pytest.raises(CorpusError, match="does not exist"):
        read_corpus(tmp_path / "nope")
    with pytest.raises(CorpusError, match="cannot read"):
        read_corpus(tmp_path)
    _write(tmp_path, ["go", ""], ["F ( x )", "F ( y )"])
    with pytest.raises(CorpusError, match="line 2: empty command"):
        read_corpus(tmp_path, augmented=False)
    (tmp_path / "lang.tsv").write_bytes(b"\xff\xfe bad\n")
    with pytest.raises(CorpusError, match="not UTF-8"):
        read_corpus(tmp_path, augmented=False)
    with pytest.raises(CorpusError, match="unknown gold 'best'"):
        read_corpus(tmp_path, gold="best")  # type: ignore[arg-type]


def test_pairs_roundtrip_and_errors(tmp_path: Path) -> None:
    pairs = [Pair("go to the kitchen", "F ( kitchen )"), Pair("avoid x", "G ( ~ ( x ) )")]
    path = tmp_path / "sub" / "pairs.tsv"
    with pytest.raises(OutputFileError, match="does not exist"):
        write_pairs(path, pairs)  # writers never create folders
    path.parent.mkdir()
    write_pairs(path, pairs)
    assert read_pairs(path) == pairs
    assert [p.name for p in path.parent.iterdir()] == ["pairs.tsv"]  # no temp file left
    with pytest.raises(CorpusError, match="tab/newline"):
        write_pairs(path, [Pair("a\tb", "F ( x )")])
    assert read_pairs(path) == pairs  # the failed write left the old file intact
    bad = tmp_path / "bad.tsv"
    bad.write_text("# comment\n\ngo to x\tF ( x )\njust a sentence\n")
    with pytest.raises(
        CorpusError, match=r"line 4: expected 'sentence<TAB>formula'.*'just a sentence'"
    ):
        read_pairs(bad)


@needs_corpus
def test_shared_corpus_reads_aligned() -> None:
    for augmented, n in ((False, 654), (True, 5031)):
        written = read_corpus(CORPUS, augmented=augmented, gold="written")
        intent = read_corpus(CORPUS, augmented=augmented)
        assert len(written) == len(intent) == n
        changed = [(w, i) for w, i in zip(written, intent, strict=True) if w != i]
        assert changed, "the corpus has avoid patterns to rewrite"
        for w, i in changed:
            assert w.sentence == i.sentence
            assert "G ( ~ (" in i.formula and "G" not in w.formula
