"""The ``eirl train-decoder`` command: cross-validation, the pruning sweep and the exported model.

Registered by :func:`add_parser` on the ``eirl`` command's subparsers; :func:`train_decoder` runs it.
Writes into ``--out``: ``metrics.json`` (every table, the settings and the command),
``cv_table.md``, ``accuracy_vs_pruning.png`` (the paper's Fig. 8) and, unless ``--export-rate
none``, ``decoder.safetensors`` (trained on all windows of the task at that rate) and
``dense.safetensors`` (its dense pre-trained model, for the size comparison) and
``final_state.pt`` (both torch state dicts).

``--export-holdout-fold K`` trains the exported model on every recording except fold K of the
segment protocol (``folds(labels, recordings, "segment", --folds, --seed)``, the split the demo's EEG
pool uses with K = 0, 5 folds, seed 0); the model's metrics then carry ``holdout`` = {protocol, fold,
folds, seed, recordings (the held-out global recording ids), windows, accuracy, confusion} so the
held-out pool can be rebuilt and checked.

``--executor serial|process|ray`` runs the independent (protocol, fold) units in this process, in
``--jobs`` worker processes, or as Ray tasks (the `ray` extra; a local cluster of ``--jobs`` CPUs,
or the cluster at ``--ray-address``, ``auto`` for the running one); the numbers are the same. A
unit that fails twice is named in the error, and nothing is written.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _default_data() -> str | None:
    return os.environ.get("EIRL_BONN_DIR") or None


def recorded_command(argv: list[str]) -> str:
    """The command line as ``metrics.json`` records it, the same on every machine: the data
    folder as ``$EIRL_BONN_DIR`` (wherever it was), an absolute ``--out`` as its last component
    (a relative one as given), every other argument as typed. ``argv`` is what follows
    ``eirl train-decoder``."""
    out: list[str] = []
    it = iter(argv)
    for arg in it:
        name, eq, value = arg.partition("=")
        if name in ("--data", "--out"):
            if not eq:
                value = next(it, "")
            if name == "--data":
                value = "$EIRL_BONN_DIR"
            elif Path(value).is_absolute():
                value = Path(value).name
            out += [name, value]
        else:
            out.append(arg)
    # shlex.join would quote the variable; it is the one word left for the shell to expand.
    return " ".join(
        "$EIRL_BONN_DIR" if a == "$EIRL_BONN_DIR" else shlex.quote(a) for a in ["eirl", "train-decoder", *out]
    )


def _own_argv(args: argparse.Namespace) -> list[str]:
    """The arguments after ``train-decoder`` on the command line that parsed ``args``."""
    argv = list(getattr(args, "argv", None) or sys.argv[1:])
    return argv[argv.index("train-decoder") + 1 :] if "train-decoder" in argv else argv


def _rates(text: str) -> list[float]:
    if text == "all":
        from .sweep import RATES

        return list(RATES)
    try:
        return [float(r) for r in text.split(",") if r]
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"bad pruning rates {text!r}: {e}") from e


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Registers ``train-decoder`` on an argparse ``subparsers`` object; returns its parser."""
    p = subparsers.add_parser(
        "train-decoder",
        help="train SSGCNet on Bonn EEG with ADMM pruning: CV tables, sweep figure, exported model",
        description=__doc__,
    )
    p.add_argument("--data", default=_default_data(), help="Bonn root folder (env EIRL_BONN_DIR)")
    p.add_argument("--task", default="ABCD", choices=["A-E", "B-E", "C-E", "D-E", "ABCD", "ABCDE"])
    p.add_argument("--rates", type=_rates, default=[0.6], help="comma list of pruning rates, or 'all'")
    p.add_argument("--protocols", default="window,segment", help="comma list of window, segment")
    p.add_argument("--folds", type=int, default=5)
    p.add_argument("--fold-limit", type=int, default=None, help="run only the first folds (smoke runs)")
    p.add_argument("--recordings-per-set", type=int, default=100, help="subset of each set (smoke runs)")
    p.add_argument("--epochs-dense", type=int, default=30)
    p.add_argument("--epochs-admm", type=int, default=30)
    p.add_argument("--epochs-retrain", type=int, default=30)
    p.add_argument("--lr", type=float, default=1.5e-3)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--rho", type=float, default=1e-2)
    p.add_argument("--rho-growth", type=float, default=1.0)
    p.add_argument("--n", type=int, default=10, help="neighbourhood field of the WNFG")
    p.add_argument("--domain", default="time", choices=["time", "freq"])
    p.add_argument("--scaling", default="raw", choices=["raw", "standardize"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads per process (default 1)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes for the CV folds (default 1; same numbers)")
    p.add_argument(
        "--executor",
        choices=["serial", "process", "ray"],
        default=None,
        help="where the (protocol, fold) units run: serial, process (--jobs processes) or ray "
        "(a local cluster of --jobs CPUs, or --ray-address); default process if --jobs > 1, else serial",
    )
    p.add_argument("--ray-address", default=None, help="join this Ray cluster ('auto': the running one)")
    p.add_argument("--export-rate", default="0.6", help="rate of the exported model, or 'none'")
    p.add_argument(
        "--export-holdout-fold",
        type=int,
        default=None,
        help="train the exported model on all recordings except this fold of the segment protocol",
    )
    p.add_argument("--admm-lr-schedule", default="constant", choices=["constant", "cosine"])
    p.add_argument(
        "--retrain-lr-schedule",
        default="cosine",
        choices=["constant", "cosine"],
        help="lr schedule of masked retraining (default cosine: lr to ~0 over its epochs)",
    )
    p.add_argument(
        "--recalibrate-bn",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="re-estimate BatchNorm statistics after retraining (default on)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    from ..stages import add_out_args

    add_out_args(p, None)
    p.set_defaults(func=train_decoder)
    return p


def _atomic_write(path: Path, text: str) -> None:
    from ..outputs import write_atomic

    write_atomic(path, text)


def _table_md(results: dict[str, Any], task: str) -> str:
    lines = [
        f"# {task}: five-fold CV, final-epoch test accuracy (mean ± std over folds)",
        "",
        "| rate | " + " | ".join(results) + " | nonzero / total |",
        "|---|" + "---|" * (len(results) + 1),
    ]
    keys = list(next(iter(results.values()))["table"])
    for key in keys:
        cells = []
        nz = None
        for res in results.values():
            row = res["table"][key]
            cells.append(f"{100 * row['accuracy_mean']:.1f} ± {100 * row['accuracy_std']:.1f} %")
            nz = row["nonzero_total"] or nz
        nzs = f"{nz[0]} / {nz[1]}" if nz else "dense"
        lines.append(f"| {key} | " + " | ".join(cells) + f" | {nzs} |")
    return "\n".join(lines) + "\n"


def _figure(results: dict[str, Any], task: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for protocol, res in results.items():
        keys = [k for k in res["table"] if k != "dense"]
        rates = [float(k) for k in keys]
        mean = [100 * res["table"][k]["accuracy_mean"] for k in keys]
        std = [100 * res["table"][k]["accuracy_std"] for k in keys]
        ax.errorbar(rates, mean, yerr=std, marker="o", capsize=3, label=f"{protocol} protocol")
        ax.axhline(100 * res["table"]["dense"]["accuracy_mean"], ls=":", lw=1, color=ax.lines[-1].get_color())
    ax.set_xlabel("pruning rate p")
    ax.set_ylabel("test accuracy (%)")
    ax.set_title(f"SSGCNet on Bonn {task}: accuracy against pruning rate")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".png", dir=path.parent)
    os.close(fd)
    fig.savefig(tmp, dpi=120)
    os.chmod(tmp, 0o644)
    plt.close(fig)
    os.replace(tmp, path)


#: What the `train` extra installs, by module name (a missing one is named in a one-line error).
TRAIN_MODULES = ("torch", "safetensors", "tqdm", "matplotlib")


def check_extra() -> None:
    """Raises ``ImportError`` naming the ``train`` extra when one of its packages is missing."""
    import importlib.util

    missing = [m for m in TRAIN_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise ImportError(f"needs the `train` extra ({', '.join(missing)} missing): pip install 'eirl[train]'")


def check_args(args: argparse.Namespace) -> None:
    """Every option of ``train-decoder``, checked before any output exists (``ValueError``)."""

    def at_least(name: str, value: int | None, low: int, high: int = 2**31 - 1) -> None:
        if value is not None and value < low:
            raise ValueError(f"--{name} {value} must be at least {low}")
        if value is not None and value > high:
            raise ValueError(f"--{name} {value} must be at most {high}")

    at_least("folds", args.folds, 2)
    at_least("fold-limit", args.fold_limit, 1)
    at_least("recordings-per-set", args.recordings_per_set, 1)
    at_least("n", args.n, 1)
    at_least("batch", args.batch, 1)
    at_least("threads", args.threads, 1)
    at_least("jobs", args.jobs, 1)
    at_least("seed", args.seed, 0, 2**32 - 1)  # torch seeds are seed * 1000 + k: within 64 bits
    for name in ("epochs_dense", "epochs_admm", "epochs_retrain"):
        at_least(name.replace("_", "-"), getattr(args, name), 0)
    if args.n >= 256:
        raise ValueError(f"--n {args.n} must be below the window length 256")
    for name in ("lr", "rho"):
        if not (getattr(args, name) > 0 and getattr(args, name) < float("inf")):
            raise ValueError(f"--{name} {getattr(args, name)} must be a positive finite number")
    if not (args.rho_growth >= 1.0 and args.rho_growth < float("inf")):
        raise ValueError(f"--rho-growth {args.rho_growth} must be a finite number >= 1")
    if not args.rates or any(not 0.0 <= r < 1.0 for r in args.rates):
        raise ValueError(f"--rates {args.rates} must be pruning rates in [0, 1)")
    protocols = [s for s in args.protocols.split(",") if s]
    if not protocols or any(p not in ("window", "segment") for p in protocols):
        raise ValueError(f"--protocols {args.protocols!r}: give a comma list of window, segment")
    if args.export_rate != "none":
        try:
            rate = float(args.export_rate)
        except ValueError:
            rate = float("nan")
        if not 0.0 <= rate < 1.0:
            raise ValueError(f"--export-rate {args.export_rate!r} must be a pruning rate in [0, 1) or 'none'")
    holdout = args.export_holdout_fold
    if holdout is not None and not 0 <= holdout < args.folds:
        raise ValueError(f"export holdout fold {holdout} is outside 0..{args.folds - 1}")


def check_executor(args: argparse.Namespace) -> None:
    """``--executor`` and ``--ray-address``, and the `ray` extra for ``ray`` (before any output)."""
    if getattr(args, "ray_address", None) is not None and args.executor != "ray":
        raise ValueError("--ray-address needs --executor ray")
    if getattr(args, "executor", None) == "ray":
        from .executors import check_ray

        check_ray()


def train_decoder(args: argparse.Namespace) -> int:
    """Runs the command; returns the exit status. Every option is checked and the `train` extra
    looked for before anything is written; the output folder is built whole or not at all
    (:func:`eirl.stages.atomic_dir`)."""
    from ..stages import atomic_dir, check_out_dir

    check_args(args)
    check_extra()
    check_executor(args)
    check_out_dir(Path(args.out), args.force)
    from .bonn import load_task

    if args.data is None:
        raise ValueError("no Bonn EEG folder: give --data DIR or set EIRL_BONN_DIR")
    data = load_task(args.data, args.task, args.recordings_per_set)
    with atomic_dir(Path(args.out), args.force) as out:
        return _train(args, data, out)


def _train(args: argparse.Namespace, data: Any, out: Path) -> int:
    import numpy as np
    import torch

    from .export import export
    from .folds import folds
    from .sweep import TrainParams, cross_validate_all, evaluate, prune, train_dense

    torch.set_num_threads(args.threads)
    params = TrainParams(
        epochs_dense=args.epochs_dense,
        epochs_admm=args.epochs_admm,
        epochs_retrain=args.epochs_retrain,
        lr=args.lr,
        batch=args.batch,
        rho=args.rho,
        rho_growth=args.rho_growth,
        n=args.n,
        domain=args.domain,
        scaling=args.scaling,
        seed=args.seed,
        admm_lr_schedule=args.admm_lr_schedule,
        retrain_lr_schedule=args.retrain_lr_schedule,
        progress=not args.no_progress,
        recalibrate_bn=args.recalibrate_bn,
    )
    params.check()
    export_rate = None if args.export_rate == "none" else float(args.export_rate)
    holdout = args.export_holdout_fold
    started = time.time()
    protocols = [s for s in args.protocols.split(",") if s]
    results = cross_validate_all(
        data.windows,
        data.labels,
        data.recordings,
        protocols,
        args.rates,
        params,
        args.folds,
        args.fold_limit,
        jobs=args.jobs,
        threads=args.threads,
        executor=args.executor,
        ray_address=args.ray_address,
    )
    cv_seconds = time.time() - started
    metrics: dict[str, Any] = {
        "task": args.task,
        "command": recorded_command(_own_argv(args)),
        "settings": params.settings(),
        "folds": args.folds,
        "fold_limit": args.fold_limit,
        "recordings_per_set": args.recordings_per_set,
        "rates": args.rates,
        "windows": len(data.labels),
        "class_names": data.class_names,
        "cv": {p: {"table": r["table"], "folds_run": r["folds_run"]} for p, r in results.items()},
        "cv_seconds": cv_seconds,
    }
    if export_rate is not None:
        classes = len(data.class_names)
        x, y = torch.from_numpy(data.windows), torch.from_numpy(data.labels)
        held_info: dict[str, Any] | None = None
        if holdout is not None:
            fold = folds(data.labels, data.recordings, "segment", args.folds, args.seed)
            train_idx, held_idx = np.flatnonzero(fold != holdout), np.flatnonzero(fold == holdout)
            xe, ye = x[held_idx], y[held_idx]
            x, y = x[train_idx], y[train_idx]
        dense, ld = train_dense(x, y, classes, params, params.seed * 1000 + 999)
        model, lp = prune(dense, x, y, export_rate, params, params.seed * 1000 + 998)
        if holdout is not None:
            acc, conf = evaluate(model, xe, ye, classes)
            held_info = {
                "protocol": "segment",
                "fold": holdout,
                "folds": args.folds,
                "seed": args.seed,
                "recordings": sorted(int(r) for r in np.unique(data.recordings[held_idx])),
                "windows": len(held_idx),
                "accuracy": acc,
                "confusion": conf.tolist(),
            }
        key = f"{export_rate:g}"
        model_metrics: dict[str, Any] = {
            "cv": {p: {k: v for k, v in r["table"].get(key, {}).items()} for p, r in results.items()},
            "trained_on": (
                "all windows of the task"
                if holdout is None
                else f"all recordings except fold {holdout} of the segment protocol "
                f"({args.folds} folds, seed {args.seed})"
            ),
            "settings": params.settings(),
            "final_losses": {"dense": ld, **lp},
        }
        if held_info is not None:
            model_metrics["holdout"] = held_info
        cm = None
        for protocol in ("segment", "window"):
            if protocol in results and key in results[protocol]["table"]:
                cm = results[protocol]["table"][key]["confusion"]
                model_metrics["confusion_protocol"] = protocol
                break
        model_metrics["confusion"] = cm
        common = {"task": args.task, "class_names": data.class_names}
        torch.save({"dense": dense.state_dict(), "pruned": model.state_dict()}, out / "final_state.pt")
        export(dense, out / "dense.safetensors", pruning_rate=0.0, metrics={}, **common)
        export(model, out / "decoder.safetensors", pruning_rate=export_rate, metrics=model_metrics, **common)
        metrics["export"] = {
            "rate": export_rate,
            "final_losses": model_metrics["final_losses"],
            "bytes_dense": (out / "dense.safetensors").stat().st_size,
            "bytes_pruned": (out / "decoder.safetensors").stat().st_size,
            "holdout": held_info,
        }
    metrics["seconds"] = time.time() - started
    _atomic_write(out / "metrics.json", json.dumps(metrics, indent=1) + "\n")
    _atomic_write(out / "cv_table.md", _table_md(results, args.task))
    _figure(results, args.task, out / "accuracy_vs_pruning.png")
    print(_table_md(results, args.task))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Runs ``train-decoder`` standalone (``python -m eirl.train.cli ...``)."""
    parser = argparse.ArgumentParser(prog="eirl")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
