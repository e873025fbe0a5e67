#!/usr/bin/env python3
"""Counts the guest instructions a program executed under qemu-user, from the log of
`qemu-aarch64 -d in_asm,exec,nochain -D LOG` read on stdin (bench/aarch64_insn_count.sh).

`in_asm` prints each translation block once, with one line per guest instruction; `exec` prints
a `Trace` line each time a block runs, naming its guest pc (the second field in the brackets, as
qemu 7.2 writes it). With chaining off every run of a block is printed, so the sum over the runs
of the block's instruction count is the number of guest instructions executed. A block that is
translated again (same pc) counts with its latest translation. Prints: instructions, block runs."""
import re
import sys

EXEC = re.compile(rb'^Trace \d+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/')
INSN = re.compile(rb'^0x([0-9a-f]+):\s')


def main():
    sizes = {}
    block_pc = None  # the block whose instructions are being read
    block_insns = 0
    instructions = 0
    runs = 0
    unknown = 0
    for line in sys.stdin.buffer:
        if line.startswith(b'0x'):
            m = INSN.match(line)
            if m:
                if block_pc is None:
                    block_pc = int(m.group(1), 16)
                block_insns += 1
            continue
        if block_pc is not None:  # any other line ends the block being read
            sizes[block_pc] = block_insns
            block_pc, block_insns = None, 0
        if line.startswith(b'Trace'):
            m = EXEC.match(line)
            if m:
                size = sizes.get(int(m.group(1), 16))
                if size is None:
                    unknown += 1
                else:
                    instructions += size
                runs += 1
    if block_pc is not None:
        sizes[block_pc] = block_insns
    if runs == 0:
        sys.exit('qemu_insn_count: no Trace lines: was qemu run with -d in_asm,exec,nochain?')
    if unknown:
        sys.exit(f'qemu_insn_count: {unknown} block runs of blocks whose instructions were not logged')
    print(instructions, runs)


if __name__ == '__main__':
    main()
