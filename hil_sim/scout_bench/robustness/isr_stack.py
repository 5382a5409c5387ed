"""Worst-case stack depth of the firmware's interrupt handlers, from the ELF's call tree.

The long run checks that the stack's high-water mark stops deepening. It deepens by chance
whenever an interrupt lands on the deepest main-loop call, by up to the deepest an interrupt
handler ever goes: that bound is computed here from the disassembly (avr-objdump), not guessed.
Per function: pushes, frame allocation (`in r28,0x3d` then `sbiw/subi r28,N`, or `rcall .+0`,
3 bytes on the ATmega2560's 22-bit PC) and the deepest callee plus its 3-byte return address;
an interrupt adds its own 3-byte return address. Indirect calls are refused (no bound).
"""
from __future__ import annotations

import re
import subprocess
from functools import lru_cache

PC_BYTES = 3  # ATmega2560: 17-bit word address, 3-byte return addresses

_FUNC = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_INSN = re.compile(r"^\s*[0-9a-f]+:\s+(\w+)\s*([^;]*)(?:;\s*0x[0-9a-f]+\s+<([^>+]+)(\+0x[0-9a-f]+)?>)?")


def _functions(disasm: str) -> dict[str, tuple[int, set, bool]]:
    """name -> (own stack bytes, callees, has an indirect call)."""
    out, name, own, callees, icall, fp = {}, None, 0, set(), False, False
    for line in disasm.splitlines():
        m = _FUNC.match(line)
        if m:
            if name:
                out[name] = (own, callees, icall)
            name, own, callees, icall, fp = m.group(1), 0, set(), False, False
            continue
        m = _INSN.match(line)
        if not (m and name):
            continue
        op, args, target, off = m.group(1), m.group(2).strip(), m.group(3), m.group(4)
        if op == "push":
            own += 1
        elif op == "in" and args.replace(" ", "") == "r28,0x3d":
            fp = True
        elif fp and op in ("sbiw", "subi") and args.replace(" ", "").startswith("r28,"):
            own += int(args.split(",")[1], 0)
            fp = False
        elif op == "rcall" and args == ".+0":
            own += PC_BYTES
        elif op in ("call", "rcall") and target and not off:
            callees.add(target)
        elif op in ("jmp", "rjmp") and target and not off and target != name:
            callees.add(target)  # a tail call: counted as a call (an over-estimate by 3 B)
        elif op in ("icall", "eicall"):
            icall = True
    if name:
        out[name] = (own, callees, icall)
    return out


@lru_cache(maxsize=4)
def isr_stack_depth(elf: str) -> dict:
    """{'worst_b': deepest any handler goes (bytes, its return address included),
    'by_vector': {vector: bytes}}."""
    dis = subprocess.run(["avr-objdump", "-d", "--no-show-raw-insn", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    funcs = _functions(dis)
    seen: dict[str, int] = {}

    def depth(f: str, path: tuple) -> int:
        if f in seen:
            return seen[f]
        if f in path:
            raise ValueError(f"{elf}: recursion through {f}: no stack bound")
        own, callees, icall = funcs.get(f, (0, set(), False))
        if icall:
            raise ValueError(f"{elf}: indirect call in {f} (reached from an interrupt): no bound")
        d = own + max((PC_BYTES + depth(c, path + (f,)) for c in callees), default=0)
        seen[f] = d
        return d

    by_vec = {v: PC_BYTES + depth(v, ()) for v in funcs
              if v.startswith("__vector_") and v != "__vector_default"}
    return {"worst_b": max(by_vec.values()), "by_vector": by_vec}
