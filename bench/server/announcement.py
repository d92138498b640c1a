#!/usr/bin/python3
"""The announcement peak (paper §7): --clients people open the same first view
within --spread seconds, each connecting, asking for one frame of the
framing camera at --size and closing once it arrives. Frames served per
second, end-to-end latency percentiles and the renders the server actually
made, with the frame cache on and off, side by side in one run on one
machine (the two servers run one after the other, never together).

With the cache on, the first request renders and the rest wait for it
("shared") or, once it is done, get it from the cache ("hit"); off, every
request is a render of its own, queued behind the others.

With --replicas N the comparison is another: the same crowd, the cache on,
against one server and against N servers running together (one worker each,
each with a cache of its own, as behind a proxy), the clients spread over
them in turn (a proxy's least_conn does the same with one-request clients):
what per-replica caches cost at the peak.

    /usr/bin/python3 bench/server/announcement.py --server build/release/server/marion-server \\
        --clients 500 --spread 3 --size 800x450 --out bench/server/announcement-llvmpipe.csv
    /usr/bin/python3 bench/server/announcement.py --server build/release/server/marion-server \\
        --clients 300 --spread 3 --size 800x450 --replicas 3 \\
        --out bench/server/announcement-replicas-llvmpipe.csv

See bench/server/README.md ("Announcement peak").
"""
import argparse
import asyncio
import collections
import json
import os
import random
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load  # noqa: E402  (start_server, connect, receive_answer, percentile, get_json)


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", required=True, help="the marion-server binary")
    parser.add_argument("--clients", type=int, default=500, help="at most 1000")
    parser.add_argument("--spread", type=float, default=3.0,
                        help="seconds over which the clients arrive (uniformly at random)")
    parser.add_argument("--size", type=load.parse_size, default=(800, 450))
    parser.add_argument("--cache-mb", default="256", help="--frame-cache-mb of the 'on' run")
    parser.add_argument("--server-args", default="", help="more options for both servers")
    parser.add_argument("--replicas", type=int, default=0,
                        help="compare one server with this many (cache on for both) instead "
                             "of the cache on with off")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", help="write the two rows as CSV here")
    return parser.parse_args()


async def one_client(url, delay, width, height, results, kinds):
    await asyncio.sleep(delay)
    start = time.perf_counter()
    ws = await load.connect(url)
    try:
        sent = time.perf_counter()
        await ws.send(json.dumps({"type": "render", "id": 1, "width": width, "height": height}))
        message, _ = await load.receive_answer(ws)
        done = time.perf_counter()
        kinds[message.get("cache", message.get("code", message["type"]))] += 1
        if message["type"] == "frame":
            results.append((start, sent, done))
    finally:
        await ws.close()


async def peak(urls, args):
    width, height = args.size
    rng = random.Random(args.seed)
    delays = sorted(rng.uniform(0, args.spread) for _ in range(args.clients))
    results, kinds = [], collections.Counter()
    https = [url.replace("ws://", "http://").removesuffix("/ws") for url in urls]

    def frames():
        return sum(w["frames"] for http in https
                   for w in load.get_json(http + "/api/status")["workers"])

    before = frames()
    began = time.perf_counter()
    await asyncio.gather(*(one_client(urls[n % len(urls)], d, width, height, results, kinds)
                           for n, d in enumerate(delays)))
    renders = frames() - before
    latency = [(done - sent) * 1000 for _, sent, done in results]
    last = max(done for _, _, done in results)
    return {
        "clients": args.clients,
        "spread_s": args.spread,
        "size": f"{width}x{height}",
        "frames": len(results),
        "renders": renders,
        "served_fps": len(results) / (last - began),
        "e2e_p50_ms": load.percentile(latency, 50),
        "e2e_p95_ms": load.percentile(latency, 95),
        "e2e_p99_ms": load.percentile(latency, 99),
        "e2e_max_ms": max(latency),
        "last_frame_s": last - began,
        "answers": ";".join(f"{k}={v}" for k, v in sorted(kinds.items())),
    }


def run(args, cache, replicas):
    """One peak against `replicas` servers started together, each with
    --frame-cache-mb cache; its row."""
    # load.SERVER_BENCH_ARGS allow 1024 connections and queue 1024 renders
    # per worker: every client gets a frame, however long it waits.
    extra = ["--workers", "1", "--balancer", "least-queue", "--frame-cache-mb", cache,
             *args.server_args.split()]
    servers = []
    try:
        for _ in range(replicas):
            servers.append(load.start_server(args.server, extra))
        urls = [url for _, url in servers]

        # One frame first on each, so every run starts with warm shaders;
        # another view, so the cache does not hold the peak's frame.
        async def warm(url):
            ws = await load.connect(url)
            await ws.send(json.dumps({"type": "render", "id": 1, "width": 64, "height": 36}))
            await load.receive_answer(ws)
            await ws.close()
        for url in urls:
            asyncio.run(warm(url))
        return asyncio.run(peak(urls, args))
    finally:
        for process, _ in servers:
            process.terminate()
        for process, _ in servers:
            process.wait(timeout=60)


def main():
    args = parse_args()
    # Each client is a socket here and one in the server.
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, max(soft, 4 * args.clients + 256)), hard))
    rows = []
    if args.replicas:
        runs = [("on", args.cache_mb, 1), ("on", args.cache_mb, args.replicas)]
    else:
        runs = [("on", args.cache_mb, 1), ("off", "0", 1)]
    for label, cache, replicas in runs:
        row = run(args, cache, replicas)
        rows.append({"cache": label, "replicas": replicas, **row})
        print(f"cache {label}, {replicas} replica(s): {row}", file=sys.stderr)
    first, second = rows
    print(load.markdown(
        [[r["cache"], r["replicas"], r["frames"], r["renders"], r["served_fps"], r["e2e_p50_ms"],
          r["e2e_p95_ms"], r["e2e_p99_ms"], r["last_frame_s"]] for r in rows],
        ["frame cache", "replicas", "frames", "renders", "frames/s served", "p50 ms", "p95 ms",
         "p99 ms", "last frame (s)"],
        [None, "d", "d", "d", ".1f", ".0f", ".0f", ".0f", ".1f"]))
    what = f"{second['replicas']} replicas/1" if args.replicas else "off/on"
    print(f"\n{what}: {second['renders']} renders against {first['renders']}, "
          f"{second['served_fps'] / first['served_fps']:.2f}x the frames per second, "
          f"p95 {second['e2e_p95_ms'] / first['e2e_p95_ms']:.2f}x")
    if args.out:
        load.write_csv(args.out, rows)


if __name__ == "__main__":
    main()
