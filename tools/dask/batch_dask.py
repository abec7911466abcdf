#!/usr/bin/env python3
"""`proxybuild batch` over a CityJSONSeq stream on a Dask distributed cluster.

The stream is split into partitions of whole features (the header line repeated at the top of
each), read lazily and submitted as it is read; each partition is piped through
`proxybuild batch - --out OUT/parts/NNNNNN ...` on a worker; when all are done their outputs
are gathered into OUT as one single-process run `proxybuild batch - --out OUT ...` would leave
them: the GLBs, `report.jsonl` in input order (paths pointing into OUT), and with
`--format cityjson` one `stdin.city.jsonl` (the header once, the features in order).

Each partition's own outputs stay in OUT/parts/NNNNNN (the GLBs in OUT are hard links to them
where the file system allows), so a rerun with the same `--partition-size` and `-- --resume`
skips what was built.

The workers must see OUT (a shared file system on a real cluster) and have the `proxybuild`
binary (`--proxybuild`, default `proxybuild` on their PATH). Arguments after `--` go to every
`proxybuild batch` (`--style`, `--recipe`, `--style-by`, `--format`, `--jobs`, `--resume`, ...);
files they name must be readable on the workers too.

    python3 tools/dask/batch_dask.py city.jsonl --out OUT --scheduler tcp://HOST:8786 \
        --partition-size 200 -- --style "a brick house" --format glb,cityjson --jobs 1

Exit status: 0 when every building was built, 1 when some failed (see OUT/report.jsonl), 2 for
bad usage or a partition whose `proxybuild batch` could not run at all.
"""

import argparse
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time


def partitions(path, size):
    """Yields (index, bytes, lines) of partitions of `size` features, each starting with the
    header; `lines` are the features' line numbers in the whole stream (1-based)."""
    stream = sys.stdin.buffer if path == "-" else open(path, "rb")
    with stream:
        header = None
        chunk, lines = [], []
        k = 0
        for n, line in enumerate(stream, start=1):
            if not line.strip():
                continue
            if header is None:
                header = line if line.endswith(b"\n") else line + b"\n"
                continue
            chunk.append(line if line.endswith(b"\n") else line + b"\n")
            lines.append(n)
            if len(chunk) == size:
                yield k, header + b"".join(chunk), lines
                k += 1
                chunk, lines = [], []
        if header is None:
            raise SystemExit(f"{path}: empty stream (no CityJSON header line)")
        if chunk or k == 0:
            yield k, header + b"".join(chunk), lines


def stream_lines(text, lines):
    """A partition's `-:N` (its line N: the header is 1, its features 2, 3, ...) as the whole
    stream's line."""
    def to_global(m):
        n = int(m.group(1))
        return f"-:{lines[n - 2]}" if 2 <= n < len(lines) + 2 else m.group(0)
    return re.sub(r"(?<![\w.])-:(\d+)", to_global, text)


def run_partition(index, data, out, proxybuild, args):
    """On a worker: one partition through `proxybuild batch -`. Returns what the gatherer needs."""
    part = os.path.join(out, "parts", f"{index:06d}")
    os.makedirs(part, exist_ok=True)
    t = time.monotonic()
    p = subprocess.run(
        [proxybuild, "batch", "-", "--out", part, *args],
        input=data,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    return {
        "index": index,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "dir": os.path.realpath(part),
        "code": p.returncode,
        "stderr": p.stderr.decode("utf-8", "replace")[-4000:],
        "seconds": time.monotonic() - t,
    }


def place(src, dst):
    """`dst` becomes `src`'s bytes: a hard link where the file system allows, else a copy (each
    renamed into place). The partition keeps its file, so `--resume` finds it next time."""
    tmp = dst + ".tmp"
    if os.path.lexists(tmp):
        os.remove(tmp)
    try:
        os.link(src, tmp)
    except OSError:
        shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def gather(out, results, lines):
    """Moves the partitions' outputs into `out`, in partition order, as one run would write them."""
    out = os.path.realpath(out)
    report_tmp = os.path.join(out, "report.jsonl.tmp")
    seq_tmp = os.path.join(out, "stdin.city.jsonl.tmp")
    seq = None
    totals = {"ok": 0, "failed": 0, "skipped": 0}
    with open(report_tmp, "w", encoding="utf-8") as report:
        for r in results:
            part = r["dir"]
            rename = {}
            for name in sorted(os.listdir(part)):
                if name.endswith(".glb"):
                    place(os.path.join(part, name), os.path.join(out, name))
                    rename[os.path.join(part, name)] = os.path.join(out, name)
            stream = os.path.join(part, "stdin.city.jsonl")
            if os.path.exists(stream):
                with open(stream, "rb") as f:
                    header = f.readline()
                    if seq is None:
                        seq = open(seq_tmp, "wb")
                        seq.write(header)
                    shutil.copyfileobj(f, seq)
                rename[stream] = os.path.join(out, "stdin.city.jsonl")
            with open(os.path.join(part, "report.jsonl"), encoding="utf-8") as f:
                for line in f:
                    rec = json.loads(line)
                    for key in ("output", "cityjson"):
                        if key in rec:
                            rec[key] = rename.get(rec[key], rec[key])
                    for key in ("id", "error"):
                        if key in rec:
                            rec[key] = stream_lines(rec[key], lines[r["index"]])
                    totals[rec["state"]] = totals.get(rec["state"], 0) + 1
                    report.write(json.dumps(rec, ensure_ascii=False, separators=(",", ":")) + "\n")
    if seq is not None:
        seq.close()
        os.replace(seq_tmp, os.path.join(out, "stdin.city.jsonl"))
    os.replace(report_tmp, os.path.join(out, "report.jsonl"))
    return totals


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input", help="a CityJSONSeq stream (.city.jsonl), or - for stdin")
    ap.add_argument("--out", required=True, help="the output folder (shared with the workers)")
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--scheduler", help="the scheduler's address, tcp://HOST:PORT")
    where.add_argument("--scheduler-file", help="the file `dask scheduler --scheduler-file` wrote")
    ap.add_argument("--partition-size", type=int, default=200, help="features per partition (default 200)")
    ap.add_argument("--proxybuild", default="proxybuild", help="the proxybuild binary on the workers")
    ap.add_argument("--workers", type=int, default=0, help="wait for this many workers before starting")
    ap.add_argument("--in-flight", type=int, default=0, help="partitions submitted ahead (default 2 per worker thread)")
    ap.epilog = "after --: the arguments of proxybuild batch (--style, --format, --jobs, ...)"
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:cut])
    args = argv[cut + 1 :]
    if a.partition_size < 1:
        ap.error("--partition-size must be at least 1")
    if any(x in ("--out", "-o") for x in args):
        ap.error("--out goes before --, not to proxybuild batch")

    from distributed import Client, wait

    client = Client(a.scheduler) if a.scheduler else Client(scheduler_file=a.scheduler_file)
    if a.workers:
        client.wait_for_workers(a.workers, timeout=120)
    threads = max(1, sum(client.nthreads().values()))
    ahead = a.in_flight or 2 * threads
    os.makedirs(a.out, exist_ok=True)
    out = os.path.realpath(a.out)
    start = time.monotonic()
    done = {}
    lines = {}
    running = []
    buildings = 0
    for k, data, where in partitions(a.input, a.partition_size):
        lines[k] = where
        # Bounded: the stream is read as fast as the cluster builds it, never whole.
        while len(running) >= ahead:
            finished, pending = wait(running, return_when="FIRST_COMPLETED")
            for f in finished:
                r = f.result()
                done[r["index"]] = r
            running = list(pending)
        buildings += data.count(b"\n") - 1
        running.append(client.submit(run_partition, k, data, out, a.proxybuild, args, key=f"proxybuild-part-{k:06d}", pure=False))
    for f in running:
        r = f.result()
        done[r["index"]] = r
    results = [done[k] for k in sorted(done)]
    bad = [r for r in results if r["code"] not in (0, 1)]
    for r in bad:
        print(f"partition {r['index']}: proxybuild batch exited {r['code']}:\n{r['stderr']}", file=sys.stderr)
    if bad:
        client.close()
        return 2
    totals = gather(out, results, lines)
    secs = time.monotonic() - start
    busy = sum(r["seconds"] for r in results)
    summary = {
        "out": out,
        "partitions": len(results),
        "features": buildings,
        "ok": totals.get("ok", 0),
        "failed": totals.get("failed", 0),
        "skipped": totals.get("skipped", 0),
        "seconds": round(secs, 3),
        "worker_threads": threads,
        "buildings_per_s": round(sum(totals.values()) / max(secs, 1e-9), 1),
        "partition_seconds": round(busy, 3),
        "workers_used": len({r["worker"] for r in results}),
    }
    print(json.dumps(summary))
    client.close()
    return 1 if totals.get("failed", 0) else 0


if __name__ == "__main__":
    sys.exit(main())
