"""The ``apmdp`` command.

Each subcommand is registered by one function ``register_<name>(subparsers)`` listed in
:data:`REGISTRARS`; it adds its parser and sets ``func`` to the handler, which takes the
parsed arguments and returns the exit status. To add a subcommand, write its register
function (here or in its own module) and append it to :data:`REGISTRARS`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from apmdp._messages import one_line, quote
from apmdp.bench.cli import register_bench
from apmdp.cli_fly import register_fly
from apmdp.cli_plan import refused, register_plan
from apmdp.cli_show import register_automaton, register_world
from apmdp.errors import ApmdpError, CoverageError

__all__ = ["REGISTRARS", "ArgumentParser", "StdoutError", "build_parser", "main"]

Subparsers = Any  # argparse._SubParsersAction (private type)


def _propositions(text: str | None) -> list[str] | None:
    if text is None:
        return None
    return [p.strip() for p in text.split(",") if p.strip()]


def _add_model(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--model",
        help="language model: an ONNX export's NAME.json or a .pt checkpoint (needs torch); "
        "default: the shipped model",
    )


def _add_propositions(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--propositions",
        help="comma-separated proposition names of the world (default: the corpus' twelve)",
    )


# -- apmdp translate -------------------------------------------------------------------------
def _cmd_translate(args: argparse.Namespace) -> int:
    from apmdp.lang import load_model

    model = load_model(args.model)
    props = _propositions(args.propositions)
    try:
        results = model.translate_many(args.sentence, propositions=props)
    except CoverageError as exc:
        return refused(exc)
    for r in results:
        if args.json:
            print(
                json.dumps(
                    {
                        "sentence": r.sentence,
                        "formula": r.formula,
                        "lifted_sentence": r.lifted_sentence,
                        "lifted_formula": r.lifted_formula,
                        "referents": list(r.referents),
                        "sketch": r.sketch,
                        "understood_as": r.understood_as,
                    }
                )
            )
        else:
            print(r.formula)
            if r.understood_as is not None:
                print(f"  understood: {r.understood_as}")
    return 0


def register_translate(sub: Subparsers) -> None:
    """Register ``apmdp translate "sentence" ...`` on ``sub``, the ``apmdp`` subparsers."""
    p = sub.add_parser("translate", help="translate English commands to LTL")
    p.add_argument("sentence", nargs="+", help="one or more commands (each one argument)")
    _add_model(p)
    _add_propositions(p)
    p.add_argument("--json", action="store_true", help="one JSON object per command")
    p.set_defaults(func=_cmd_translate)


# -- apmdp lang ... --------------------------------------------------------------------------
def _cmd_lang_train(args: argparse.Namespace) -> int:
    from apmdp.lang._torch import require_torch

    require_torch()
    from apmdp.lang.checkpoint import save_checkpoint
    from apmdp.lang.corpus import read_corpus
    from apmdp.lang.train import PRESETS, synthetic_pairs, with_epochs
    from apmdp.lang.train import train as run_train

    preset = PRESETS[args.preset]
    if args.epochs is not None:
        preset = with_epochs(preset, args.epochs)
    props = _propositions(args.propositions)
    if args.synthetic:
        pairs = synthetic_pairs(preset, args.synthetic_size, propositions=props, seed=args.seed)
        data = {"data": "synthetic", "synthetic_size": args.synthetic_size}
    else:
        pairs = read_corpus(args.corpus, augmented=not args.original, gold=args.gold)
        data = {
            "data": "corpus",
            "augmented": not args.original,
            "gold": args.gold,
        }
    meta = {**data, "seed": args.seed, "command": "apmdp " + " ".join(sys.argv[1:])}
    model = run_train(
        pairs,
        preset=preset,
        propositions=props,
        seed=args.seed,
        progress=not args.quiet,
        meta=meta,
    )
    save_checkpoint(args.out, model)
    if not args.quiet:
        print(
            f"trained {preset.name} on {len(pairs)} pairs "
            f"({model.parameter_count()} parameters, final loss {model.meta['final_loss']}) "
            f"-> {args.out}",
            file=sys.stderr,
        )
    return 0


def _cmd_lang_eval(args: argparse.Namespace) -> int:
    from apmdp._fileio import atomic_write_text
    from apmdp.lang import load_model
    from apmdp.lang.corpus import read_corpus, read_pairs
    from apmdp.lang.evaluate import SemanticJudge, corpus_alphabet, score

    model = load_model(args.model)
    props = _propositions(args.propositions)
    if args.pairs:
        pairs = read_pairs(args.pairs, gold=args.gold or "written")
    else:
        pairs = read_corpus(args.corpus, augmented=not args.original, gold=args.gold or "intent")
    predictions = model.translate_many(
        [p.sentence for p in pairs], propositions=props, strict=False
    )
    alphabet = corpus_alphabet(props) if props else corpus_alphabet()
    result = score(
        predictions,
        pairs,
        world=SemanticJudge(alphabet),
        full=SemanticJudge(None),
        normalize=args.normalize,
    )
    errors = result.errors()
    summary: dict[str, Any] = {
        **result.summary(),
        "headline": "semantic (world alphabet)",
        "errors_file": str(args.errors),
        "confusion": [{"gold": g, "predicted": p, "count": n} for g, p, n in result.confusion(10)],
    }
    atomic_write_text(args.errors, json.dumps(errors, indent=1) + "\n")
    text = (
        f"n={result.n} exact={result.exact:.4f} semantic={result.semantic:.4f} "
        f"semantic_all={result.semantic_all:.4f} parse_rate={result.parse_rate:.4f}\n"
        f"{len(errors)} semantic errors written to {args.errors}"
    )
    print(json.dumps(summary, indent=1) if args.json else text)
    return 0


def _cmd_lang_export(args: argparse.Namespace) -> int:
    from apmdp.lang._torch import require_torch

    require_torch("exporting a model")
    from apmdp.lang.export import export_checkpoint

    manifest = export_checkpoint(args.model, args.out)
    if not args.quiet:
        from apmdp.lang.onnx_backend import GRAPHS, graph_path

        files = ", ".join(str(graph_path(manifest, g)) for g in GRAPHS)
        print(f"exported {args.model} -> {manifest} ({files})", file=sys.stderr)
    return 0


def _cmd_lang_pairs(args: argparse.Namespace) -> int:
    from apmdp.lang.corpus import read_corpus, write_pairs

    pairs = read_corpus(args.corpus, augmented=not args.original, gold=args.gold)
    write_pairs(args.out, pairs)
    print(f"{len(pairs)} pairs -> {args.out}", file=sys.stderr)
    return 0


def register_lang(sub: Subparsers) -> None:
    """Register ``apmdp lang train|eval|export|pairs`` on ``sub``, the ``apmdp`` subparsers."""
    from apmdp.lang import SHIPPED_PAIRS

    lang = sub.add_parser("lang", help="language grounding: train and evaluate models")
    lsub = lang.add_subparsers(dest="lang_command", required=True, metavar="COMMAND")

    t = lsub.add_parser("train", help="train a model and save it (atomically)")
    src = t.add_mutually_exclusive_group(required=True)
    src.add_argument("--corpus", type=Path, help="corpus folder (line-aligned files)")
    src.add_argument("--synthetic", action="store_true", help="train on the synthetic grammar")
    t.add_argument("--out", type=Path, required=True, help="checkpoint to write")
    t.add_argument(
        "--preset",
        choices=["sketch", "ltl-coverage", "lifted", "baseline"],
        default="sketch",
        help="sketch (the shipped recipe), ltl-coverage (the compared approach), lifted "
        "(lifted LTL, the earlier model), baseline (the paper's)",
    )
    t.add_argument("--gold", choices=["intent", "written"], default="intent")
    t.add_argument("--original", action="store_true", help="the original, not augmented, files")
    t.add_argument("--epochs", type=float, help="override the preset's epochs")
    t.add_argument("--synthetic-size", type=int, default=SHIPPED_PAIRS, help="synthetic pairs")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_propositions(t)
    t.set_defaults(func=_cmd_lang_train)

    e = lsub.add_parser("eval", help="exact and semantic accuracy of a model")
    data = e.add_mutually_exclusive_group(required=True)
    data.add_argument("--pairs", type=Path, help="two-column TSV: sentence<TAB>formula")
    data.add_argument("--corpus", type=Path, help="corpus folder (line-aligned files)")
    e.add_argument("--original", action="store_true", help="with --corpus: original files")
    e.add_argument(
        "--gold",
        choices=["intent", "written"],
        help="rewrite to intent gold or keep as written (default: written for --pairs, "
        "intent for --corpus)",
    )
    e.add_argument("--normalize", action="store_true", help="normalise spelling for exact")
    e.add_argument("--errors", type=Path, default=Path("lang-errors.json"))
    e.add_argument("--json", action="store_true", help="print the summary as JSON")
    _add_model(e)
    _add_propositions(e)
    e.set_defaults(func=_cmd_lang_eval)

    x = lsub.add_parser(
        "export",
        help="export a .pt checkpoint to ONNX (runs on ONNX Runtime, without torch)",
        description="Write NAME.json (manifest: config, vocabularies, digests), "
        "NAME.encoder.onnx and NAME.decoder.onnx, verified against the checkpoint. "
        "The shipped model: apmdp lang export --model python/apmdp/lang/data/default.pt",
    )
    x.add_argument("--model", type=Path, required=True, help="the .pt checkpoint")
    x.add_argument(
        "--out",
        help="the manifest NAME.json, or a folder (gets <checkpoint name>.json); "
        "default: beside the checkpoint",
    )
    x.add_argument("--quiet", action="store_true", help="no summary line")
    x.set_defaults(func=_cmd_lang_export)

    p = lsub.add_parser("pairs", help="write corpus files as a two-column TSV")
    p.add_argument("--corpus", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--original", action="store_true")
    p.add_argument("--gold", choices=["intent", "written"], default="intent")
    p.set_defaults(func=_cmd_lang_pairs)


#: The subcommand registrars, in help order.
REGISTRARS: list[Callable[[Subparsers], None]] = [
    register_plan,
    register_world,
    register_automaton,
    register_fly,
    register_translate,
    register_lang,
    register_bench,
]


class ArgumentParser(argparse.ArgumentParser):
    """The parser of ``apmdp`` and its subcommands: a usage error is one line.

    argparse prints the usage (often six lines or more) before its message; here the
    message is one escaped, bounded line ``apmdp: error: ...`` with a pointer to
    ``--help``, and the exit status is 2.
    """

    def error(self, message: str) -> NoReturn:
        """Print ``message`` as one line and exit with status 2.

        Args:
            message: argparse's message.
        """
        self.exit(2, f"apmdp: error: {one_line(message)} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``apmdp`` argument parser with every registered subcommand.

    Returns:
        The parser.
    """
    parser = ArgumentParser(
        prog="apmdp", description="Planning with state abstractions for LTL tasks."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in REGISTRARS:
        register(sub)
    return parser


def _say(line: str) -> None:
    """Print one line on stderr; a broken stderr is ignored (there is nowhere else)."""
    with contextlib.suppress(OSError, ValueError):
        print(line, file=sys.stderr, flush=True)


def _silence_stdout() -> None:
    """Point stdout at devnull, so that the interpreter's last flush cannot fail again."""
    with contextlib.suppress(AttributeError, OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


class StdoutError(OSError):
    """Standard output cannot be written (a full device, an I/O error)."""


class _GuardedStdout:
    """``sys.stdout`` during a command: a failed write says that it was standard output.

    A closed pipe stays a ``BrokenPipeError`` (a quiet end with status 141).
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return int(self._stream.write(text))
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from exc

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise StdoutError(exc.errno, exc.strerror) from exc

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _error(message: object) -> int:
    _say(f"apmdp: error: {one_line(message)}")
    return 2


def _os_error(exc: OSError) -> int:
    what = exc.strerror or str(exc) or type(exc).__name__
    if isinstance(exc, StdoutError):
        _silence_stdout()
        return _error(f"cannot write to standard output: {what}")
    if exc.filename is not None:
        what = f"{quote(exc.filename)}: {what}"
    return _error(what)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``apmdp`` command: the one error boundary of the command line.

    Every error of apmdp's hierarchy (:class:`~apmdp.errors.ApmdpError`) and every
    ``OSError`` (an unwritable file, standard output on a full device) becomes one line
    ``apmdp: error: ...`` on stderr, escaped and at most a few hundred characters, and
    status 2. Ctrl-C ends with status 130 and one short line; a closed stdout (``apmdp
    ... | head``) ends quietly with 141. Usage errors are one line and status 2.

    Args:
        argv: the arguments (default: ``sys.argv[1:]``).

    Returns:
        The exit status: the subcommand's (0 done, 1 no plan, ...), 2 on an error, 130 on
        Ctrl-C, 141 when stdout was closed.
    """
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)  # type: ignore[assignment]
    try:
        args = build_parser().parse_args(argv)
        status = int(args.func(args))
        sys.stdout.flush()  # here, not at exit: a full stdout is an error of this command
        return status
    except KeyboardInterrupt:
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            _silence_stdout()
        _say("apmdp: interrupted")
        return 130
    except BrokenPipeError:
        # The reader went away (`apmdp plan ... | head`): stop quietly, as Unix tools do.
        _silence_stdout()
        return 141
    except ApmdpError as exc:
        return _error(exc)
    except OSError as exc:
        return _os_error(exc)
    except SystemExit as exc:  # --help, or a usage error: its text must reach stdout too
        if exc.code in (0, None):
            try:
                sys.stdout.flush()
            except OSError as err:
                return _os_error(err)
        raise
    finally:
        sys.stdout = stdout


if __name__ == "__main__":
    raise SystemExit(main())
