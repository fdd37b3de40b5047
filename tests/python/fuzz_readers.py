"""Damaged logs into every reading command: the reliability sweep.

Makes N damaged copies of each source log (seeded), each with one kind of
damage a disk, a network copy or a killed writer leaves, placed with the
file's record layout in view: a bit flipped anywhere, a bit flipped in a
record's opcode or length, in a chunk header, in a message index, in the
summary or the footer; a run of random bytes; a zeroed 4 KiB page; a cut at
a random byte; a length field set huge. Every copy goes into every reading
command. For each (copy, command) it keeps the exit code, whether the
command said anything of the damage (a non-zero exit, or a word of it on
standard error or, for `info`, a status other than complete), a panic, a
time-out, and the command's own peak resident set (wait4's).

Prints a table per command: runs, exits 0/1/2, panics, time-outs, peak RSS
(max and median), and damaged inputs accepted without a word. Exits 1 when
any command panicked, hung, passed the memory promise (300 MB) or accepted
a damaged input without a word.

Usage: fuzz_readers.py MI20 OUT_DIR N SOURCE.mcap [SOURCE.mcap ...]
"""

import concurrent.futures
import os
import shutil
import random
import statistics
import struct
import subprocess
import sys
import time

PROMISE_MB = 300.0
WORDS = ("damaged", "unfinished", "warning", "lost", "error", "refus", "cannot", "crc", "not ")


def records(data):
    """(offset, opcode, length) of each top-level record, as far as they parse."""
    out, at = [], 8
    while at + 9 <= len(data):
        op = data[at]
        (length,) = struct.unpack_from("<Q", data, at + 1)
        out.append((at, op, length))
        if op == 0x02 or at + 9 + length > len(data):
            break
        at += 9 + length
    return out


def damage(data, rng):
    """One damaged copy of `data`, and what was done to it."""
    data = bytearray(data)
    recs = records(bytes(data))
    kind = rng.choice(["flip", "flip", "opcode", "length", "chunk_header", "message_index", "summary", "footer", "run", "page", "cut", "huge"])
    def flip(at):
        bit = rng.randrange(8)
        data[at] ^= 1 << bit
        return f"{kind}: bit {bit} of byte {at}"
    def pick(ops):
        cands = [r for r in recs if r[1] in ops]
        return rng.choice(cands) if cands else rng.choice(recs)
    if kind == "flip":
        what = flip(rng.randrange(len(data)))
    elif kind == "opcode":
        what = flip(rng.choice(recs)[0])
    elif kind == "length":
        what = flip(rng.choice(recs)[0] + 1 + rng.randrange(8))
    elif kind == "chunk_header":
        at, _, length = pick({0x06})
        what = flip(at + 9 + rng.randrange(min(length, 40)))
    elif kind == "message_index":
        at, _, length = pick({0x07})
        what = flip(at + 9 + rng.randrange(max(length, 1)))
    elif kind == "summary":
        footer = recs[-1][0] if recs[-1][1] == 0x02 else len(data) - 37
        (summary_start,) = struct.unpack_from("<Q", data, footer + 9) if footer + 17 <= len(data) else (0,)
        start = summary_start if 0 < summary_start < footer else max(8, footer - 4096)
        what = flip(rng.randrange(start, footer))
    elif kind == "footer":
        what = flip(rng.randrange(len(data) - 8 - 29, len(data)))
    elif kind == "run":
        at = rng.randrange(len(data))
        n = rng.randrange(1, 65)
        data[at:at + n] = bytes(rng.randrange(256) for _ in range(n))
        what = f"run: {n} random bytes at {at}"
    elif kind == "page":
        at = rng.randrange(len(data)) & ~4095
        data[at:at + 4096] = bytes(min(4096, len(data) - at))
        what = f"page: zeroed 4 KiB at {at}"
    elif kind == "cut":
        at = rng.randrange(9, len(data) - 1)
        data = data[:at]
        what = f"cut: at byte {at} of {len(data)}"
    else:
        at, _, _ = rng.choice(recs)
        value = rng.choice([1 << 30, 1 << 40, (1 << 64) - 1, rng.randrange(1 << 32)])
        struct.pack_into("<Q", data, at + 1, value)
        what = f"huge: the record at {at} claims {value} bytes"
    return bytes(data), what


def commands(log, out):
    o = lambda name: os.path.join(out, name)
    return {
        "info": ["info", log],
        "cat": ["cat", log],
        "stats": ["stats", log],
        "filter": ["filter", log, "--exclude", "/camera/image", "-o", o("f.mcap"), "--force"],
        "cut": ["cut", log, "--from", "0.5", "--to", "1.5", "-o", o("c.mcap"), "--force"],
        "report": ["report", log, "-o", o("r.html"), "--force"],
        "view": ["view", log, "--save", o("v.rrd"), "--force"],
        "recover": ["recover", log, "-o", o("rec.mcap"), "--force"],
        "replay": ["replay", log, "--from", "strategy", "-o", o("p.mcap"), "--force"],
        "export": ["export", "video", log, "-o", o("e.mp4"), "--force"],
        "diff": ["diff", log, log],
        "explain": ["explain", log, "--robot", "1", "--at", "1"],
        "dead-time": ["calibrate", "dead-time", log],
    }


def peak_of(mi20, args, timeout_s=60):
    """Run one command; (code, stdout, stderr, hung, peak MB) with wait4's own rusage."""
    p = subprocess.Popen([mi20] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + timeout_s
    out, err = b"", b""
    os.set_blocking(p.stdout.fileno(), False)
    os.set_blocking(p.stderr.fileno(), False)
    hung = False
    while True:
        for stream, keep in ((p.stdout, "out"), (p.stderr, "err")):
            try:
                chunk = stream.read()
            except BlockingIOError:
                chunk = None
            if chunk:
                if keep == "out":
                    out += chunk[: max(0, 65536 - len(out))]
                else:
                    err += chunk
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            p.kill()
            hung = True
        time.sleep(0.005)
    for stream, keep in ((p.stdout, "out"), (p.stderr, "err")):
        try:
            rest = stream.read() or b""
        except BlockingIOError:
            rest = b""
        if keep == "err":
            err += rest
    p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, out.decode(errors="replace"), err.decode(errors="replace"), hung, usage.ru_maxrss / 1024.0


def said(name, code, out, err, baseline):
    """Whether the command told of the damage: a failing exit, or a line on
    standard error with a word of it that the undamaged log did not give."""
    if code != 0:
        return True
    new = [l for l in err.lower().splitlines() if l not in baseline]
    if any(w in l for l in new for w in WORDS):
        return True
    if name == "info":
        status = next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("status:")), "")
        return status != "complete"
    if name == "recover":
        said_out = out.lower()
        return any(w in said_out for w in ("lost:", "damaged", "unfinished", "skipped:", "stopped at byte", "bytes lost", "the file ends whole after that"))
    return False


def one(mi20, out_dir, i, sources, baseline):
    """Damaged log `i` (its damage seeded by `i` alone) into every command."""
    rng = random.Random(2026 * 1_000_003 + i)
    src = sources[i % len(sources)]
    data, what = damage(open(src, "rb").read(), rng)
    work = os.path.join(out_dir, f"w{i}")
    os.makedirs(work, exist_ok=True)
    log = os.path.join(work, "damaged.mcap")
    with open(log, "wb") as f:
        f.write(data)
    results = []
    for name, args in commands(log, work).items():
        code, out, err, hung, peak = peak_of(mi20, args)
        silent = not said(name, code, out, err, baseline[(src, name)])
        results.append((name, code, "panicked" in err, hung, peak, silent, f"{name} on {os.path.basename(src)} #{i}: {what}"))
    shutil.rmtree(work, ignore_errors=True)
    return results


def main(mi20, out_dir, n, sources, jobs=2):
    os.makedirs(out_dir, exist_ok=True)
    rows = {}
    examples = []
    # What each command says of the undamaged logs, to tell its usual words
    # from words of the damage.
    baseline = {}
    for src in sources:
        copy = os.path.join(out_dir, "damaged.mcap")
        with open(copy, "wb") as f:
            f.write(open(src, "rb").read())
        for name, args in commands(copy, out_dir).items():
            code, out, err, hung, peak = peak_of(mi20, args)
            assert code == 0 and not hung, f"{name} fails on the undamaged {src}: {err}"
            baseline[(src, name)] = set(err.lower().splitlines())
    done = 0
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        for results in pool.map(lambda i: one(mi20, out_dir, i, sources, baseline), range(n)):
            for name, code, panicked, hung, peak, silent, what in results:
                r = rows.setdefault(name, {"runs": 0, "exit": {}, "panics": 0, "hung": 0, "peaks": [], "silent": 0})
                r["runs"] += 1
                r["exit"][code] = r["exit"].get(code, 0) + 1
                r["panics"] += panicked
                r["hung"] += hung
                r["peaks"].append(peak)
                if silent:
                    r["silent"] += 1
                    if len(examples) < 40:
                        examples.append(what)
            done += 1
            if done % 50 == 0:
                print(f"{done} damaged logs", file=sys.stderr, flush=True)
    print(f"{n} damaged logs from {', '.join(os.path.basename(s) for s in sources)}, each into every command")
    print()
    print("| command | runs | exit 0 / 1 / 2 | panics | time-outs | peak RSS, max | median | damaged accepted without a word |")
    print("|---|---|---|---|---|---|---|---|")
    bad = False
    for name, r in rows.items():
        e = r["exit"]
        others = sum(v for k, v in e.items() if k not in (0, 1, 2))
        peak = max(r["peaks"])
        print(f"| {name} | {r['runs']} | {e.get(0, 0)} / {e.get(1, 0)} / {e.get(2, 0)}{f' (+{others} other)' if others else ''} | {r['panics']} | {r['hung']} | {peak:.0f} MB | {statistics.median(r['peaks']):.0f} MB | {r['silent']} |")
        bad |= r["panics"] > 0 or r["hung"] > 0 or peak >= PROMISE_MB or r["silent"] > 0 or others > 0
    for e in examples:
        print("silent:", e)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]))
