"""``jarvis-mj``: run an episode, evaluate a batch, run the handover benchmark, list
scenarios and variants, run a speed benchmark."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any, NoReturn

from jarvis_mj.errors import JarvisError

__all__ = ["main"]


def _positive_int(name: str):  # type: ignore[no-untyped-def]
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer; got {text!r}") from None
        if value < 0 or (value == 0 and name != "--seed"):
            raise argparse.ArgumentTypeError(f"{name} must be positive; got {value}")
        return value

    return parse


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--min-success must be a number; got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"--min-success must be in [0, 1]; got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad flag is one line naming it (and ``--help`` for the rest)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _sensing_flag(parser: argparse.ArgumentParser) -> None:
    from jarvis_mj.sim.sensors import DEFAULT_SENSING, SENSING_MODES

    parser.add_argument(
        "--sensing",
        choices=list(SENSING_MODES),
        default=DEFAULT_SENSING,
        help="how the depth camera measures: 'window' ray-casts only the pixels perception "
        "reads (fast), 'full' renders the whole image (pictures, comparison); "
        f"default {DEFAULT_SENSING}",
    )


def _variant_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--variant",
        default="ours",
        metavar="NAME|FILE.toml",
        help="the robot's configuration: a built-in variant (jarvis-mj variants lists them) "
        "or a variant file; default ours",
    )


def _executor_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=_positive_int("--workers"), default=os.cpu_count() or 1)
    parser.add_argument(
        "--executor",
        choices=["process", "ray"],
        default="process",
        help="where episodes run: a local process pool, or Ray (pip install 'jarvis-mj[ray]')",
    )
    parser.add_argument(
        "--address",
        help="with --executor ray: an existing cluster (e.g. 10.0.0.5:6379 or auto); "
        "default: start a local Ray instance on loopback",
    )


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jarvis-mj", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    ep = sub.add_parser("episode", help="run one seeded episode")
    ep.add_argument("--scenario", default="nominal", help="built-in name or a .toml file")
    ep.add_argument("--seed", type=_positive_int("--seed"), default=0)
    ep.add_argument("--rrd", type=Path, help="save a Rerun recording here")
    ep.add_argument("--spawn", action="store_true", help="open the Rerun viewer live")
    ep.add_argument("--json", type=Path, help="write the episode record here")
    ep.add_argument(
        "--mcap",
        type=Path,
        metavar="PATH",
        help="write the episode as a ROS 2 bag: PATH.mcap a file, otherwise a rosbag2 folder",
    )
    ep.add_argument(
        "--depth-encoding",
        choices=["32FC1", "16UC1"],
        default="32FC1",
        help="the bag's depth images: 32FC1 metres (exact, default) or 16UC1 millimetres",
    )
    _sensing_flag(ep)
    _variant_flag(ep)

    ev = sub.add_parser("eval", help="run a seeded batch and summarise success rates")
    ev.add_argument("--scenario", action="append", required=True, help="repeatable")
    ev.add_argument("--episodes", type=_positive_int("--episodes"), default=20)
    ev.add_argument("--seed", type=_positive_int("--seed"), default=0, help="first seed")
    ev.add_argument("--json", type=Path, required=True, help="JSON lines, one per episode")
    ev.add_argument("--resume", action="store_true", help="skip episodes already in --json")
    ev.add_argument("--min-success", type=_fraction, help="exit 1 if a scenario falls below")
    ev.add_argument("--record-failures", type=Path, help="save an .rrd of each failed episode")
    ev.add_argument(
        "--mcap-failures",
        type=Path,
        metavar="DIR",
        help="save a ROS 2 .mcap of each failed episode",
    )
    ev.add_argument("--no-progress", action="store_true")
    ev.add_argument(
        "--by",
        choices=["camera_model", "handedness", "variant", "sensing"],
        help="split each scenario's row by this record field",
    )
    _executor_flags(ev)
    _sensing_flag(ev)
    _variant_flag(ev)
    ev.add_argument("--report", type=Path, metavar="DIR", help="write DIR/report.md and plots")
    ev.add_argument(
        "--compare", type=Path, metavar="OLD.jsonl", help="compare with an earlier --json file"
    )

    bm = sub.add_parser(
        "benchmark", help="run variants on a fixed split; tables, plots and records in --out"
    )
    bm.add_argument("--split", default="standard", help="a built-in split (default standard)")
    bm.add_argument(
        "--variant",
        action="append",
        metavar="NAME|FILE.toml",
        help="repeatable; default: every built-in variant (ours always runs)",
    )
    bm.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    bm.add_argument("--resume", action="store_true", help="keep episodes already in --out")
    bm.add_argument("--no-progress", action="store_true")
    bm.add_argument("--no-plots", action="store_true", help="tables and records only")
    _executor_flags(bm)

    sub.add_parser("scenarios", help="list the built-in scenarios")
    sub.add_parser("variants", help="list the built-in variants")
    sub.add_parser("splits", help="list the built-in benchmark splits")

    pc = sub.add_parser(
        "perceive",
        help="run perception on a recorded ROS 2 bag (MCAP or SQLite)",
        description="Perception on every depth frame of a ROS 2 bag: a rosbag2 folder, a .mcap "
        "or a .db3 file (read with rosbags; no ROS installation). See docs/ros.md.",
    )
    pc.add_argument("bag", type=Path, help="the bag: a rosbag2 folder, a .mcap or a .db3 file")
    pc.add_argument("--depth-topic", help="sensor_msgs/Image depth topic (16UC1 or 32FC1)")
    pc.add_argument("--camera-info-topic", help="default: camera_info beside the depth topic")
    pc.add_argument("--skeleton", choices=["tf", "markers"], default="tf")
    pc.add_argument("--hand", choices=["left", "right", "auto"], default="auto")
    pc.add_argument("--elbow-frame", help="TF frame of the elbow (default <side>_elbow_1)")
    pc.add_argument("--hand-frame", help="TF frame of the hand (default <side>_hand_1)")
    pc.add_argument("--markers-topic", help="visualization_msgs/MarkerArray skeleton topic")
    pc.add_argument("--elbow-marker", type=int, help="elbow marker id %% 100 (Azure Kinect: 6/13)")
    pc.add_argument("--hand-marker", type=int, help="hand marker id %% 100 (Azure Kinect: 8/15)")
    pc.add_argument("--world-frame", default="world", help="the fixed frame, z up")
    pc.add_argument("--base-frame", default="base_link", help="the robot base's frame")
    pc.add_argument("--max-gap", type=float, default=0.1, help="widest skeleton gap bridged [s]")
    pc.add_argument("--self-filter", choices=["auto", "on", "off"], default="auto")
    pc.add_argument("--config", type=Path, help="TOML with a [perception] table (sections nested)")
    pc.add_argument("--json", type=Path, help="write one JSON line per frame here")
    pc.add_argument("--rrd", type=Path, help="save a Rerun recording here")

    bp = sub.add_parser("bench", help="run a benchmark from bench/")
    bp.add_argument("name", choices=["perception", "planner", "loop", "ros", "cameras"])
    return p


def _episode(args: argparse.Namespace) -> int:
    from jarvis_mj.episode.loop import build_episode

    episode = build_episode(args.scenario, args.seed, sensing=args.sensing, variant=args.variant)
    observers: list[Any] = []
    if args.rrd is not None or args.spawn:
        from jarvis_mj.viz import Recorder

        observers.append(Recorder(rrd_path=args.rrd, spawn=args.spawn))
    if args.mcap is not None:
        from jarvis_mj.ros.export import McapRecorder

        observers.append(McapRecorder(args.mcap, depth_encoding=args.depth_encoding))
    observer = None
    if observers:
        from jarvis_mj.ros.export import Observers

        observer = observers[0] if len(observers) == 1 else Observers(*observers)
    try:
        result = episode.run(observer)
    except BaseException:
        for o in observers:  # a crashed or interrupted episode's bag is finished up to there
            if hasattr(o, "close"):
                o.close()
        raise
    record = result.to_dict()
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    handover = "-" if result.time_to_handover_s is None else f"{result.time_to_handover_s:.2f}"
    print(
        f"{result.scenario} seed {result.seed} ({result.sensing} sensing, variant "
        f"{result.variant}): {result.outcome} "
        f"({result.reason}); "
        f"handover {handover} s, "
        f"min clearance {1000 * result.min_clearance_m:.0f} mm, sim {result.sim_s:.1f} s in "
        f"{result.wall_s:.1f} s wall"
    )
    if args.json is not None:
        print(f"record: {args.json}")
    if args.rrd is not None:
        print(f"Rerun recording: {args.rrd}  (view with: rerun {args.rrd})")
    if args.mcap is not None:
        print(f"ROS 2 bag: {args.mcap}  (perceive it with: jarvis-mj perceive {args.mcap})")
    return 0


def _perceive(args: argparse.Namespace) -> int:
    from jarvis_mj.ros.bag import BagOptions
    from jarvis_mj.ros.messages import BagError
    from jarvis_mj.ros.perceive import perceive_bag

    options = BagOptions(
        depth_topic=args.depth_topic,
        camera_info_topic=args.camera_info_topic,
        skeleton=args.skeleton,
        hand=args.hand,
        elbow_frame=args.elbow_frame,
        hand_frame=args.hand_frame,
        markers_topic=args.markers_topic,
        elbow_marker=args.elbow_marker,
        hand_marker=args.hand_marker,
        world_frame=args.world_frame,
        base_frame=args.base_frame,
        max_gap_s=args.max_gap,
    )
    out = None
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        out = args.json.open("w")
    failed: BagError | None = None
    try:
        summary = perceive_bag(
            args.bag,
            options,
            config_path=args.config,
            self_filter=args.self_filter,
            json_out=out,
            rrd=args.rrd,
            on_warning=lambda text: print(f"jarvis-mj: warning: {text}", file=sys.stderr),
        )
    except BagError as exc:
        failed = exc
    finally:
        if out is not None:
            out.close()
    if failed is not None:
        if args.json is not None:
            print(f"results so far: {args.json}", file=sys.stderr)
        raise failed
    print(f"{args.bag}: {summary.line()}")
    if args.json is not None:
        print(f"results: {args.json}")
    if args.rrd is not None:
        print(f"Rerun recording: {args.rrd}  (view with: rerun {args.rrd})")
    return 0


def _stopped(args: argparse.Namespace, argv: list[str], exc: BaseException) -> int:
    """After SIGINT/SIGTERM stopped the batch (workers already stopped): what the file keeps,
    and the command that finishes the batch."""
    from jarvis_mj.batch.evaluate import Terminated, batch_records

    if isinstance(exc, Terminated):
        what, code = "terminated (SIGTERM)", 128 + exc.signum
    else:
        what, code = "interrupted (SIGINT)", 130
    total = len({(s, i) for s in args.scenario for i in range(args.episodes)})
    done = len(
        batch_records(
            args.json, args.scenario, args.episodes, args.seed, args.sensing, args.variant
        )
    )
    again = shlex.join(["jarvis-mj", *argv, *([] if args.resume else ["--resume"])])
    print(
        f"jarvis-mj: {what}: cancelled the pending episodes and stopped the workers; "
        f"{args.json} keeps {done} of this batch's {total} episodes (complete lines only)",
        file=sys.stderr,
    )
    if done < total:
        print(f"jarvis-mj: to run the other {total - done}: {again}", file=sys.stderr)
    return code


def _eval(args: argparse.Namespace, argv: list[str]) -> int:
    from jarvis_mj.batch.evaluate import Terminated, stop_on_signals

    # SIGTERM (timeout, CI, SLURM, Kubernetes) stops the batch as Ctrl-C does: no worker
    # outlives the command, the file keeps complete lines only.
    with stop_on_signals():
        try:
            return _eval_batch(args, argv)
        except Terminated as exc:  # after the batch (summary, report): nothing to stop
            print("jarvis-mj: terminated; finished episodes are in the JSON file", file=sys.stderr)
            return 128 + exc.signum


def _eval_batch(args: argparse.Namespace, argv: list[str]) -> int:
    from jarvis_mj.batch.evaluate import (
        Terminated,
        format_table,
        read_records,
        run_batch,
        summarize,
    )

    baseline = None
    if args.compare is not None:  # fail before the batch, not after it
        baseline = read_records(args.compare)
        if not baseline:
            raise JarvisError(f"--compare: no episode records in {args.compare}")
    if args.report is not None:
        from jarvis_mj.batch.plots import require_matplotlib

        require_matplotlib()
    try:
        records = run_batch(
            args.scenario,
            args.episodes,
            args.json,
            workers=args.workers,
            seed=args.seed,
            resume=args.resume,
            progress=not args.no_progress,
            record_failures=args.record_failures,
            mcap_failures=args.mcap_failures,
            executor=args.executor,
            address=args.address,
            sensing=args.sensing,
            variant=args.variant,
        )
    except (KeyboardInterrupt, Terminated) as exc:
        return _stopped(args, argv, exc)
    summaries = summarize(records)
    print(format_table(summarize(records, args.by) if args.by else summaries))
    print(f"records: {args.json}")
    if baseline is not None or args.report is not None:
        from jarvis_mj.batch import report

        if baseline is not None:
            print(f"compared with {args.compare}:")
            print(report.format_comparison(report.compare(baseline, records)))
        if args.report is not None:
            print(f"report: {report.write_report(records, args.report, baseline=baseline)}")
    if args.min_success is not None:
        low = [s for s in summaries if s.rate < args.min_success]
        for s in low:
            print(
                f"FAIL: {s.scenario} success {100 * s.rate:.0f}% < {100 * args.min_success:.0f}%",
                file=sys.stderr,
            )
        if low:
            return 1
    return 0


def _scenarios() -> int:
    from jarvis_mj.config.scenario import builtin_names, load_scenario

    return _list(builtin_names(), lambda n: load_scenario(n).description)


def _benchmark(args: argparse.Namespace, argv: list[str]) -> int:
    from jarvis_mj.batch.benchmark import format_benchmark, run_benchmark
    from jarvis_mj.batch.evaluate import Terminated, stop_on_signals
    from jarvis_mj.config.splits import load_split
    from jarvis_mj.config.variants import load_variant

    split = load_split(args.split)  # bad names fail before anything runs
    for v in args.variant or []:
        load_variant(v)
    with stop_on_signals():
        try:
            summaries = run_benchmark(
                split,
                args.variant,
                args.out,
                workers=args.workers,
                executor=args.executor,
                address=args.address,
                resume=args.resume,
                progress=not args.no_progress,
                plots=not args.no_plots,
            )
        except (KeyboardInterrupt, Terminated) as exc:
            code = 128 + exc.signum if isinstance(exc, Terminated) else 130
            again = shlex.join(["jarvis-mj", *argv, *([] if args.resume else ["--resume"])])
            print(
                f"jarvis-mj: stopped; finished episodes are in {args.out}/*.jsonl; "
                f"to finish the benchmark: {again}",
                file=sys.stderr,
            )
            return code
    print(format_benchmark(split, summaries))
    print(f"tables, plots and records: {args.out}")
    return 0


def _list(names: list[str], describe: Any) -> int:
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:{width}s}  {describe(name)}")
    return 0


def _bench(name: str) -> int:
    import runpy

    path = Path(__file__).resolve().parent.parent / "bench" / f"{name}.py"
    if not path.is_file():
        raise JarvisError(f"benchmark {path} not found (benchmarks run from a source checkout)")
    runpy.run_path(str(path), run_name="__main__")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    try:
        if args.command == "episode":
            return _episode(args)
        if args.command == "eval":
            return _eval(args, argv)
        if args.command == "perceive":
            return _perceive(args)
        if args.command == "benchmark":
            return _benchmark(args, argv)
        if args.command == "scenarios":
            return _scenarios()
        if args.command == "variants":
            from jarvis_mj.config.variants import builtin_variants, load_variant

            return _list(builtin_variants(), lambda n: load_variant(n).description)
        if args.command == "splits":
            from jarvis_mj.config.splits import builtin_splits, load_split

            return _list(builtin_splits(), lambda n: load_split(n).description)
        return _bench(args.name)
    except JarvisError as exc:
        print(f"jarvis-mj: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("jarvis-mj: interrupted; finished episodes are in the JSON file", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
