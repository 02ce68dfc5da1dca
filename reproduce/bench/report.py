"""The bench's report: bench.md (steps/s per env, preset and engine; the graph engine's
update breakdown; the thread comparison; the search mix; the machine) and bench.json."""

from __future__ import annotations

from pathlib import Path

from reproduce.bench.paths import ENGINE_LABELS
from reproduce.bench.threads import THREAD_SETTINGS


def _fmt(x, digits=0) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def format_table(result: dict) -> str:
    """The result as markdown: steps/s per env, preset and engine; the graph engine's
    update breakdown; the thread comparison; the machine."""
    m = result["machine"]
    lines = []
    if result.get("quick"):
        lines += ["**Quick run (`--quick`): short rounds, rough numbers.**", ""]
    lines += [f"Env steps/s, median (min-max) of {result['repeats']} interleaved rounds of about "
              f"{result['seconds']:g} s each, warm-up excluded; ratio = median / the keras.io-style loop's "
              "median (min-max of the per-round ratios).", "",
              "| env | preset | engine | steps/s | min-max | x keras.io-style | compile s | warm-up s (steps) |",
              "|---|---|---|---|---|---|---|---|"]
    for run in result["runs"]:
        for name, e in run["engines"].items():
            ratio = ("1 (baseline)" if name == "kerasio" else
                     f"{e['ratio_to_kerasio']:.2f} ({e['ratio_min']:.2f}-{e['ratio_max']:.2f})"
                     if "ratio_to_kerasio" in e else "-")
            lines.append(f"| {run['env_id']} | {run['preset']} | {ENGINE_LABELS[name]} | {e['median']:.0f} | "
                         f"{e['min']:.0f}-{e['max']:.0f} | {ratio} | {e['compile_s']:.1f} | "
                         f"{e['warmup_s']:.1f} ({e['warmup_steps']}) |")
    breakdowns = [r for r in result["runs"] if "graph_breakdown" in r]
    if breakdowns:
        ref = result["numpy_matmul_gflop_s"]
        one = result.get("numpy_one_thread", {}).get("numpy_matmul_gflop_s")
        one_layer = result.get("numpy_one_thread", {}).get("numpy_layer_gflop_s")
        lines += ["", "Graph engine's gradient step alone (XLA, in a compiled loop, on TF's threads as above), "
                  "against NumPy float32 matmuls of the same run, all BLAS threads / one thread: "
                  f"{ref} / {_fmt(one, 1)} GFLOP/s at 1024^3, {result['numpy_layer_gflop_s']} / "
                  f"{_fmt(one_layer, 1)} GFLOP/s at [160, 64] @ [64, 128].", "",
                  "| env | preset | networks (actor / critic), batch | MFLOP per step | steps/s | GFLOP/s | "
                  "% of NumPy 1024^3 (all threads / one) | loop steps/s without updates |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in breakdowns:
            b = r["graph_breakdown"]
            pct_one = f"{100 * b['update_gflop_s'] / one:.0f}%" if one else "-"
            lines.append(f"| {r['env_id']} | {r['preset']} | {r['actor_layers']} / {r['critic_layers']}, "
                         f"{r['batch_size']} | {b['update_mflop']} | {b['updates_per_s']:.0f} | "
                         f"{b['update_gflop_s']} | {100 * b['update_gflop_s'] / ref:.0f}% / {pct_one} | "
                         f"{_fmt(b.get('no_update_steps_per_s'))} |")
    if result.get("threads"):
        lines += ["", "TF thread pools (one subprocess per setting; `tf-default`: TF_NUM_INTRAOP_THREADS = "
                  "TF_NUM_INTEROP_THREADS = 0, TF's own choice; `1x1`: one intra- and one inter-op thread, "
                  "the project's default). Steps/s median (min-max); OS threads of the process at the end.", "",
                  "| env | preset | engine | TF default pools | 1 intra / 1 inter | 1x1 / default |",
                  "|---|---|---|---|---|---|"]
        for row in result["threads"]:
            cells = []
            for name, _, _ in THREAD_SETTINGS:
                s = row["settings"][name]
                cells.append(f"failed: {s['error']}" if "error" in s else
                             f"{s['median']:.0f} ({s['min']:.0f}-{s['max']:.0f}), {s['os_threads']} threads")
            lines.append(f"| {row['env_id']} | {row['preset']} | {ENGINE_LABELS[row['engine']]} | "
                         f"{cells[0]} | {cells[1]} | {_fmt(row.get('ratio_1x1_to_default'), 2)} |")
    v = m["versions"]
    git = m["git"]
    env = m["thread_env"]
    if result.get("search_mix"):
        from reproduce.bench.searchmix import SEARCH_MIX_WOLVES, format_rows

        lines += ["", f"Search mix: {SEARCH_MIX_WOLVES} uncapped sample wolves per env (the `search "
                  "--estimate` sample) trained by 2 local workers, handed out in sample order as "
                  "before and costliest first as `reproduce search` does now; the ETA is the cost "
                  "model's, fitted to each run.", "", format_rows(result["search_mix"])]
    lines += ["", f"Machine: {m['cpu_model']}, {m['cpu_count']} CPUs ({m.get('cpus_usable')} usable), "
              f"{m['platform']}; load average {m['loadavg_start']} at start, {m.get('loadavg_end')} at end. "
              f"Python {v.get('python')}, TensorFlow {v.get('tensorflow-cpu') or v.get('tensorflow')}, "
              f"Keras {v.get('keras')}, NumPy {v.get('numpy')}, gymnasium {v.get('gymnasium')}. "
              f"Main process: TF_NUM_INTRAOP_THREADS={env['TF_NUM_INTRAOP_THREADS']}, "
              f"TF_NUM_INTEROP_THREADS={env['TF_NUM_INTEROP_THREADS']}, "
              f"TF_ENABLE_ONEDNN_OPTS={env['TF_ENABLE_ONEDNN_OPTS']}. "
              f"Commit {(git.get('commit') or 'unknown')[:12]}{' (uncommitted changes)' if git.get('dirty') else ''}, "
              f"{result['date']}; the bench took {result.get('bench_wall_s', 0):.0f} s."]
    return "\n".join(lines)


def write_outputs(result: dict, out) -> tuple[Path, Path]:
    """Write bench.json and bench.md into `out` (replacing earlier ones); return their paths."""
    from reproduce.run.manifest import write_json_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out / "bench.json", out / "bench.md"
    write_json_atomic(json_path, result)
    md_path.write_text("# Training speed (`python -m reproduce bench`)\n\n" + format_table(result) + "\n")
    return json_path, md_path
