"""Where the overlap kernel's time goes, by compiled function, from perf samples; and how many
reference-count operations (numba's NRT_incref / NRT_decref) and allocations one call makes.

    python benchmarks/kernel_profile.py [--scene socket|flexion] [--seconds S] [--counts]

A copy of finger_sim/contact is compiled afresh (`pair_replay.load_kernel`, ~1 min) so that
numba can name the address of every function it compiled (a kernel loaded from the on-disk
cache cannot). Then `perf record` samples this process while it repeats the work: the
ball-in-socket pair at 0.05 mm with its descent cache reused (`contact.py`'s repeated call,
with derivatives), or the recorded pair calls of a default flexion (`pair_replay.py`'s
file). Each sample's address is assigned to the compiled function containing it; samples
outside the kernel are shown by library (libc: malloc and free of the kernel's arrays;
libpython and the dispatcher: the Python call). Inlined helpers count in their caller.

--counts: for one socket call, gdb counts the calls of NRT_incref / NRT_decref and of NRT's
array allocation, by calling function. numba increments and decrements an array's reference
count, atomically, when an array is passed to a function it does not inline away or is
picked by a conditional (`a = x if c else y`) - inside a per-triangle loop that was 14 % of
a call (see moments._edge_inside_parts). Needs perf and gdb (Debian's `linux-perf`, `gdb`)
and ptrace rights; prints what is missing otherwise.
"""
from __future__ import annotations

import argparse
import bisect
import collections
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import pair_replay  # noqa: E402


def short_name(sym):
    """module.function of a numba symbol (_ZN<len><name>... mangling), else the symbol."""
    wrap = ""
    if sym.startswith("cfunc."):
        sym, wrap = sym[6:], "wrapper "
    m = re.match(r"_ZN(7cpython)?", sym)
    if not m:
        return sym[:60]
    if m.group(1):
        wrap = "wrapper "
    rest, parts = sym[m.end():], []
    while True:
        d = re.match(r"(\d+)", rest)
        if not d:
            break
        n, k = int(d.group(1)), len(d.group(1))
        parts.append(rest[k:k + n])
        rest = rest[k + n:]
    parts = [p for p in parts if not p.startswith("kernel_under_test") and p != "finger_sim"]
    return wrap + ".".join(parts[-2:])


def function_addresses(dispatcher):
    """[(address, short name)] of every function compiled into the dispatcher's libraries."""
    found = set()
    for ov in dispatcher.overloads.values():
        lib = ov.library
        for fn in lib._final_module.functions:
            if fn.is_declaration:
                continue
            try:
                a = lib.get_pointer_to_function(fn.name)
            except Exception:
                continue
            if a:
                found.add((a, short_name(fn.name)))
    return sorted(found)


def socket_call(mod):
    """(call, description): one cached socket evaluation with derivatives, repeatable."""
    import trimesh
    from finger_sim.compile import primitive_mesh
    from finger_sim.contact.geometry import ContactMesh
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 4})
    aa, bb = ContactMesh.from_trimesh(ball).arrays(), ContactMesh.from_trimesh(sock).arrays()
    out = np.zeros((mod.MAX_PIECES, mod.PIECE_COLS))
    diag = np.zeros(8, np.int64)
    dout = np.zeros((mod.MAX_PIECES, mod.DERIV_COLS))
    t = np.array([0.0, 0.0, 0.35])
    cache = mod.new_leaf_cache(0.05)
    f = mod.overlap_with_derivatives
    f(aa, bb, np.eye(3), t + [0.002, 0, 0], 0, out, diag, 0, *cache, dout)    # records

    def call():
        f(aa, bb, np.eye(3), t, 0, out, diag, 0, *cache, dout)
    return call, "ball in socket, 0.05 mm, cached, with derivatives"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", choices=["socket", "flexion"], default="socket")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--counts", action="store_true", help="gdb-count refcount calls and allocations")
    args = ap.parse_args()
    need = ["perf"] + (["gdb"] if args.counts else [])
    missing = [t for t in need if shutil.which(t) is None]
    if missing:
        raise SystemExit(f"kernel_profile: needs {', '.join(missing)} on PATH")
    t0 = time.time()
    mod = pair_replay.load_kernel(ROOT / "finger_sim/contact")
    if args.scene == "socket" or args.counts:
        call, what = socket_call(mod)
    if args.scene == "flexion":
        data = pair_replay.load_calls(str(Path(tempfile.gettempdir()) / "finger_pair_calls.pkl"))
        _, pairs, normal = pair_replay.finger_pairs()

        def work():
            pair_replay.replay(mod, pairs, normal, data)
        what = f"the {len(data['calls'])} recorded pair calls of a default flexion, replayed"
    else:
        def work():
            for _ in range(200):
                call()
    work()                                                # compiles
    print(f"kernel copy compiled and run once in {time.time() - t0:.0f} s")
    syms = function_addresses(mod.overlap_with_derivatives)
    addrs = [a for a, _ in syms]
    tmp = Path(tempfile.mkdtemp(prefix="kernel_profile_"))
    data_file = tmp / "perf.data"
    rec = subprocess.Popen(["perf", "record", "-F", "10000", "-e", "cpu-clock", "-p", str(os.getpid()),
                            "-o", str(data_file)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(1.0)
    t1, nwork = time.time(), 0
    while time.time() - t1 < args.seconds:
        work()
        nwork += 1
    wall = time.time() - t1
    rec.send_signal(signal.SIGINT)
    err = rec.communicate()[1].decode()
    if not data_file.exists():
        raise SystemExit(f"kernel_profile: perf record failed: {err.strip()[-300:]}")
    script = subprocess.run(["perf", "script", "-i", str(data_file), "-F", "ip,dso"], capture_output=True, text=True)
    count, total = collections.Counter(), 0
    for line in script.stdout.splitlines():
        p = line.split()
        if not p:
            continue
        ip, dso = int(p[0], 16), (p[1] if len(p) > 1 else "")
        total += 1
        if "JIT" in dso or "perf-" in dso or "unknown" in dso:
            i = bisect.bisect_right(addrs, ip) - 1
            count[syms[i][1] if i >= 0 and ip - addrs[i] < 200000 else "other compiled code"] += 1
        else:
            count["(" + dso.strip("()").split("/")[-1].split(".so")[0] + ")"] += 1
    per = f"{1e6 * wall / nwork / 200:.1f} us per call" if args.scene == "socket" else f"{wall / nwork:.2f} s per replay"
    print(f"{what}: {per} under perf; {total} samples in {wall:.1f} s")
    for name, n in count.most_common(30):
        print(f"  {100 * n / total:5.1f} %  {name}")
    shutil.rmtree(tmp, ignore_errors=True)
    if args.counts:
        print(reference_counts(mod, call, syms))


def reference_counts(mod, call, syms):
    """gdb, attached to this process, counts one call's NRT_incref / NRT_decref calls and
    array allocations by the calling compiled function (the return address on the stack at
    the breakpoint)."""
    refs = [a for a, n in syms if n in ("NRT_incref", "NRT_decref")]
    addrs = [a for a, _ in syms]
    tmp = Path(tempfile.mkdtemp(prefix="kernel_profile_gdb_"))
    out = tmp / "counts.json"
    (tmp / "count.py").write_text(f'''
import gdb, json, collections
counts = {{"ref": collections.Counter(), "alloc": collections.Counter()}}
class Count(gdb.Breakpoint):
    def __init__(self, spec, kind):
        super().__init__(spec, internal=True)
        self.kind = kind
    def stop(self):
        counts[self.kind][int(gdb.parse_and_eval("*(unsigned long *)$sp"))] += 1
        return False
for a in {refs}:
    Count("*" + hex(a), "ref")
for name in ("NRT_MemInfo_alloc_aligned", "NRT_MemInfo_alloc"):
    Count(name, "alloc")
gdb.execute("continue")
json.dump({{k: {{str(a): n for a, n in c.items()}} for k, c in counts.items()}}, open("{out}", "w"))
''')
    signal.signal(signal.SIGUSR1, lambda *a: None)
    gdb = subprocess.Popen(["gdb", "-p", str(os.getpid()), "-batch", "-ex", f"source {tmp / 'count.py'}"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(8)                # attach and set the breakpoints
    call()
    os.kill(os.getpid(), signal.SIGUSR1)     # stops gdb's `continue`; it writes the counts and detaches
    err = gdb.communicate()[1].decode()
    if not out.exists():
        return f"gdb counted nothing (ptrace not allowed?): {err.strip()[-300:]}"
    counts = json.loads(out.read_text())
    lines = []
    for kind, label in (("ref", "reference-count calls"), ("alloc", "array allocations")):
        by_fn = collections.Counter()
        for a, n in counts[kind].items():
            i = bisect.bisect_right(addrs, int(a)) - 1
            by_fn[syms[i][1] if i >= 0 else "?"] += n
        lines.append(f"one socket call: {sum(by_fn.values())} {label}: "
                     + ", ".join(f"{name} {n}" for name, n in by_fn.most_common(12)))
    shutil.rmtree(tmp, ignore_errors=True)
    return "\n".join(lines)


if __name__ == "__main__":
    main()
