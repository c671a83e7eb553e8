"""Measure the RDT client at 7 kHz on loopback: throughput, loss, CPU, age of the newest sample.

Not a test (pytest does not collect it); a measurement to move into ``bench/`` with the loop.
A sender process streams 36-byte records at ``--rate-hz`` in 1 ms bursts, with its send time
(CLOCK_MONOTONIC, microseconds, shared by processes on Linux) in the Fx field; this process
runs the client and polls ``latest()`` every ~1 ms, like a 1 kHz loop::

    PYTHONPATH=src python tests/runtime/measure_netft.py --rate-hz 7000 --duration-s 3
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import socket
import time

import numpy as np

from ccrobot.runtime.netft import NetFTClient, NetFTConfig, parse_request, record_bytes


def sender(port_queue, rate_hz, duration_s):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port_queue.put(sock.getsockname()[1])
    data, client = sock.recvfrom(64)
    parse_request(data)
    t0 = time.monotonic()
    seq = 0
    while (now := time.monotonic()) - t0 < duration_s:
        due = int((now - t0) * rate_hz)
        while seq < due:
            seq += 1
            stamp_us = (time.monotonic_ns() // 1000) & 0x7FFFFFFF
            sock.sendto(record_bytes(seq, seq, 0, [stamp_us, 0, 0, 0, 0, 0]), client)
        time.sleep(0.001)
    sock.close()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rate-hz", type=float, default=7000.0)
    parser.add_argument("--duration-s", type=float, default=3.0)
    args = parser.parse_args()
    queue = mp.Queue()
    proc = mp.Process(target=sender, args=(queue, args.rate_hz, args.duration_s))
    proc.start()
    port = queue.get(timeout=10)
    ages, latencies = [], []
    # counts_per_force = 1: Fx comes back as the sender's stamp in microseconds
    with NetFTClient(NetFTConfig("127.0.0.1", port=port, counts_per_force=1.0)) as ft:
        cpu0, t0 = time.process_time(), time.monotonic()
        ft.start()
        while time.monotonic() - t0 < args.duration_s - 0.1:
            time.sleep(0.001)
            newest = ft.latest()
            if newest is None:
                continue
            now = time.monotonic()
            ages.append(now - newest.t_arrival[0])
            now_us = (time.monotonic_ns() // 1000) & 0x7FFFFFFF
            latencies.append((now_us - int(newest.wrench[0, 0])) * 1e-6)
            ft.drain()
        wall, cpu = time.monotonic() - t0, time.process_time() - cpu0
        stats = ft.stats()
    proc.join(timeout=10)
    ages, latencies = np.array(ages), np.array(latencies)
    result = {
        "rate_hz_requested": args.rate_hz,
        "rate_hz_received": stats.received / wall,
        "received": stats.received,
        "lost": stats.lost,
        "reordered": stats.reordered,
        "client_cpu_fraction_of_one_core": cpu / wall,
        "newest_age_ms_p50": 1e3 * float(np.percentile(ages, 50)),
        "newest_age_ms_p99": 1e3 * float(np.percentile(ages, 99)),
        "newest_age_ms_max": 1e3 * float(ages.max()),
        "send_to_visible_ms_p50": 1e3 * float(np.percentile(latencies, 50)),
        "send_to_visible_ms_p99": 1e3 * float(np.percentile(latencies, 99)),
        "send_to_visible_ms_max": 1e3 * float(latencies.max()),
    }
    print(json.dumps(result, indent=1))  # noqa: T201 (a measurement script's output)


if __name__ == "__main__":
    main()
