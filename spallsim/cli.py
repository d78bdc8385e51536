"""Command line: ``spallsim simulate | generate | inspect | verify | train | evaluate | realism | bench | reproduce``.

Every argument is checked before any simulation starts; a bad one ends the command with one line
``spallsim: error: <message>`` on stderr, exit status 2, and no file written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import pyarrow as pa

from spallsim import __version__, plotting, reproduce
from spallsim._validate import check_choice, check_output_folder
from spallsim.bench import cli as bench_cli
from spallsim.datasets import write_table_atomic
from spallsim.gen import Bearing, Case, Operating, simulate_batch
from spallsim.gen.parameters import DEFECT_CLASSES


class _ArgumentError(ValueError):
    """argparse's own complaints, reported like every other bad input."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _ArgumentError(message)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="spallsim", description="Labelled synthetic vibration of defective rolling-element bearings.")
    parser.add_argument("--version", action="version", version=f"spallsim {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sim = sub.add_parser("simulate", help="simulate one bearing and write its signals to Parquet")
    sim.add_argument("--bearing", default="6205", help="catalog name (default 6205)")
    sim.add_argument("--length-mm", type=float, help="defect length along the rolling direction [mm]")
    sim.add_argument("--depth-mm", type=float, help="defect depth [mm]")
    sim.add_argument("--angle-deg", type=float, default=0.0,
                     help="defect centre from the bottom (race defects, at t = 0 for the inner race) or from the "
                          "outward direction on the ball [deg]")
    sim.add_argument("--fault", default="outer_race", help="outer_race (default), inner_race or ball")
    sim.add_argument("--ball", type=int, default=0, help="the defective ball of --fault ball (default 0)")
    sim.add_argument("--rpm", type=float, required=True, help="shaft speed [rev/min]")
    sim.add_argument("--load-n", type=float, required=True, help="radial load [N]")
    sim.add_argument("--rotating-load-n", type=float, default=0.0,
                     help="amplitude of a radial force turning with the shaft (unbalance, runout) [N] (default 0)")
    sim.add_argument("--duration-s", type=float, default=0.5, help="window length [s] (default 0.5)")
    sim.add_argument("--fs-hz", type=float, default=48000.0, help="sampling rate [Hz] (default 48000)")
    sim.add_argument("--out", type=Path, required=True, help="output .parquet file")
    sim.add_argument("--plot", type=Path, help="also save a .png of the acceleration with the events marked")
    sim.add_argument("--healthy", action="store_true", help="no defect (omit --length-mm and --depth-mm)")
    gen = sub.add_parser("generate", help="generate a labelled corpus from a spec into Parquet shards")
    gen.add_argument("spec", nargs="?", type=Path, help="corpus spec (.toml); or --preset")
    gen.add_argument("--preset", help="a spec shipped with spallsim: quick, size_regression, detection, "
                                       "size_evaluation, faults, sim2real")
    gen.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY=VALUE",
                     help="override a spec key with a TOML value (repeatable), e.g. --set window.fs_hz=12000 "
                          "--set 'operating.rpm={dist=\"uniform\", low=1700, high=1800}'")
    gen.add_argument("--out", type=Path, required=True, help="output folder (Hugging Face layout)")
    gen.add_argument("--workers", type=int, help="parallel workers (local threads or Dask workers; default: all cores)")
    gen.add_argument("--scheduler", default="local", help="local (threads), dask (a LocalCluster), or an address")
    gen.add_argument("--resume", action="store_true", help="finish an interrupted run of the same spec")
    gen.add_argument("--overwrite", action="store_true", help="replace an existing corpus")
    gen.add_argument("--background", type=Path, help="healthy recording (.mat) for background_gain > 0")
    gen.add_argument("--no-clean", action="store_true", help="do not store the clean engine signal")
    gen.add_argument("--no-progress", action="store_true", help="no progress bar")
    ins = sub.add_parser("inspect", help="summarise a corpus and plot one window per class")
    ins.add_argument("corpus", type=Path, help="corpus folder")
    ins.add_argument("--plots", type=Path, help="folder for <class>.png (default CORPUS/plots)")
    ver = sub.add_parser("verify", help="check a corpus (every shard's checksum, rows and sample ids) or a model "
                                        "folder; exit 2 if anything is wrong")
    ver.add_argument("folder", type=Path, help="corpus or model folder")
    tr = sub.add_parser("train", help="train a baseline model on a corpus and save it")
    tr.add_argument("--data", type=Path, required=True, help="corpus folder (its train and validation splits)")
    tr.add_argument("--model", required=True, help="envelope or cnn")
    tr.add_argument("--task", required=True, help="detect (fault class) or size (defect length [mm])")
    tr.add_argument("--out", type=Path, required=True, help="model folder to write")
    tr.add_argument("--seed", type=int, default=0, help="model seed (default 0)")
    tr.add_argument("--overwrite", action="store_true", help="replace an existing model folder")
    tr.add_argument("--no-progress", action="store_true", help="no progress bars")
    tr.add_argument("--augment", action="store_true",
                    help="--task detect: train on augmented copies of the windows too (random gain, band-limited "
                         "noise, a +-2 %% time stretch, a random band-pass; spallsim.models.augment)")
    ev = sub.add_parser("evaluate", help="score saved models on a corpus split or on real recordings; "
                                         "'evaluate timing' runs the timing-rule study")
    ev.add_argument("study", nargs="?", help="timing: the timing-rule study (sweeps the engine)")
    ev.add_argument("--model", type=Path, action="append", default=[], help="model folder (repeatable)")
    ev.add_argument("--data", type=Path, help="corpus folder to score on")
    ev.add_argument("--split", default="test", help="split of --data (default test)")
    ev.add_argument("--real", nargs="+", metavar="ARG", help="cwru [DIR]: the CWRU recordings (default folder "
                                                              "shared/data/cwru beside the repository)")
    ev.add_argument("--out", type=Path, required=True, help="report folder")
    rea = sub.add_parser("realism", help="set a corpus' windows beside real ones of the same class: features, "
                                         "plots, domain-classifier AUROC")
    rea.add_argument("--data", type=Path, required=True, help="corpus folder")
    rea.add_argument("--real", nargs="+", metavar="ARG", required=True,
                     help="cwru [DIR]: the CWRU recordings (default folder shared/data/cwru beside the repository)")
    rea.add_argument("--out", type=Path, required=True, help="report folder")
    rea.add_argument("--window-s", type=float, help="window length [s] of both sides (default: the corpus' window)")
    rea.add_argument("--classes", nargs="+", metavar="CLASS",
                     help="healthy outer_race inner_race ball (default: every class present on both sides)")
    bench_cli.add_parser(sub)
    rep = sub.add_parser("reproduce", help="reproduce a published result")
    rep.add_argument("target", choices=["paper", "faults"],
                     help="paper: Moazen-Ahmadi & Howard (2013), Figs. 5 and 7; faults: one figure per fault type")
    rep.add_argument("--out", type=Path, required=True, help="output folder")
    return parser


def _check_output_file(name: str, path: Path, suffix: str) -> None:
    """Refuse an output path with the wrong suffix, or without an existing folder that can be written into."""
    if path.suffix.lower() != suffix:
        raise ValueError(f"{name}={str(path)!r} must end in {suffix}")
    if path.is_dir():
        raise ValueError(f"{name}={str(path)!r} is a folder; give a file name")
    if not path.parent.is_dir():
        raise ValueError(f"{name}={str(path)!r}: folder {str(path.parent)!r} does not exist")
    check_output_folder(name, path.parent, shown=path)


def _case_from_args(args) -> Case:
    """The Case described by the ``simulate`` arguments; every value checked by its constructor."""
    given = [flag for flag, v in (("--length-mm", args.length_mm), ("--depth-mm", args.depth_mm)) if v is not None]
    if args.healthy and given:
        raise ValueError(f"--healthy takes no defect, but {' and '.join(given)} given")
    if not args.healthy and len(given) < 2:
        raise ValueError("length_mm and depth_mm are required (--length-mm, --depth-mm) unless --healthy")
    check_choice("fault", args.fault, DEFECT_CLASSES)
    extra = {"ball": args.ball} if args.fault == "ball" else {}
    defect = None if args.healthy else DEFECT_CLASSES[args.fault](args.length_mm, args.depth_mm,
                                                                  angle_deg=args.angle_deg, **extra)
    operating = Operating(args.rpm, args.load_n, rotating_load_n=args.rotating_load_n)
    return Case(Bearing.from_catalog(args.bearing), defect, operating)


def _json_value(v):
    """A JSON-safe scalar: NaN becomes null, numpy scalars Python numbers."""
    if hasattr(v, "item"):
        v = v.item()
    return None if isinstance(v, float) and math.isnan(v) else v


def run_metadata(result, duration_s: float) -> dict:
    """What the ``spallsim`` schema metadata of a run holds: parameters, rates, version, events.

    Parameters
    ----------
    result : spallsim.gen.SimulationResult
    duration_s : float
        Window length [s].

    Returns
    -------
    dict
        ``bearing``, ``defects`` (each with its ``kind``; empty when healthy), ``operating``, ``dynamics``,
        ``ball0_angle_deg`` (dataclass fields, units in their names), ``description``, ``fs_hz``, ``duration_s``,
        ``spallsim_version`` and ``events`` (records, times [s] from the window start, null = did not
        occur).
    """
    case = result.case
    return {
        "bearing": dataclasses.asdict(case.bearing),
        "defects": [{"kind": d.kind, **dataclasses.asdict(d)} for d in case.defects],
        "operating": dataclasses.asdict(case.operating),
        "dynamics": dataclasses.asdict(case.dynamics),
        "ball0_angle_deg": case.ball0_angle_deg,
        "description": case.describe(),
        "fs_hz": result.fs_hz,
        "duration_s": duration_s,
        "spallsim_version": __version__,
        "events": [{k: _json_value(v) for k, v in rec.items()} for rec in result.events.to_dict("records")],
    }


def result_table(result, duration_s: float) -> pa.Table:
    """The signals of a run as a table, with :func:`run_metadata` as JSON under schema key ``spallsim``."""
    table = pa.table({
        "t_s": result.t,
        "acceleration_m_s2": result.acceleration,
        "inner_race_acceleration_x_m_s2": result.inner_race_acceleration_x,
        "inner_race_acceleration_y_m_s2": result.inner_race_acceleration_y,
    })
    meta = json.dumps(run_metadata(result, duration_s), allow_nan=False)
    return table.replace_schema_metadata({"spallsim": meta})


def _simulate(args) -> None:
    _check_output_file("out", args.out, ".parquet")
    if args.plot is not None:
        _check_output_file("plot", args.plot, ".png")
        plotting.check_plotting()
    case = _case_from_args(args)
    (result,) = simulate_batch([case], args.duration_s, args.fs_hz)
    write_table_atomic(result_table(result, args.duration_s), args.out)
    if args.plot is not None:
        reproduce.plot_run(result, args.plot)
    print(f"{args.out}: {result.t.size} samples at {args.fs_hz:g} Hz, {len(result.events)} ball passes")


def _generate(args) -> None:
    from spallsim.gen import corpus, spec

    if (args.spec is None) == (args.preset is None):
        raise ValueError("give a spec file or --preset NAME (one of them)")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"workers={args.workers!r} is out of range; valid range is integers >= 1")
    if args.background is not None and not args.background.is_file():
        raise ValueError(f"background={str(args.background)!r} does not exist")
    sp = (spec.load_preset(args.preset, args.overrides) if args.preset
          else spec.load_spec(_read_spec(args.spec), args.overrides))
    manifest = corpus.generate(sp, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                               overwrite=args.overwrite, progress=not args.no_progress, with_clean=not args.no_clean,
                               background_path=args.background)
    print(f"{args.out}: {manifest['n_samples']} windows in {len(manifest['shards'])} shards "
          f"({manifest['generation_seconds']:.1f} s)")


def _read_spec(path: Path) -> str:
    if not path.is_file():
        raise ValueError(f"spec={str(path)!r} does not exist")
    return path.read_text()


def _inspect(args) -> None:
    from spallsim import inspect

    print(inspect.label_summary(args.corpus).to_string())
    plotting.check_plotting()
    for path in inspect.plot_classes(args.corpus, args.plots or args.corpus / "plots"):
        print(f"wrote {path}")


def _verify(args) -> None:
    problems, summary = _folder_report(args.folder)
    for line in problems:
        print(line)
    if problems:  # main() reports it as the last line, on stderr, with exit status 2
        raise ValueError(f"{args.folder}: {len(problems)} problem{'s' if len(problems) > 1 else ''} found; "
                         "not intact")
    print(summary)


def _folder_report(folder) -> tuple[list[str], str]:
    """The problems of a corpus or model folder (everything checked) and a summary line for an intact one."""
    root = Path(folder)
    if (root / "model.json").is_file():
        from spallsim.models.persist import read_metadata

        try:
            meta = read_metadata(root)
        except ValueError as err:
            return [str(err)], ""
        files = len(meta.get("files", {}))
        return [], f"{root}: intact {meta.get('class')} model ({files} files and model.json as saved)"
    from spallsim.datasets.verify import corpus_report

    return corpus_report(root)


def _train(args) -> None:
    from spallsim.models import training

    meta = training.train(args.data, args.model, args.task, args.out, progress=not args.no_progress,
                          overwrite=args.overwrite, random_state=args.seed, augment=args.augment)
    print(f"{args.out}: {meta['class']} trained on {meta['training']['rows']} windows of {args.data}")
    for key, value in meta["validation"].items():
        if isinstance(value, float):
            print(f"validation {key}={value:.4f}")


def _evaluate(args) -> None:
    from spallsim.models import evaluation

    check_output_folder("out", args.out)
    if args.study is not None:
        check_choice("study", args.study, ["timing"])
        if args.data or args.real:
            raise ValueError("evaluate timing takes no --data or --real (it simulates its own sweep)")
        from spallsim.models import timing_study

        models = [(str(d), evaluation.load_model(d)[0]) for d in args.model]
        lines = timing_study.run_timing_study(args.out, models=models)
    elif (args.data is None) == (args.real is None):
        raise ValueError("give --data DIR or --real cwru [DIR] (one of them)")
    elif not args.model:
        raise ValueError("give --model MODEL_DIR")
    elif args.data is not None:
        if len(args.model) > 1:
            raise ValueError("--data scores one --model at a time")
        lines = evaluation.evaluate_corpus(args.model[0], args.data, args.out, args.split)
    else:
        lines = evaluation.evaluate_real(args.model, _real_dir(args.real), args.out)
    for line in lines:
        print(line)


def _real_dir(real: list[str]) -> Path:
    from spallsim.datasets.cwru import DEFAULT_DIR

    check_choice("real", real[0], ["cwru"])
    if len(real) > 2:
        raise ValueError(f"--real takes cwru [DIR]; got {' '.join(real)!r}")
    folder = Path(real[1]) if len(real) == 2 else DEFAULT_DIR
    if not folder.is_dir():
        raise ValueError(f"real={str(folder)!r} is not a folder")
    return folder


def _realism(args) -> None:
    from spallsim.models import realism

    check_output_folder("out", args.out)
    for line in realism.realism_report(args.data, _real_dir(args.real), args.out, args.window_s, args.classes):
        print(line)


def _bench(args) -> None:
    for line in bench_cli.run(args):
        print(line)


def _reproduce(args) -> None:
    if args.target == "faults":
        out = reproduce.reproduce_faults(args.out)
        for fault, lines in out["lines"].items():
            print(f"{fault}: " + ", ".join(f"{k} {v:.1f} dB" for k, v in lines.items()))
        print("wrote " + ", ".join(out["files"]))
        return
    for line in reproduce.summary(reproduce.reproduce_paper(args.out)):
        print(line)


def main(argv=None) -> int:
    """Run the ``spallsim`` command.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        0 on success; 2 on bad input, a failed simulation or an error the operating system reports (permission
        denied, a full disk, a read-only file system), each one line on stderr.
    """
    try:
        args = _build_parser().parse_args(argv)
        {"simulate": _simulate, "generate": _generate, "inspect": _inspect, "train": _train, "evaluate": _evaluate,
         "bench": _bench, "reproduce": _reproduce, "verify": _verify, "realism": _realism}[args.command](args)
    except (ValueError, FloatingPointError, plotting.PlotExtraMissing) as exc:
        for line in str(exc).splitlines() or [""]:  # a spec reports each bad field on its own line
            print(f"spallsim: error: {line}", file=sys.stderr)
        return 2
    except OSError as exc:  # the system refused (permission, a full disk, a read-only mount): the user's to fix
        print(f"spallsim: error: {' '.join(str(exc).split()) or type(exc).__name__}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
