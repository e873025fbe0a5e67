#!/usr/bin/python3
"""The peer table over repeated runs of bench/run_peers.sh: for every model size and thread count,
the median and the range over the runs of Kestrel int8's median frame time, its share of the int8
peak measured in the same run, its ratio to ONNX Runtime int8 in the same run, and its speed-up
over one thread in the same run.

  bench/peers_summary.py OUT [--json]

OUT is what `bench/run_peers.sh --repeat N --out OUT` wrote: OUT/run<i>/<size>/peers.json. Each
figure is a ratio or a time taken inside one run; only the ratios carry over between machines.
"""
import argparse
import json
import pathlib
import statistics


def kestrel_rows(report):
    """Kestrel int8's row and ONNX Runtime int8's median per thread count of one peers.json."""
    rows, ort = {}, {}
    for r in report["results"]:
        if "median_ms" not in r:
            continue
        if r["peer"] == "Kestrel int8":
            rows[r["threads"]] = r
        elif r["peer"] == "ONNX Runtime int8 (QDQ)":
            ort[r["threads"]] = r["median_ms"]
    return rows, ort


def collect(out):
    """{(size, threads): {figure: [one value per run]}} and the runs' load averages."""
    figures, loads = {}, []
    files = sorted(pathlib.Path(out).glob("run*/*/peers.json"))
    if not files:
        raise SystemExit("%s: no run*/<size>/peers.json (run bench/run_peers.sh --repeat N --out %s)" % (out, out))
    for path in files:
        report = json.loads(path.read_text())
        loads.append(report["load_average_before"].split()[0])
        rows, ort = kestrel_rows(report)
        if not rows:
            raise SystemExit("%s: no Kestrel int8 timing" % path)
        first = rows[min(rows)]["median_ms"]
        for threads, r in rows.items():
            f = figures.setdefault((path.parent.name, threads), {})
            f.setdefault("median_ms", []).append(r["median_ms"])
            if "share_of_peak" in r:
                f.setdefault("share_of_peak", []).append(r["share_of_peak"])
            if threads in ort:
                f.setdefault("x_ort_int8", []).append(r["median_ms"] / ort[threads])
            f.setdefault("speedup_over_first", []).append(first / r["median_ms"])
    return figures, loads


def spread(values, scale=1.0, digits=2):
    s = sorted(v * scale for v in values)
    return "%.*f (%.*f-%.*f)" % (digits, statistics.median(s), digits, s[0], digits, s[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", help="the --out folder of bench/run_peers.sh --repeat N")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    figures, loads = collect(args.out)
    order = {"full": 0, "w050_128": 1, "w025_96": 2}
    keys = sorted(figures, key=lambda k: (order.get(k[0], 9), k[0], k[1]))
    if args.json:
        print(json.dumps([{"size": k[0], "threads": k[1], "runs": len(figures[k]["median_ms"]),
                           **{name: {"median": statistics.median(v), "min": min(v), "max": max(v), "values": v}
                              for name, v in figures[k].items()}} for k in keys], indent=1))
        return
    print("Kestrel int8 over %d runs (load average before each: %s); median (min-max)\n" % (
        len(figures[keys[0]]["median_ms"]), ", ".join(loads)))
    print("| model | threads | median ms | % of int8 peak | x ORT int8 | speed-up over 1 thread |")
    print("|---|---|---|---|---|---|")
    for k in keys:
        f = figures[k]
        print("| %s | %d | %s | %s | %s | %s |" % (
            k[0], k[1], spread(f["median_ms"], digits=3),
            spread(f["share_of_peak"], 100, 1) if "share_of_peak" in f else "-",
            spread(f["x_ort_int8"]) if "x_ort_int8" in f else "-", spread(f["speedup_over_first"])))


if __name__ == "__main__":
    main()
