#!/usr/bin/env python3
"""Worst-case stack depth of the probe's entry points, from the linked thumbv7em ELF.

Method (docs/performance.md, "Embedded"): every function's own frame comes from the
`.stack_sizes` section that `-Z emit-stack-sizes` makes LLVM write (functions compiled
without it, i.e. compiler_builtins' soft-float and mem* routines, get their frame from the
prologue: push/vpush/sub sp). The call graph comes from the disassembly: every bl/blx/b/b.w
whose target is the start of another function is an edge (a tail call counts as a call,
which over-estimates a little). The depth of a root is its frame plus the deepest callee
path. Indirect calls (blx/bx through a register, other than `bx lr`) are reported, because
the graph cannot follow them; a cycle (recursion) is reported too.

Usage: stack_depth.py ELF [ROOT...]   (default roots: contactus_frame contactus_step)
"""

import re
import subprocess
import sys


def run(*args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def functions(elf):
    """name -> (start, size), thumb bit cleared."""
    out = {}
    for line in run("llvm-nm", "-S", "--defined-only", elf).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTwW":
            start, size = int(parts[0], 16) & ~1, int(parts[1], 16)
            if size:
                out[parts[3]] = (start, size)
    return out


def stack_sizes(elf):
    out, name = {}, None
    for line in run("llvm-readobj", "--stack-sizes", elf).splitlines():
        m = re.search(r"Functions: \[(.*)\]", line)
        if m:
            name = m.group(1).split(",")[0].strip()
        m = re.search(r"Size: (0x[0-9A-Fa-f]+)", line)
        if m and name:
            out[name] = int(m.group(1), 16)
            name = None
    return out


def prologue_frame(insns):
    """Frame of a function without a .stack_sizes entry, from its first instructions."""
    total = 0
    for op, args in insns[:8]:
        if op in ("push", "push.w", "stmdb"):
            total += 4 * (args.count(",") + 1) if "{" in args else 0
        elif op == "vpush":
            regs = re.findall(r"d(\d+)", args)
            if "-" in args and len(regs) == 2:
                total += 8 * (int(regs[1]) - int(regs[0]) + 1)
            else:
                total += 8 * len(regs)
        elif op in ("sub", "sub.w", "subw") and args.startswith("sp"):
            m = re.search(r"#(\d+)", args)
            if m:
                total += int(m.group(1))
    return total


def main():
    elf = sys.argv[1]
    roots = sys.argv[2:] or ["contactus_frame", "contactus_step"]
    funcs = functions(elf)
    by_start = {start: name for name, (start, _) in funcs.items()}
    spans = sorted((start, start + size, name) for name, (start, size) in funcs.items())
    sizes = stack_sizes(elf)

    def owner(addr):
        for lo, hi, name in spans:
            if lo <= addr < hi:
                return name
        return None

    insns, calls, indirect = {}, {}, {}
    for line in run("llvm-objdump", "-d", "--no-show-raw-insn", elf).splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(\S+)\s*(.*)", line)
        if not m:
            continue
        addr, op, args = int(m.group(1), 16), m.group(2), m.group(3)
        fn = owner(addr)
        if fn is None:
            continue
        insns.setdefault(fn, []).append((op, args))
        t = re.match(r"0x([0-9a-f]+)", args)
        if op in ("bl", "blx", "b", "b.w") and t:
            target = by_start.get(int(t.group(1), 16))
            if target and target != fn:
                calls.setdefault(fn, set()).add(target)
        elif op in ("blx", "bx") and re.match(r"r\d+|ip|r12", args):
            indirect.setdefault(fn, []).append(f"{op} {args}")

    def frame(fn):
        if fn in sizes:
            return sizes[fn], "stack_sizes"
        return prologue_frame(insns.get(fn, [])), "prologue"

    memo = {}

    def depth(fn, path):
        if fn in path:
            raise SystemExit(f"recursion: {' -> '.join(path + [fn])}")
        if fn in memo:
            return memo[fn]
        own, _ = frame(fn)
        best, chain = 0, []
        for callee in sorted(calls.get(fn, ())):
            d, c = depth(callee, path + [fn])
            if d > best:
                best, chain = d, c
        memo[fn] = (own + best, [fn] + chain)
        return memo[fn]

    def demangle(names):
        return run("llvm-cxxfilt", *names).splitlines() if names else []

    for root in roots:
        total, chain = depth(root, [])
        print(f"{root}: worst-case stack {total} bytes")
        for name, pretty in zip(chain, demangle(chain)):
            own, how = frame(name)
            print(f"  {own:6d}  {pretty}  [{how}]")
        reach, todo = set(), [root]
        while todo:
            f = todo.pop()
            if f not in reach:
                reach.add(f)
                todo.extend(calls.get(f, ()))
        ind = {f: v for f, v in indirect.items() if f in reach and any(x != "bx lr" for x in v)}
        ind = {f: [x for x in v if x != "bx lr"] for f, v in ind.items()}
        ind = {f: v for f, v in ind.items() if v}
        print(f"  reachable functions: {len(reach)}; indirect calls: {sum(map(len, ind.values()))}")
        for f, v in ind.items():
            print(f"    {demangle([f])[0]}: {', '.join(sorted(set(v)))}")


if __name__ == "__main__":
    main()
