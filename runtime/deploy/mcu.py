"""``python -m runtime.mcu``: the controller packages on a Cortex-M7's budget.

Cross-compiles ``generated/package/paper`` and ``.../load_aware`` with ``arm-none-eabi-gcc``
for a Cortex-M7 with a double-precision FPU (``-mcpu=cortex-m7 -mfpu=fpv5-d16
-mfloat-abi=hard``), in double and in single precision, and reports:

* the package's own ``.text``/``.data``/``.bss`` (its two objects), and the same of a
  minimal firmware image that calls every entry point (``runtime/deploy/c/mcu_main.c``, linked
  with newlib-nano and libm: the package plus the libm functions it pulls in and newlib's
  start-up code);
* the worst stack depth of each entry point, from the linked image's disassembly: each
  function's frame (every push, vpush and ``sub sp`` in it, an upper bound) plus the
  deepest of its callees', libm's included; GCC's own ``-fstack-usage`` frames of the
  package's functions are printed beside it (they must agree: the tests check);
* the heap: whether ``malloc`` or any of its family is linked in (it must not be).

    python -m runtime.mcu [--json]
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from runtime.core.library import GENERATED
from runtime.io.cli import CommandParser

#: the firmware image's C source (and the SIL and bare-loop programs beside it)
C_SOURCES = Path(__file__).resolve().parent / "c"
PACKAGES = GENERATED / "package"
KINDS = ("paper", "load_aware")
CC = "arm-none-eabi-gcc"
TARGET = ["-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"]
FLAGS = [*TARGET, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
         "-ffp-contract=off", "-ffunction-sections", "-fdata-sections"]  # fmt: skip
#: Each package's entry points, without the ``acm_<kind>_`` prefix.
ENTRY_POINTS = {
    "paper": ("step", "init", "references", "measurement_from_quaternion"),
    "load_aware": (
        "step", "init", "references", "measurement_from_quaternion", "reference_init",
        "load_from_cables", "end_effector",
    ),
}  # fmt: skip
HEAP = ("malloc", "free", "calloc", "realloc", "_malloc_r", "_sbrk")
INSTALL_HINT = (
    f"{CC} not found: install it with `apt-get install gcc-arm-none-eabi "
    "libnewlib-arm-none-eabi` (Debian/Ubuntu), or put it on PATH"
)


class ToolError(RuntimeError):
    """The cross compiler is missing or failed."""


def _run(cmd: list[str], cwd: Path) -> str:
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode:
        raise ToolError(f"{' '.join(cmd[:3])} ... failed:\n{done.stderr.strip()}")
    return done.stdout


def _sizes(tool: str, files: list[Path], cwd: Path) -> dict[str, int]:
    """``.text``, ``.data``, ``.bss`` [bytes] summed over ``files`` (Berkeley format)."""
    out = _run([tool, *map(str, files)], cwd).splitlines()[1:]
    total = {"text": 0, "data": 0, "bss": 0}
    for line in out:
        text, data, bss = (int(v) for v in line.split()[:3])
        total["text"] += text
        total["data"] += data
        total["bss"] += bss
    return total


def stack_usage(su_files: list[Path]) -> dict[str, int]:
    """GCC's ``-fstack-usage`` frame [bytes] of each function (``file:line:col:name N kind``)."""
    out = {}
    for path in su_files:
        for line in path.read_text().splitlines():
            where, size, _kind = line.rsplit(None, 2)
            out[where.rsplit(":", 1)[-1]] = int(size)
    return out


_FUNC = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_REGS = re.compile(r"\{([^}]*)\}")
_CALL = re.compile(r"\b(?:bl|b|b\.w|blx)\s+[0-9a-f]+ <([^>+]+)>")
_SUB_SP = re.compile(r"\bsub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)")


def _count_regs(spec: str, width: int) -> int:
    n = 0
    for part in spec.split(","):
        part = part.strip()
        m = re.fullmatch(r"[a-z]+(\d+)-[a-z]+(\d+)", part)
        n += int(m.group(2)) - int(m.group(1)) + 1 if m else 1
    return n * width


def frames_and_calls(disassembly: str) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    """Per function of an ARM (Thumb-2) disassembly: its frame [bytes] and its callees.

    Also the functions that move the stack pointer by a register (their frames unknown).
    """
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    unknown: set[str] = set()
    name = None
    for line in disassembly.splitlines():
        m = _FUNC.match(line.strip())
        if m:
            name = m.group(1)
            frames[name], calls[name] = 0, set()
            continue
        if name is None or ":\t" not in line:
            continue
        insn = line.split(":\t", 1)[1].split("@")[0].strip()
        op = insn.split(None, 1)[0] if insn else ""
        if op in ("push", "push.w") or (op.startswith("stmdb") and "sp!" in insn):
            frames[name] += _count_regs(_REGS.search(insn).group(1), 4)
        elif op == "vpush":
            spec = _REGS.search(insn).group(1)
            frames[name] += _count_regs(spec, 8 if spec.lstrip().startswith("d") else 4)
        elif (m := _SUB_SP.search(insn)) and op.startswith("sub"):
            frames[name] += int(m.group(1))
        elif op.startswith(("sub", "mov")) and re.match(r"\w+(?:\.w)?\s+sp,", insn):
            if not re.match(r"mov\s+sp,\s*r7", insn):  # restoring sp from the frame pointer
                unknown.add(name)
        m = _CALL.search(insn)
        if m and m.group(1) != name:
            calls[name].add(m.group(1))
    return frames, calls, unknown


def worst_depth(
    entry: str, frames: dict[str, int], calls: dict[str, set[str]]
) -> tuple[int, list[str]]:
    """The deepest stack [bytes] from ``entry`` and the call chain that reaches it.

    Raises ToolError on recursion (no bound) or a callee not in the disassembly.
    """
    memo: dict[str, tuple[int, list[str]]] = {}

    def visit(f: str, path: tuple[str, ...]) -> tuple[int, list[str]]:
        if f in path:
            raise ToolError(f"recursion through {f}: no stack bound")
        if f not in frames:
            raise ToolError(f"{f} is called but not in the image")
        if f not in memo:
            best = max((visit(g, (*path, f)) for g in calls[f]), default=(0, []))
            memo[f] = (frames[f] + best[0], [f, *best[1]])
        return memo[f]

    return visit(entry, ())


def measure(kind: str, precision: str, work: Path) -> dict:
    """Compile, link and measure package ``kind`` in ``precision`` (``double`` or ``float``)."""
    defs = ["-DACM_FLOAT"] if precision == "float" else []
    folder = PACKAGES / kind
    objects, su = [], []
    for src in (f"acm_{kind}.c", f"acm_{kind}_functions.c"):
        obj = work / f"{Path(src).stem}-{precision}.o"
        _run([CC, *FLAGS, *defs, "-fstack-usage", "-c", str(folder / src), "-o", str(obj)], work)
        objects.append(obj)
        su.append(obj.with_suffix(".su"))
    elf = work / f"firmware-{kind}-{precision}.elf"
    select = ["-DACM_LOAD_AWARE"] if kind == "load_aware" else []
    _run(
        [CC, *FLAGS, *defs, *select, f"-I{folder}", str(C_SOURCES / "mcu_main.c"),
         *map(str, objects), "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections",
         "-lm", "-o", str(elf)],
        work,
    )  # fmt: skip
    size_tool = shutil.which("arm-none-eabi-size") or "arm-none-eabi-size"
    objdump = shutil.which("arm-none-eabi-objdump") or "arm-none-eabi-objdump"
    nm = shutil.which("arm-none-eabi-nm") or "arm-none-eabi-nm"
    disassembly = _run([objdump, "-d", "--no-show-raw-insn", str(elf)], work)
    frames, calls, unknown = frames_and_calls(disassembly)
    stacks = {}
    for entry in (f"acm_{kind}_{e}" for e in ENTRY_POINTS[kind]):
        depth, chain = worst_depth(entry, frames, calls)
        blind = sorted(set(chain) & unknown)
        stacks[entry] = {"bytes": depth, "chain": chain, "unknown_frames": blind}
    linked = set(_run([nm, str(elf)], work).split())
    gcc_frames = stack_usage(su)
    return {
        "kind": kind,
        "precision": precision,
        "package": _sizes(size_tool, objects, work),
        "firmware": _sizes(size_tool, [elf], work),
        "stack": stacks,
        "frames_disassembly": {f: frames[f] for f in gcc_frames if f in frames},
        "frames_gcc": {f: n for f, n in gcc_frames.items() if f in frames},
        "heap_symbols": sorted(set(HEAP) & linked),
    }


def report(kind: str = "paper", precision: str = "double") -> dict:
    """``measure`` in a scratch folder; raises ToolError without the cross compiler."""
    if shutil.which(CC) is None:
        raise ToolError(INSTALL_HINT)
    if not (PACKAGES / kind / "package.json").exists():
        raise ToolError(f"{PACKAGES / kind} not found: run `make codegen`")
    with tempfile.TemporaryDirectory() as tmp:
        return measure(kind, precision, Path(tmp))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = CommandParser("python -m runtime.mcu", __doc__)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    try:
        out = [report(k, p) for k in KINDS for p in ("double", "float")]
    except ToolError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"Cortex-M7 ({' '.join(TARGET)}, -O2):")
    for r in out:
        pk, fw = r["package"], r["firmware"]
        print(
            f"  {r['kind']}, {r['precision']}: package .text {pk['text']} B, .data {pk['data']} B, "
            f".bss {pk['bss']} B; firmware with libm and start-up .text {fw['text']} B, "
            f".data {fw['data']} B, .bss {fw['bss']} B; heap: "
            f"{', '.join(r['heap_symbols']) or 'none linked'}"
        )
        for entry, s in r["stack"].items():
            note = (
                f" (frames unknown: {', '.join(s['unknown_frames'])})"
                if s["unknown_frames"]
                else ""
            )
            print(f"    stack of {entry}: {s['bytes']} B via {' > '.join(s['chain'])}{note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
