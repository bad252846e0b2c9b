"""Training: Adam on cross-entropy, seeded, with a progress bar.

Two presets: :data:`BASELINE` is the paper's model as coded (GRU with attention, embeddings
50, hidden 256, dropout 0.2, reversed source, batch 1, teacher forcing 0.5, about 1.7
epochs, Adam 1e-3, free decoding over plain words); :data:`LIFTED` is this project's model
(lifted commands, a small bidirectional encoder, mini-batches, word dropout, decoding
constrained by the LTL grammar).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from apmdp import ltl
from apmdp.errors import ApmdpError, CorpusError
from apmdp.lang.corpus import Pair
from apmdp.lang.lifting import is_placeholder, placeholder
from apmdp.lang.model import ModelConfig
from apmdp.lang.sketch import KINDS, from_formula, parse_sketch
from apmdp.lang.tokens import Vocab
from apmdp.lang.translator import Translator, lexicon, make_example, make_target

__all__ = [
    "BASELINE",
    "LIFTED",
    "LTL_COVERAGE",
    "PRESETS",
    "SKETCH",
    "Preset",
    "TrainConfig",
    "as_sketch",
    "seed_int",
    "synthetic_pairs",
    "train",
    "with_epochs",
]


#: Placeholders every lifted model can write (so at most this many places per command).
MAX_PLACES = 10


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings.

    Attributes:
        epochs: passes over the data (fractional: the reference trains 1.7 epochs).
        batch_size: examples per Adam step.
        lr: Adam learning rate.
        teacher_forcing: probability of feeding the gold previous token.
        word_dropout: probability of replacing a source word (not a placeholder) by
            ``<unk>`` during training, so unseen words at test time are familiar.
        clip: gradient norm clipping (0 for none).
        threads: torch CPU threads while training.
    """

    epochs: float = 8.0
    batch_size: int = 32
    lr: float = 3e-3
    teacher_forcing: float = 1.0
    word_dropout: float = 0.1
    clip: float = 5.0
    threads: int = 1


@dataclass(frozen=True)
class Preset:
    """A named model and training configuration.

    Attributes:
        name: the preset's name.
        model: the architecture.
        training: the optimisation settings.
    """

    name: str
    model: ModelConfig
    training: TrainConfig


BASELINE = Preset(
    "baseline",
    ModelConfig(
        lifted=False,
        embedding=50,
        hidden=256,
        bidirectional=False,
        dropout=0.2,
        reverse_source=True,
        constrained=False,
    ),
    TrainConfig(epochs=1.7, batch_size=1, lr=1e-3, teacher_forcing=0.5, word_dropout=0.0, clip=0.0),
)
LIFTED = Preset("lifted", ModelConfig(), TrainConfig())
#: The shipped model's configuration: lifted commands to task sketches
#: (:mod:`apmdp.lang.sketch`), decoding constrained by the sketch grammar with coverage, so
#: every place named gets a role; the formula is composed by rule.
SKETCH = Preset(
    "sketch",
    ModelConfig(target="sketch", coverage=True, max_source_len=128, max_target_len=40),
    TrainConfig(epochs=3.0, batch_size=64, lr=3e-3, word_dropout=0.1),
)
#: The compared alternative: lifted commands straight to LTL tokens, with coverage.
LTL_COVERAGE = Preset(
    "ltl-coverage",
    ModelConfig(coverage=True, max_source_len=128, max_target_len=200),
    TrainConfig(epochs=3.0, batch_size=64, lr=3e-3, word_dropout=0.1),
)
PRESETS = {p.name: p for p in (BASELINE, LIFTED, SKETCH, LTL_COVERAGE)}


def seed_int(seed: int | np.random.Generator | None) -> int:
    """An integer seed from an int, a numpy Generator (one draw) or None (fresh entropy).

    Args:
        seed: the seed.

    Returns:
        A non-negative integer below 2**31.
    """
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**31 - 1))
    if seed is None:
        return int(np.random.default_rng().integers(0, 2**31 - 1))
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(
            f"seed must be a non-negative int, a numpy Generator or None, not {seed!r}"
        )
    return int(seed) % (2**31 - 1)


def _check_pairs(pairs: Sequence[Pair]) -> None:
    if not pairs:
        raise CorpusError("no training pairs")
    for i, p in enumerate(pairs):
        if not isinstance(p, Pair):
            raise CorpusError(f"training item {i} is a {type(p).__name__}, not a Pair")


def train(
    pairs: Sequence[Pair],
    *,
    preset: Preset = LIFTED,
    model: ModelConfig | None = None,
    training: TrainConfig | None = None,
    propositions: Iterable[str] | None = None,
    seed: int | np.random.Generator | None = 0,
    progress: bool = True,
    meta: dict[str, Any] | None = None,
) -> Translator:
    """Train a model on command/formula pairs.

    Args:
        pairs: the training data.
        preset: the configuration to start from (:data:`LIFTED` or :data:`BASELINE`).
        model: overrides the preset's architecture.
        training: overrides the preset's optimisation settings.
        propositions: the propositions the commands name (for lifting; default: corpus').
        seed: seeds the shuffles, initialisation, dropout and teacher forcing.
        progress: show a progress bar (only when stderr is a terminal).
        meta: provenance to store in the checkpoint (data description, command).

    Returns:
        The trained model, in evaluation mode.

    Raises:
        CorpusError: there are no pairs, or an item is not a :class:`Pair`.
    """
    _check_pairs(pairs)
    mcfg = model or preset.model
    tcfg = training or preset.training
    props = lexicon(propositions).propositions
    rng = np.random.default_rng(seed_int(seed))
    torch_seed = int(rng.integers(0, 2**31 - 1))
    threads_before = torch.get_num_threads()
    torch.set_num_threads(max(1, tcfg.threads))
    try:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(torch_seed)
            return _train(pairs, mcfg, tcfg, props, rng, progress, preset, meta, torch_seed)
    finally:
        torch.set_num_threads(threads_before)


def _train(
    pairs: Sequence[Pair],
    mcfg: ModelConfig,
    tcfg: TrainConfig,
    props: Sequence[str],
    rng: np.random.Generator,
    progress: bool,
    preset: Preset,
    meta: dict[str, Any] | None,
    torch_seed: int,
) -> Translator:
    # vocabularies from the training data
    examples = [make_example(p.sentence, lifted=mcfg.lifted, propositions=props) for p in pairs]
    left_out = 0
    if mcfg.target == "sketch":
        # LTL gold (a corpus) is read back as sketches; pairs outside the fragment, or whose
        # sketch does not give every named place a role, cannot teach coverage: left out
        kept = []
        for p, ex in zip(pairs, examples, strict=True):
            sketch = as_sketch(p.formula, ex.referents)
            if sketch is None:
                left_out += 1
            else:
                kept.append((Pair(p.sentence, sketch), ex))
        if not kept:
            raise CorpusError("no training pair reads back as a sketch that covers its places")
        pairs = [p for p, _ in kept]
        examples = [ex for _, ex in kept]
    targets = [
        make_target(p.formula, ex, lifted=mcfg.lifted)
        for p, ex in zip(pairs, examples, strict=True)
    ]
    extra = [placeholder(k) for k in range(MAX_PLACES)] if mcfg.lifted else []
    src_vocab = Vocab(dict.fromkeys([*Vocab.build(ex.source for ex in examples).itos[4:], *extra]))
    tgt_vocab = Vocab(dict.fromkeys([*Vocab.build(targets).itos[4:], *extra]))
    info = {
        "preset": preset.name,
        "model": mcfg.to_dict(),
        "training": asdict(tcfg),
        "pairs": len(pairs),
        "pairs_left_out": left_out,
        "max_places": max((len(ex.referents) for ex in examples), default=0),
        "propositions": list(props),
        "torch_seed": torch_seed,
        "torch": torch.__version__,
        **(meta or {}),
    }
    translator = Translator(mcfg, src_vocab, tgt_vocab, meta=info)
    net = translator.network
    net.train()
    src_ids = [translator.encode_sources([ex.source])[0][0] for ex in examples]
    optimiser = torch.optim.Adam(net.parameters(), lr=tcfg.lr)
    loss_fn = torch.nn.CrossEntropyLoss(ignore_index=0)
    n = len(pairs)
    steps = max(1, math.ceil(tcfg.epochs * n / tcfg.batch_size))
    placeholder_ids = torch.tensor(
        [i for i, t in enumerate(src_vocab.itos) if is_placeholder(t) or i < 4], dtype=torch.long
    )
    generator = torch.Generator().manual_seed(torch_seed)
    order: list[int] = []
    bar = tqdm(
        total=steps,
        desc=f"train {preset.name}",
        unit="step",
        disable=not progress or not sys.stderr.isatty(),
        leave=False,
    )
    running = 0.0
    for step in range(steps):
        if len(order) < tcfg.batch_size:
            order += rng.permutation(n).tolist()
        batch, order = order[: tcfg.batch_size], order[tcfg.batch_size :]
        src, lengths = _pad([src_ids[i] for i in batch])
        if tcfg.word_dropout > 0:
            drop = torch.rand(src.shape, generator=generator) < tcfg.word_dropout
            drop &= ~torch.isin(src, placeholder_ids)
            src = src.masked_fill(drop, src_vocab.unk)
        tgt = translator.encode_targets([targets[i] for i in batch])
        logits = net(src, lengths, tgt, teacher_forcing=tcfg.teacher_forcing, generator=generator)
        loss = loss_fn(logits.reshape(-1, logits.size(-1)), tgt[:, 1:].reshape(-1))
        optimiser.zero_grad()
        loss.backward()
        if tcfg.clip > 0:
            torch.nn.utils.clip_grad_norm_(net.parameters(), tcfg.clip)
        optimiser.step()
        running = 0.98 * running + 0.02 * loss.item() if step else loss.item()
        bar.update(1)
        if step % 50 == 0:
            bar.set_postfix(loss=f"{running:.3f}")
    bar.close()
    translator.meta["final_loss"] = round(running, 5)
    translator.meta["steps"] = steps
    net.eval()
    return translator


def _pad(seqs: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    lengths = torch.tensor([int((s != 0).sum()) for s in seqs], dtype=torch.long)
    width = int(lengths.max())
    out = torch.zeros((len(seqs), width), dtype=torch.long)
    for i, s in enumerate(seqs):
        out[i, : lengths[i]] = s[: lengths[i]]
    return out, lengths


def synthetic_pairs(
    preset: Preset,
    n: int,
    *,
    propositions: Iterable[str] | None = None,
    seed: int | np.random.Generator | None = 0,
) -> list[Pair]:
    """Training pairs from the synthetic grammar, in the form a preset learns.

    Sketch models learn the sketches of :func:`apmdp.lang.synthetic.generate_sketches`; the
    ``ltl-coverage`` model learns the same commands with the composed formulas; the
    earlier presets (``lifted``, ``baseline``) keep the five-template grammar.

    Args:
        preset: the preset to train.
        n: the number of pairs.
        propositions: the names to refer to (default: the corpus' twelve).
        seed: the random source.

    Returns:
        The pairs.
    """
    from apmdp.lang.synthetic import generate, generate_sketches

    if preset.model.target == "sketch":
        return generate_sketches(n, seed=seed, propositions=propositions)
    if preset.model.coverage:
        return [
            Pair(p.sentence, parse_sketch(p.formula).formula_text())
            for p in generate_sketches(n, seed=seed, propositions=propositions)
        ]
    return generate(n, propositions=propositions, seed=seed)


def as_sketch(formula: str, referents: Sequence[str]) -> str | None:
    """A training target as a sketch: a sketch as it is, an LTL formula read back.

    Args:
        formula: the gold (sketch tokens, or LTL in corpus or Spot syntax).
        referents: the places the command names.

    Returns:
        The sketch's text, or None when the formula is outside the fragment or its sketch
        leaves a named place without a role.
    """
    toks = formula.split()
    if toks and toks[0] in KINDS:
        return formula
    try:
        sketch = from_formula(ltl.parse(formula))
    except ApmdpError:
        return None
    if sketch is None or set(sketch.places) != set(referents):
        return None
    return str(sketch)


def with_epochs(preset: Preset, epochs: float) -> Preset:
    """A copy of a preset with another number of epochs.

    Args:
        preset: the preset.
        epochs: passes over the data.

    Returns:
        The new preset.
    """
    return replace(preset, training=replace(preset.training, epochs=epochs))
