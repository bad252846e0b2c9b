"""A trained model with its vocabularies: commands in, formulas out.

This module needs no torch: it prepares commands, refuses what cannot be represented,
decodes with :func:`apmdp.lang.backend.greedy_decode` on the model's backend (ONNX Runtime
for an export, PyTorch for a ``.pt`` checkpoint or a model being trained) and composes the
formula. torch is imported only when a model without a backend is built (training) or when
the torch-only helpers (:meth:`Translator.encode_sources`, :attr:`Translator.network`) are
used.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from apmdp._messages import quote as _quote
from apmdp.errors import (
    CoverageError,
    InvalidArgumentError,
    TranslationError,
    UnknownPropositionError,
)
from apmdp.lang.backend import Backend, greedy_decode
from apmdp.lang.config import ModelConfig
from apmdp.lang.corpus import formula_tokens
from apmdp.lang.grammar import FormulaGrammar, atom_name
from apmdp.lang.lifting import (
    CORPUS_PROPOSITIONS,
    Lexicon,
    ground,
    is_placeholder,
    placeholder,
    unplaced_words,
)
from apmdp.lang.sketch import KINDS, SketchGrammar, parse_sketch, read_back, verbalise
from apmdp.lang.tokens import BOS, EOS, Vocab, words

if TYPE_CHECKING:
    import torch

    from apmdp.lang.model import Seq2Seq
    from apmdp.ltl import Formula

__all__ = [
    "Example",
    "Translation",
    "Translator",
    "lexicon",
    "make_example",
    "make_target",
]

_PROPOSITION_CHARS = frozenset("abcdefghijklmnopqrstuvwxyz0123456789_")


@lru_cache(maxsize=32)
def _lexicon(props: tuple[str, ...]) -> Lexicon:
    return Lexicon(props)


def lexicon(propositions: Iterable[str] | None) -> Lexicon:
    """The (cached) lexicon of a proposition set, checking the names.

    Args:
        propositions: proposition names; None for the corpus' twelve.

    Returns:
        The lexicon.

    Raises:
        UnknownPropositionError: a name is not a proposition identifier ``[a-z_][a-z0-9_]*``.
    """
    if isinstance(propositions, str):
        raise UnknownPropositionError(
            f"propositions must be a collection of names, not the string {propositions!r}"
        )
    props = CORPUS_PROPOSITIONS if propositions is None else tuple(propositions)
    for p in props:
        if not isinstance(p, str) or not p or not set(p) <= _PROPOSITION_CHARS or p[0].isdigit():
            raise UnknownPropositionError(f"{p!r} is not a proposition name ([a-z_][a-z0-9_]*)")
    if not props:
        raise UnknownPropositionError("the set of propositions is empty")
    return _lexicon(tuple(dict.fromkeys(props)))


@dataclass(frozen=True, slots=True)
class Example:
    """A command prepared for the model.

    Attributes:
        source: the model's input tokens (lifted or plain words).
        referents: placeholder referents (lifted models), else empty.
    """

    source: tuple[str, ...]
    referents: tuple[str, ...]


def make_example(
    sentence: str, *, lifted: bool, propositions: Iterable[str] | None = None
) -> Example:
    """Prepare a command: tokenize, and lift when the model is lifted.

    Args:
        sentence: the command.
        lifted: lift referring expressions to placeholders.
        propositions: the world's propositions (default: the corpus' twelve).

    Returns:
        The prepared example.
    """
    if not lifted:
        return Example(tuple(words(sentence)), ())
    result = lexicon(propositions).lift(sentence)
    return Example(result.tokens, result.referents)


def make_target(formula: str, example: Example, *, lifted: bool) -> list[str]:
    """The target tokens for a gold formula.

    For lifted models, propositions among the example's referents become placeholders and the
    others stay as they are (a proposition the command leaves implicit, such as the floor of
    "without changing floors").

    Args:
        formula: the gold formula (token string).
        example: the prepared command.
        lifted: the model is lifted.

    Returns:
        The target tokens.
    """
    words = formula.split()
    sketch = bool(words) and words[0] in KINDS
    toks = words if sketch else formula_tokens(formula)
    if not lifted:
        return toks
    index = {name: k for k, name in enumerate(example.referents)}
    out = []
    for tok in toks:
        name = None if sketch and (tok in KINDS or tok == "or") else atom_name(tok)
        if name and name in index:
            tok = tok[: len(tok) - len(name)] + placeholder(index[name])
        out.append(tok)
    return out


@dataclass(frozen=True, slots=True)
class Translation:
    """The translation of one command.

    Attributes:
        sentence: the command.
        formula: the formula as a token string in the corpus' syntax (Spot-compatible);
            :attr:`ltl` is it as an :class:`apmdp.ltl.Formula`.
        lifted_sentence: the lifted command (lifted models), else None.
        lifted_formula: the model's lifted output (lifted models), else None.
        referents: ``referents[k]`` is the proposition of placeholder ``#k``.
        sketch: the task sketch (grounded) the formula was composed from (sketch models),
            else None.
        understood_as: the formula read back in plain English (None when the formula is
            outside the fragment that reads back).
        refusal: why the command was refused (only from ``translate_many(...,
            strict=False)``; ``formula`` is then empty), else None.
    """

    sentence: str
    formula: str
    lifted_sentence: str | None = None
    lifted_formula: str | None = None
    referents: tuple[str, ...] = field(default=())
    sketch: str | None = None
    understood_as: str | None = None
    refusal: str | None = None

    def __str__(self) -> str:
        return self.formula

    @property
    def ltl(self) -> Formula:
        """The translation as an :class:`apmdp.ltl.Formula`, to plan or build a task from.

        Raises:
            ParseError: the model's output does not parse (possible with unconstrained
                decoding), or the command was refused (``refusal``; no formula).
        """
        from apmdp import ltl

        return ltl.parse(self.formula)

    def parse(self) -> Formula:
        """The formula parsed by :func:`apmdp.ltl.parse` (the same as :attr:`ltl`).

        Returns:
            An :mod:`apmdp.ltl` formula (prints in Spot syntax with ``str``).
        """
        return self.ltl


class Translator:
    """A sequence-to-sequence model and its vocabularies.

    Args:
        config: the architecture and input treatment.
        source_vocab: command tokens.
        target_vocab: formula tokens.
        network: a torch network (:class:`~apmdp.lang.model.Seq2Seq`); with neither it nor
            ``backend``, a new one is built from the config (this needs torch).
        backend: the backend that runs the network (an
            :class:`~apmdp.lang.onnx_backend.OnnxBackend` for an ONNX export); exclusive
            with ``network``.
        meta: free-form provenance (training data, seed, epochs), stored in checkpoints.
    """

    def __init__(
        self,
        config: ModelConfig,
        source_vocab: Vocab,
        target_vocab: Vocab,
        network: Seq2Seq | None = None,
        *,
        backend: Backend | None = None,
        meta: dict[str, Any] | None = None,
    ) -> None:
        self.config = config
        self.source_vocab = source_vocab
        self.target_vocab = target_vocab
        if backend is not None and network is not None:
            raise InvalidArgumentError("give a Translator a network or a backend, not both")
        if backend is None:
            from apmdp.lang._torch import require_torch

            require_torch()
            from apmdp.lang.torch_backend import TorchBackend

            backend = TorchBackend(
                network,
                config=config,
                source_size=len(source_vocab),
                target_size=len(target_vocab),
            )
        self.backend: Backend = backend
        #: Where the model was loaded from (``kind``, ``path``, ``digest``; empty when built
        #: in memory): set by the loaders, used by the exporter and for provenance.
        self.origin: dict[str, str] = {}
        self.grammar: FormulaGrammar | SketchGrammar = (
            SketchGrammar(target_vocab.itos)
            if config.target == "sketch"
            else FormulaGrammar(target_vocab.itos, coverage=config.coverage)
        )
        self.meta = dict(meta or {})

    # -- data preparation ---------------------------------------------------------------
    def example(self, sentence: str, propositions: Iterable[str] | None = None) -> Example:
        """Prepare a command for this model (see :func:`make_example`)."""
        return make_example(sentence, lifted=self.config.lifted, propositions=propositions)

    def target(self, formula: str, example: Example) -> list[str]:
        """The model's target tokens for a gold formula (see :func:`make_target`)."""
        return make_target(formula, example, lifted=self.config.lifted)

    @property
    def network(self) -> Seq2Seq:
        """The torch network (models on the torch backend: checkpoints, training).

        Raises:
            InvalidArgumentError: the model runs on ONNX Runtime (an export has no torch
                network; load the ``.pt`` checkpoint it was exported from).
        """
        network = getattr(self.backend, "network", None)
        if network is None:
            raise InvalidArgumentError(
                f"this model runs on the {self.backend.name} backend and has no torch "
                "network; load the .pt checkpoint it was exported from"
            )
        return network  # type: ignore[no-any-return]

    def source_ids(self, sources: Sequence[Sequence[str]]) -> tuple[np.ndarray, np.ndarray]:
        """Pad a batch of source token sequences into id arrays.

        Args:
            sources: the token sequences (each non-empty).

        Returns:
            (B, S) int64 ids, padded with 0, and (B,) int64 lengths.

        Raises:
            TranslationError: a sequence is longer than the model reads.
        """
        limit = self.config.max_source_len
        ids = []
        for src in sources:
            if len(src) > limit:
                raise TranslationError(
                    f"the command has {len(src)} tokens; this model reads at most {limit}"
                )
            seq = self.source_vocab.encode(list(src)) or [self.source_vocab.unk]
            if self.config.reverse_source:
                seq = seq[::-1]
            ids.append(seq)
        width = max(len(s) for s in ids)
        padded = np.zeros((len(ids), width), dtype=np.int64)
        for i, seq in enumerate(ids):
            padded[i, : len(seq)] = seq
        return padded, np.array([len(s) for s in ids], dtype=np.int64)

    def encode_sources(self, sources: Sequence[Sequence[str]]) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`source_ids` as torch tensors (for training; needs torch).

        Args:
            sources: the token sequences (each non-empty).

        Returns:
            (B, S) ids and (B,) lengths.
        """
        from apmdp.lang._torch import require_torch

        th = require_torch()
        ids, lengths = self.source_ids(sources)
        return th.from_numpy(ids), th.from_numpy(lengths)

    def encode_targets(self, targets: Sequence[Sequence[str]]) -> torch.Tensor:
        """Pad a batch of target token sequences as ``<s> ... </s>`` id tensors (needs torch).

        Args:
            targets: the token sequences.

        Returns:
            (B, T) ids, padded with 0.
        """
        from apmdp.lang._torch import require_torch

        th = require_torch()
        limit = self.config.max_target_len
        ids = [
            [
                self.target_vocab.bos,
                *self.target_vocab.encode(list(t)[: limit - 1]),
                self.target_vocab.eos,
            ]
            for t in targets
        ]
        width = max(len(s) for s in ids)
        padded = th.zeros((len(ids), width), dtype=th.long)
        for i, seq in enumerate(ids):
            padded[i, : len(seq)] = th.tensor(seq, dtype=th.long)
        return padded

    # -- inference ----------------------------------------------------------------------
    def _allowed_atoms(self, example: Example, props: frozenset[str]) -> set[str] | None:
        if not self.config.constrained:
            return None
        atoms = {placeholder(k) for k in range(len(example.referents))}
        return atoms if self.config.target == "sketch" else atoms | props

    @property
    def max_places(self) -> int:
        """The most places one command may name.

        The placeholders the model can write, and no more than the most places of a
        training command (``meta["max_places"]``): past what it was trained on, a model's
        output is a guess, so such a command is refused rather than translated.
        """
        writable = sum(1 for t in self.target_vocab.itos if is_placeholder(t))
        trained = self.meta.get("max_places")
        if isinstance(trained, int) and not isinstance(trained, bool) and trained > 0:
            return min(writable, trained)
        return writable

    def _refusal(
        self, sentence: str, ex: Example, props: Sequence[str], strict: bool
    ) -> TranslationError | None:
        """Why a prepared command cannot be translated exactly (the error to raise), or None."""
        shown = _quote(sentence)
        if not ex.source:
            return TranslationError(f"cannot translate {shown}: the command is empty")
        if len(ex.source) > self.config.max_source_len:
            return TranslationError(
                f"cannot translate {shown}: it has {len(ex.source)} tokens, and this model "
                f"reads at most {self.config.max_source_len} (max_source_len); shorten it"
            )
        if not self.config.lifted:
            return None
        # a sketch model writes placeholders only: with none, it has nothing to write
        if not ex.referents and (strict or self.config.target == "sketch"):
            return TranslationError(
                f"cannot translate {shown}: it names none of the world's places "
                f"({_quote(', '.join(props))})"
            )
        if len(ex.referents) > self.max_places:
            return CoverageError(
                f"cannot translate {shown}: it names {len(ex.referents)} places "
                f"({', '.join(ex.referents)}), and this model handles at most {self.max_places} "
                "(the most it was trained on); split the command",
                tuple(ex.referents[self.max_places :]),
            )
        if self.config.coverage:
            unplaced = tuple(unplaced_words(ex.source, known=self.source_vocab.stoi))
            if unplaced:
                quoted = ", ".join(_quote(w) for w in unplaced)
                return CoverageError(
                    f"cannot translate {shown}: could not place {quoted}: "
                    f"{'it is' if len(unplaced) == 1 else 'they are'} not among the world's "
                    f"places ({_quote(', '.join(props))})",
                    unplaced,
                )
        return None

    def _finish(self, sentence: str, ex: Example, toks: list[str]) -> Translation:
        """A decoded (lifted) output as a translation: grounded, composed, read back."""
        lifted_formula = " ".join(toks)
        if self.config.target == "sketch":
            sketch = parse_sketch(toks).substitute(ex.referents)
            return Translation(
                sentence,
                sketch.formula_text(),
                " ".join(ex.source),
                lifted_formula,
                ex.referents,
                sketch=str(sketch),
                understood_as=verbalise(sketch),
            )
        try:
            formula = ground(toks, ex.referents)
        except IndexError:  # unconstrained decoding may name a missing #k
            formula = lifted_formula
        return Translation(
            sentence,
            formula,
            " ".join(ex.source),
            lifted_formula,
            ex.referents,
            understood_as=read_back(formula),
        )

    def translate_many(
        self,
        sentences: Sequence[str],
        *,
        propositions: Iterable[str] | None = None,
        batch_size: int = 256,
        strict: bool = True,
    ) -> list[Translation]:
        """Translate a batch of commands.

        Args:
            sentences: the commands.
            propositions: the world's propositions (default: the corpus' twelve); the only
                atoms a constrained model may write.
            batch_size: commands per forward pass.
            strict: raise on a command that names none of the propositions (lifted models);
                when False it is translated anyway (with only literal propositions to use),
                except by a sketch model, which writes placeholders only: such a command is
                then returned refused (``refusal``), as is any command it cannot translate.

        Returns:
            One translation per command, in order.

        Raises:
            TranslationError: (strict) a command is empty or names no proposition.
        """
        props = tuple(lexicon(propositions).propositions)
        prop_set = frozenset(props)
        results: list[Translation | None] = [None] * len(sentences)
        todo: list[tuple[int, Example]] = []
        for i, s in enumerate(sentences):
            if not isinstance(s, str):
                raise TranslationError(f"cannot translate {s!r}: the command is not a string")
            ex = self.example(s, props)
            error = self._refusal(s, ex, props, strict)
            if error is not None:
                if strict:
                    raise error
                results[i] = Translation(
                    s, "", " ".join(ex.source), None, ex.referents, refusal=str(error)
                )
                continue
            todo.append((i, ex))
        for start in range(0, len(todo), batch_size):
            chunk = todo[start : start + batch_size]
            src, lengths = self.source_ids([ex.source for _, ex in chunk])
            grammar = self.grammar if self.config.constrained else None
            allowed = [self._allowed_atoms(ex, prop_set) for _, ex in chunk]
            decoded = greedy_decode(
                self.backend,
                src,
                lengths,
                bos=self.target_vocab.bos,
                eos=self.target_vocab.eos,
                max_len=self.config.max_target_len,
                grammar=grammar,
                referents=allowed,
            )
            for (i, ex), ids in zip(chunk, decoded, strict=True):
                toks = [t for t in self.target_vocab.decode(ids) if t not in (BOS, EOS)]
                if self.config.lifted:
                    results[i] = self._finish(sentences[i], ex, toks)
                else:
                    formula = " ".join(toks)
                    results[i] = Translation(
                        sentences[i], formula, understood_as=read_back(formula)
                    )
        return [r for r in results if r is not None]

    def translate(self, sentence: str, *, propositions: Iterable[str] | None = None) -> Translation:
        """Translate one command.

        Args:
            sentence: the command.
            propositions: the world's propositions (default: the corpus' twelve).

        Returns:
            The translation.

        Raises:
            TranslationError: the command is empty or names none of the propositions.
        """
        return self.translate_many([sentence], propositions=propositions)[0]

    def parameter_count(self) -> int:
        """Number of trained parameters."""
        return self.backend.parameter_count()
